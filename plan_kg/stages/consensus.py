"""Stage ``consensus``: of the model's plan and the retrieved programs (as admissible steps), the plan is the one
with the highest mean ROUGE-1 F1 against the other candidates and the voters (``plan_kg.consensus``), plus, in a
free-text domain, ``topic_weight`` times its share of the task's subgraph words; the model's wins a tie. A program
that breaks the task's condition, or undoes a goal step (or, with ``keep_objects``, names none of the task's
objects where the model's plan names one), may vote but not replace it. A required step the plan lacks goes in
after its last step on its object, with the approach to the object where no earlier step acts on it ("find
wall_clock" before "turn to wall_clock"; a step that moves a thing has it found and grabbed first); the first goal
step goes in where the plan holds none of them, and a goal that moves a thing gets the same approach; an object
the task's own words name (or, where they name none, the graph's first) and no step names is found and used at the
end, and so is the task's first tool where no step names one (``state.tools``: a broom to sweep the floor). A plan
an executor checked step by step is kept as it is.
"""

from dataclasses import dataclass

from plan_kg.consensus import agreement, most_agreed, overlap_f1, topic_share, topic_words
from plan_kg.datasets import Example
from plan_kg.errors import PlanKGError
from plan_kg.goals import approached, with_required
from plan_kg.knowledge import room_named
from plan_kg.objects import with_named_objects
from plan_kg.options import Options, option
from plan_kg.selectors import admissible_program
from plan_kg.state import Consensus, Parts, PlanState
from plan_kg.steps import undoes_goal

FOLLOWS = 0.8  # a plan's ROUGE-1 F1 with a retrieved program from which the plan says it follows that program


@dataclass(frozen=True)
class Settings(Options):
    consensus: bool = option(True, "Of the model's plan and the retrieved programs, keep the one that agrees "
                             "most with the rest.", experiment=True)
    voters: int = option(5, "Programs nearest the task by their text that vote in the consensus (those not in "
                         "the prompt).")
    keep_objects: bool = option(False, "A retrieved program that names none of the task's objects cannot replace a "
                                "plan that names one (measured, not kept: docs/results.md).", experiment=True)
    goal_in_plan: bool = option(True, "A plan that holds none of the task's goal steps gets the first, after its "
                                "last step on that object.", experiment=True)
    objects_in_plan: bool = option(True, "An object the task's own words name (where they name none, the graph's "
                                   "first) that no step of the plan names is found and used at the end; so is the "
                                   "task's first tool where the plan names none.", experiment=True)
    topic_weight: float = option(1.5, "In a free-text domain (WikiHow), weight of a candidate's share of the words "
                                 "of the task's subgraph, beside its agreement (0: agreement alone).", experiment=True)

    def check(self) -> None:
        if self.voters < 0:
            raise PlanKGError("voters must be 0 or more")

    @property
    def voting(self) -> int:
        """How many voters to retrieve: only the consensus hears them."""
        return self.voters if self.consensus else 0


def run(state: PlanState, settings, parts: Parts) -> None:
    s: Settings = settings.consensus
    admissible = parts.admissible()
    if state.accept is not None or admissible is None:  # a plan an executor checked step by step stays as it is
        return
    if s.consensus and state.programs:
        choose(state, settings, parts)
    if state.required and state.required not in state.steps:
        state.steps = with_required(state.steps, state.required, parts, settings.selection.max_steps)
    if state.required:
        state.steps = approached(state.steps, state.required, parts, settings.selection.max_steps)
    if s.goal_in_plan:
        if state.goals and not set(state.goals) & set(state.steps):
            state.steps = with_required(state.steps, state.goals[0], parts, settings.selection.max_steps)
        for goal in (goal for goal in state.goals if parts.objects().objects_of_move(goal)):
            state.steps = approached(state.steps, goal, parts, settings.selection.max_steps)  # its thing in hand first
    if s.objects_in_plan:
        named = state.named or state.objects[:1]  # where the task names no object, the one the graph ranks first
        most = settings.selection.max_steps
        state.steps = with_named_objects(state.steps, named, parts.objects(), most)
        if not any(tool in step.split() for step in state.steps for tool in state.tools):  # "Sweep the floor": a broom
            state.steps = with_named_objects(state.steps, state.tools[:1], parts.objects(), most)
    close = [(overlap_f1(state.steps, admissible_program(p, admissible, settings.selection.threshold)), p.task)
             for p in state.programs or []]
    if close and max(close)[0] >= FOLLOWS:
        score, task = max(close)
        state.notes.append(f"the plan follows the retrieved program of {task!r} closely (ROUGE-1 {score:.2f})")


def choose(state: PlanState, settings, parts: Parts) -> None:
    """The candidate that agrees most with the others and the voters, among those that may replace the model's
    plan: one that breaks the task's condition may not, nor (``skip_undo``) one that undoes a goal step, nor (with
    ``keep_objects``) one that names none of the task's objects where the model's plan names one."""
    s: Settings = settings.consensus
    admissible = parts.admissible()
    assert admissible is not None
    max_steps, threshold = settings.selection.max_steps, settings.selection.threshold

    def as_steps(program: Example) -> list[str]:
        return admissible_program(program, admissible, threshold)[:max_steps]

    model = state.steps
    candidates = [model] + [as_steps(program) for program in state.programs or []]
    scores = agreement(candidates, [as_steps(voter) for voter in state.voters or []])
    if s.topic_weight and not parts.objects().usable:  # free text: the graph says which article keeps to the topic
        topic = topic_share(candidates, topic_words(state.base, state.subgraph))
        scores = [score + s.topic_weight * share for score, share in zip(scores, topic, strict=True)]
    eligible = [i for i in range(len(candidates)) if i == 0 or follows(candidates[i], state, parts)]
    if settings.selection.skip_undo:  # nor one that undoes what the task is for ("take off shoes": "Put on my shoes")
        eligible = [i for i in eligible if i == 0 or not any(undoes_goal(goal, step, state.base)
                                                             for goal in state.goals for step in candidates[i])]
    if s.keep_objects and state.objects:  # each candidate: does it name one of the task's objects?
        vocabulary, objects = parts.objects(), set(state.objects)
        named = [any(vocabulary.object_of_step(step) in objects for step in plan) for plan in candidates]
        eligible = [i for i in eligible if i == 0 or named[i] or not named[0]]
    chosen = eligible[most_agreed([scores[i] for i in eligible])]
    state.steps = candidates[chosen]
    programs = state.programs or []
    state.consensus = Consensus(["model"] + [p.task for p in programs], scores,
                                [voter.task for voter in state.voters or []],
                                "model" if chosen == 0 else programs[chosen - 1].task, model)


def follows(steps: list[str], state: PlanState, parts: Parts) -> bool:
    """Whether a plan keeps the task's condition: its first room is the place, it holds the required step."""
    condition = state.condition
    if condition is not None and condition.place:
        rooms = [room for step in steps if step.startswith("walk to ")
                 for room in [room_named(step[len("walk to "):], parts.domain.rooms)] if room]
        if rooms[:1] != [condition.place]:
            return False
    return not state.required or state.required in steps
