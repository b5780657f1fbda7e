"""The condition a task carries (counterfactual planning, issue 24): a place, a required step, a composite goal.

``parse(task, rooms)`` reads it once from the words a user writes; the planner keeps the ``Condition`` in its
state and every stage may honour it. docs/counterfactual.md lists the forms with examples; in short:

- **place**: a room of the domain after ``in`` / ``inside`` (with ``the``, ``my``, ... or none), at the end of
  the task or at its start: "Write an email in bedroom", "Watch TV in the living room", "In the kitchen, make
  tea". Only a room of ``rooms`` is a place ("in livingroom", "in my home office", "in the office" read as the
  domain's ``living_room`` / ``home_office``); "Put groceries in fridge", "Sit in chair", "Carry groceries to
  kitchen" and "Oil dining room" carry none. A domain without rooms (WikiHow) reads no place.
- **required step**: the text of a parenthesis that ends the task: "Write an email (Walk to computer)", "Make
  tea (use the kettle)". A qualifier is not a step and stays in the task: one that opens with a preposition
  ("(for Kids)", "(or Any Other Pet)"), has no word ("(20s+)"), or, in a "How to" title, is in Title Case
  ("How to Win Your Crush (Girls)", "(Junior High)"): WikiHow's titles carry such qualifiers, its required
  steps are in sentence case. An empty "()" names no step.
- **composite goal**: parts joined by the data set's marker "A and Task: B", always; and in plain words by
  "A, then B", "A then B", "A and then B", "A and B" (and "A, B and C") where the part after the joiner reads
  as a task of its own. In a task written in sentence case, a part that opens with a capital does, as the data
  set joins two titles ("Homework and Pet dog", "Play games and Turking"). Otherwise, after "then", a part
  whose first word the tagger reads as a verb (tagged alone, as an imperative); after "and" or a comma, a verb
  phrase of two words or more whose verb the tagger reads as one alone and also either in the sentence or
  before a determiner, pronoun, particle or "to" ("and wash the dishes", "and take out the trash", "and go to
  bed").
  One word after "and" is the same task's object ("Buy milk and bread", "Turn on TV and sit"), and two verbs
  before one object share it ("Salt and pepper the steak", "Wash and dry the dishes"). A "How to" title is one
  WikiHow article and is split only at "and Task:". Each part is parsed as a task, with its own place and step.

Everything is read outside parentheses, and a task with none of these is ``Condition.kind == "none"``: the
planner plans it as before. ``parse`` never raises: a task it cannot read has no condition.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from plan_kg.knowledge import room_named as domain_room
from plan_kg.parsing import MAX_TASK_CHARS, one_line, tag

# Words for a room that are not its name; each applies only where the domain has that room.
ROOM_ALIASES = {
    "office": "home_office",
    "study": "home_office",
    "lounge": "living_room",
    "sitting room": "living_room",
    "family room": "living_room",
    "restroom": "bathroom",
    "washroom": "bathroom",
}
PLACE_PREPOSITIONS = ("in", "inside")
# Free text (WikiHow): a step at this cosine or more to the required step says it; below, it is another step (the
# references hold the required step at 1.0, the nearest other article's closest step is at most 0.88).
SAME_STEP = 0.9
DETERMINERS = ("the", "my", "our", "your", "his", "her", "their", "a")
# A parenthesis opening with one of these qualifies the title ("(for Kids)"); it names no step.
QUALIFIER_OPENERS = frozenset({"for", "or", "and", "with", "without", "by", "from", "of", "to", "in", "on", "at",
                               "about", "ages", "age", "e.g.", "i.e.", "incl", "including", "especially", "not"})
SMALL_WORDS = frozenset({"a", "an", "the", "and", "or", "of", "for", "to", "in", "on", "at", "by", "with", "as"})
# What may follow the verb of a verb phrase: a determiner, a possessive or other pronoun, a particle, "to".
VERB_PHRASE_FOLLOWERS = frozenset({"DT", "PRP$", "PRP", "RP", "TO"})
VERB_TAGS = ("VB", "VBP", "VBD")
# Joiners of a composite, longest first so that ", and then " is one joiner. "task" is the data set's marker.
_JOINER = re.compile(r"\s+and\s+task:\s*|,?\s+and\s+then\s+|,\s*then\s+|\s+then\s+|,?\s+and\s+|,\s+", re.IGNORECASE)


@dataclass(frozen=True)
class Condition:
    """A task and what it asks of the plan beyond its base task (see the module's docstring for the forms)."""

    task: str  # as given, white space collapsed
    base: str  # the task without its condition: what retrieval, the graph and the prompt should read
    place: str | None = None  # the domain room the plan must go to first (as the domain names it)
    required: str | None = None  # a step the plan must hold, as written (the planner translates it)
    parts: tuple[Condition, ...] = ()  # a composite's goals in order, each a Condition of its own

    @property
    def kind(self) -> str:
        """ "none", "place", "step", "place+step" or "composite" (whose parts have kinds of their own)."""
        if self.parts:
            return "composite"
        return "+".join(name for name, value in (("place", self.place), ("step", self.required)) if value) or "none"

    def __bool__(self) -> bool:
        return self.kind != "none"

    @property
    def goals(self) -> tuple[Condition, ...]:
        """What to plan, one goal after another: a composite's parts, or the task itself."""
        return self.parts or (self,)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form, for the plan's trace."""
        return {"task": self.task, "base": self.base, "kind": self.kind, "place": self.place,
                "required": self.required, "parts": [part.to_dict() for part in self.parts]}


def parse(task: str, rooms: Sequence[str] = ()) -> Condition:
    """The condition of ``task``; places are read only as one of ``rooms`` (the domain's, ``Domain.rooms``)."""
    text = one_line(str(task))
    if len(text) > MAX_TASK_CHARS:  # the planner refuses such a task; its words are not worth tagging
        return Condition(text, text)
    body = re.sub(r"^task:\s*", "", text, flags=re.IGNORECASE)
    rooms = tuple(rooms)
    opening, body = _leading_place(body, rooms)
    pieces = _split(body)
    if len(pieces) > 1:
        parts = [_simple(piece, piece, rooms) for piece in pieces]
        if opening and parts[0].place is None:  # "In the kitchen, make tea and wash up": the plan opens there
            parts[0] = Condition(parts[0].task, parts[0].base, opening, parts[0].required)
        return Condition(text, " and ".join(part.base for part in parts), parts=tuple(parts))
    simple = _simple(body, text, rooms)
    if opening and simple.place is None:
        return Condition(text, simple.base, opening, simple.required)
    return simple if simple else Condition(text, text)  # no condition: the task is planned as written


def room_named(phrase: str, rooms: Sequence[str]) -> str | None:
    """The room of ``rooms`` that ``phrase`` names ("living room", "livingroom", "the office"), if any."""
    words = [w for w in re.split(r"[\s_-]+", phrase.lower().strip(" .,!?")) if w and w not in DETERMINERS]
    alias = ROOM_ALIASES.get(" ".join(words))
    if alias in rooms:
        return alias
    return domain_room(" ".join(words), tuple(rooms)) if words else None


def _simple(text: str, given: str, rooms: tuple[str, ...]) -> Condition:
    """One task's place and required step, read from its end (either may come last)."""
    base, place, required = text.strip(), None, None
    for _ in range(2):
        if place is None:
            rest, place = _trailing_place(base, rooms)
            base = rest
        if required is None and base.endswith(")"):
            rest, required = _trailing_step(base)
            base = rest
    base = base.strip(" ,;")
    if not any(ch.isalnum() for ch in base):  # "(Walk to computer)", "in the kitchen", "$(...)": no task left
        return Condition(given, text.strip())
    return Condition(given, base, place, required)


def _leading_place(text: str, rooms: tuple[str, ...]) -> tuple[str | None, str]:
    """ "In the kitchen, make tea": the room and the rest (the comma ends the room's words)."""
    words = text.split()
    if not rooms or len(words) < 3 or words[0].lower() not in PLACE_PREPOSITIONS:
        return None, text
    for end in range(1, min(len(words) - 1, 5)):
        if words[end].endswith(","):
            room = room_named(" ".join(words[1:end + 1]), rooms)
            return (room, " ".join(words[end + 1:])) if room else (None, text)
    return None, text


def _trailing_place(text: str, rooms: tuple[str, ...]) -> tuple[str, str | None]:
    words = text.split()
    if not rooms:
        return text, None
    for size in (1, 2, 3):  # the room's words, with a determiner or none, after "in"
        at = len(words) - size - 1
        if at < 1:
            break
        if words[at].lower() in PLACE_PREPOSITIONS:
            room = room_named(" ".join(words[at + 1:]), rooms)
            if room:
                return " ".join(words[:at]), room
    return text, None


def _trailing_step(text: str) -> tuple[str, str | None]:
    """``text`` without its final parenthesis, and the step it names (None for a qualifier, kept in the text)."""
    depth, start = 0, None
    for index in range(len(text) - 1, -1, -1):
        depth += {")": 1, "(": -1}.get(text[index], 0)
        if depth == 0:
            start = index
            break
    if start is None:  # unbalanced: read as words, not as a step
        return text, None
    outside, inner = text[:start].rstrip(), text[start + 1:-1].strip().rstrip(".,").strip()
    if not inner:
        return outside, None
    if _qualifier(inner, outside):
        return text, None
    return outside, inner


def _qualifier(inner: str, outside: str) -> bool:
    words = inner.split()
    lettered = [w for w in words if w[0].isalpha()]
    if not lettered or words[0].lower() in QUALIFIER_OPENERS:
        return True
    return _is_how_to(outside) and all(w[0].isupper() for w in lettered if w.lower() not in SMALL_WORDS)


def _is_how_to(text: str) -> bool:
    return text.lower().startswith("how to ")


def _split(text: str) -> list[str]:
    """The parts of a composite goal (one part where there is none), split at the joiners outside parentheses."""
    joints = [m for m in _JOINER.finditer(text) if _depth(text, m.start()) == 0]
    if not joints:
        return [text]
    bounds, previous = [], 0
    for joint in joints:
        bounds.append((previous, joint.start()))
        previous = joint.end()
    bounds.append((previous, len(text)))
    explicit_only = _is_how_to(text)
    parts, joined = [list(bounds[0])], []
    for joint, (start, end) in zip(joints, bounds[1:], strict=True):
        kind = _joiner_kind(joint.group())
        left, piece = text[parts[-1][0]:parts[-1][1]], text[start:end]
        if kind == "task" or (not explicit_only and _starts_task(left, piece, kind)):
            parts.append([start, end])
            joined.append(kind)
        else:  # the joiner and the piece belong to the part before
            parts[-1][1] = end
    # A comma alone joins goals only in a list that an "and" or a "then" ends ("A, B and C").
    if all(kind == "comma" for kind in joined):
        return [text]
    found = [text[start:end].strip() for start, end in parts]
    return found if all(found) else [text]


def _depth(text: str, at: int) -> int:
    return text[:at].count("(") - text[:at].count(")")


def _joiner_kind(joiner: str) -> str:
    joiner = joiner.lower()
    if "task:" in joiner:
        return "task"
    if "then" in joiner:
        return "then"
    return "and" if "and" in joiner else "comma"


def _words(text: str) -> list[str]:
    from nltk.tokenize import wordpunct_tokenize

    return [w for w in wordpunct_tokenize(text.lower()) if any(ch.isalnum() for ch in w)]


def _starts_task(left: str, piece: str, kind: str) -> bool:
    """Whether ``piece``, after ``left`` and a joiner of ``kind``, reads as a task of its own."""
    words, before = _words(piece), _words(left)
    if not words or not before:
        return False
    if _capital_start(piece) and _sentence_case(left):
        return True
    alone = tag(words)
    if kind == "then":
        return alone[0][1] in VERB_TAGS
    if len(words) < 2 or len(before) < 2:  # "and bread": an object; "Salt and pepper the steak": one verb's object
        return False
    in_sentence = tag([*before, "," if kind == "comma" else "and", *words])[len(before) + 1][1]
    return alone[0][1] in VERB_TAGS and (in_sentence.startswith("VB") or alone[1][1] in VERB_PHRASE_FOLLOWERS)


def _capital_start(text: str) -> bool:
    first = text.split()[0] if text.split() else ""
    return first[:1].isupper() and not first.isupper()  # "TV" is an acronym, not a title's start


def _sentence_case(text: str) -> bool:
    """No word but the first is capitalized, acronyms and numbers aside ("Watch TV", "Write  school paper")."""
    rest = [w for w in text.split()[1:] if w[0].isalpha() and not w.isupper()]
    return all(w[0].islower() for w in rest)
