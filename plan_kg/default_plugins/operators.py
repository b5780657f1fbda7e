"""The built-in symbolic relation operators: each turns one ConceptNet edge into procedural sentences.

``walk(concept)`` gives the sentences of the kept subgraph below ``concept``; HasPrerequisite and
HasSubevent recurse through it, so a prerequisite's own prerequisites come first.
"""

from plan_kg.hookspecs import hookimpl


def at_location(edge, walk):
    # AtLocation(book, living room): go to the location, then find the object there.
    return [f"walk to {edge.tail}", f"find {edge.head}"]


def used_for(edge, walk):
    # UsedFor(television, watch show): find the object and use it for the purpose.
    return [f"find {edge.head}", f"use {edge.head} to {edge.tail}"]


def capable_of(edge, walk):
    return [f"find {edge.head}", f"{edge.head} {edge.tail}"]


def causes(edge, walk):
    return [f"{edge.head} to {edge.tail}"]


def causes_desire(edge, walk):
    return [edge.tail]


def has_prerequisite(edge, walk):
    return [*walk(edge.tail), edge.tail]


def has_subevent(edge, walk):
    return [edge.tail, *walk(edge.tail)]


def has_first_subevent(edge, walk):
    return [edge.tail]


def has_last_subevent(edge, walk):
    return [edge.tail]


def motivated_by_goal(edge, walk):
    return [f"{edge.head} to {edge.tail}"]


def synonym(edge, walk):
    # A synonym adds no step of its own; what the subgraph knows about it stands in.
    return walk(edge.tail)


OPERATORS = {
    "AtLocation": at_location,
    "UsedFor": used_for,
    "CapableOf": capable_of,
    "Causes": causes,
    "CausesDesire": causes_desire,
    "HasPrerequisite": has_prerequisite,
    "HasSubevent": has_subevent,
    "HasFirstSubevent": has_first_subevent,
    "HasLastSubevent": has_last_subevent,
    "MotivatedByGoal": motivated_by_goal,
    "Synonym": synonym,
    "LocatedNear": at_location,  # what is near x is found by going to x
}


@hookimpl
def register_relation_operators(register):
    for relation, operator in OPERATORS.items():
        register(relation, operator)
