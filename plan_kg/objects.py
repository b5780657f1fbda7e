"""The domain's objects: what its admissible steps act on, read from the steps themselves.

A step of one object is a verb phrase of one or two words and the object ("switch on tv", "walk to
home_office"); a phrase is a verb when it takes at least ``VERB_OBJECTS`` different objects. A domain with enough
steps of this form (RobotHow: 16 %) has objects; one of sentences (WikiHow: 4 %, and those by chance) has none,
and knowledge reaches its plans another way.

The steps offered for an object are the approach ("walk to", "find") and the object's ``AFFORDANCES`` likeliest
other verbs, by how often the domain's programs use each verb at all: a verb that a domain admits for nearly
every object ("scrub", "touch") says nothing about this one and is left out.
"""

from collections import Counter, defaultdict
from collections.abc import Sequence

import numpy as np

from plan_kg.kg.concepts import singular

VERB_OBJECTS = 5
APPROACH = ("walk to", "find")
AFFORDANCES = 2  # verbs besides the approach offered for an object, the ones its domain uses most
UNIVERSAL = 0.8  # a verb admitted for this share of the objects or more is no affordance
USABLE = 0.1  # the share of one-object steps from which a domain's steps are read as verbs and objects
OBJECT_FLOOR = 0.7  # least cosine of a concept's text to an object's name for the concept to be that object
# A task's verb names a thing only when nearly its name ("vacuum" -> vacuum_cleaner, 0.85; "iron"): its meaning
# is near too many ("wash" -> washing_machine 0.70, "pet" -> dog 0.80).
VERB_FLOOR = 0.85


class DomainObjects:
    """The objects of a domain's steps, the steps of each, and the map from a concept's text to an object."""

    def __init__(self, steps: Sequence[str], programs: Sequence, translator):
        phrases: dict[str, set[str]] = defaultdict(set)
        for step in steps:
            words = step.split()
            if 2 <= len(words) <= 3:
                phrases[" ".join(words[:-1])].add(words[-1])
        self.verbs = {phrase: objects for phrase, objects in phrases.items() if len(objects) >= VERB_OBJECTS}
        self.steps_of: dict[str, list[str]] = defaultdict(list)  # object -> its verbs
        for phrase, objects in self.verbs.items():
            for name in objects:
                self.steps_of[name].append(phrase)
        one_object = sum(1 for step in steps if self.object_of_step(step) is not None)
        self.usable = bool(steps) and one_object >= USABLE * len(steps)
        self.names = sorted(self.steps_of)
        # How often the domain's programs use each verb: a prior over an object's verbs.
        used: Counter = Counter()
        for program in programs:
            for step in program.steps:
                used.update(phrase for phrase in self.verbs if step.lower().startswith(phrase + " "))
        self.use = used
        self.translator = translator
        self._vectors: np.ndarray | None = None

    def verb_of_step(self, step: str) -> str:
        """A step's verb: its phrase where it acts on one object, else its first word."""
        phrase, _, name = step.rpartition(" ")
        return phrase if phrase in self.verbs and name in self.verbs[phrase] else step.split(" ", 1)[0]

    def universal(self, verb: str) -> bool:
        """Whether the domain admits ``verb`` for nearly every object: it then says nothing of one."""
        return len(self.verbs.get(verb, ())) >= UNIVERSAL * len(self.names)

    def object_of_step(self, step: str) -> str | None:
        """The object a step acts on, if it is a verb and one object."""
        phrase, _, name = step.rpartition(" ")
        return name if phrase in self.verbs and name in self.verbs[phrase] else None

    def objects_of_move(self, step: str) -> tuple[str, str] | None:
        """The two objects of a step that moves one thing to another ("put milk in fridge", "pour water into
        kettle"), if it is one."""
        words = step.split()
        if len(words) == 4 and words[1] != words[3] and words[1] in self.steps_of and words[3] in self.steps_of:
            return words[1], words[3]
        return None

    def steps_for(self, name: str) -> list[str]:
        """The approach to ``name`` and its likeliest other verbs, as admissible steps."""
        verbs = [v for v in self.steps_of.get(name, []) if v not in APPROACH and not self.universal(v)]
        verbs.sort(key=lambda verb: -self.use[verb])
        return [f"{verb} {name}" for verb in [*APPROACH, *verbs[:AFFORDANCES]] if name in self.verbs.get(verb, ())]

    def objects_of(self, texts: Sequence[str], floor: float = OBJECT_FLOOR) -> list[str | None]:
        """Each concept text as an object: its own name ("remote control" -> remote_control) or its singular's
        ("lights" -> light), else the name nearest in meaning when at least ``floor`` similar ("vacuum" ->
        vacuum_cleaner), else None."""
        if not texts or not self.names:
            return [None] * len(texts)
        known = set(self.names)
        found = [next((name for name in own_names(text) if name in known), None) for text in texts]
        missing = [i for i, name in enumerate(found) if name is None]
        if missing:
            if self._vectors is None:
                self._vectors = self.translator.embed([name.replace("_", " ") for name in self.names])
            similarity = self.translator.embed([texts[i] for i in missing]) @ self._vectors.T
            for row, i in enumerate(missing):
                best = int(similarity[row].argmax())
                found[i] = self.names[best] if similarity[row, best] >= floor else None
        return found

    def by_relevance(self, names: list[str], task: str, floor: float) -> list[str]:
        """``names`` at least ``floor`` similar to the task (the cosine of the name and the task, as adaption ranks
        edges), most similar first."""
        if not names:
            return []
        vectors = self.translator.embed([task, *(name.replace("_", " ") for name in names)])
        relevance = dict(zip(names, (vectors[1:] @ vectors[0]).tolist(), strict=True))
        return sorted((name for name in names if relevance[name] >= floor), key=lambda name: -relevance[name])


def own_names(text: str) -> list[str]:
    """The object names a concept text says as it stands: its words joined, then with its last word singular (the
    embedding puts "lights" nearer lighting than light)."""
    words = text.split()
    return ["_".join(words), "_".join([*words[:-1], singular(words[-1])])] if words else []


def with_named_objects(steps: list[str], names: list[str], vocabulary: DomainObjects, most: int) -> list[str]:
    """``steps`` and, at the end, for each of ``names`` that no step names, finding it and its likeliest other verb
    ("find iron", "grab iron"), where they fit in ``most`` steps: a plan for "Iron a shirt" uses the iron."""
    said = {word for step in steps for word in step.split()}
    added = []
    for name in (name for name in names if name not in said):
        offered = vocabulary.steps_for(name)
        added += [step for step in offered if step.startswith("find ")]
        added += [step for step in offered if vocabulary.verb_of_step(step) not in APPROACH][:1]
    return [*steps, *added] if added and len(steps) + len(added) <= most else steps
