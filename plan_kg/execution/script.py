"""RobotHow steps as VirtualHome script lines: ``walk to kitchen`` -> ``[WALK] <kitchen> (1)``.

Every RobotHow step is one of a few verb patterns (``actions.json`` of the Language-Planner release has
no other). Object names become VirtualHome names: lower case, spaces as underscores (the human programs
say "Home office", the admissible steps ``home_office``). A step that fits no pattern, or whose object
name holds characters a script line cannot carry, is a conversion failure, counted apart from what the
simulator refuses.
"""

import re
from dataclasses import dataclass

# (pattern, action, number of objects). Longer verbs first: "put back x" before "put x on y".
_PATTERNS = [
    (r"(?:walk|go) to (.+)", "WALK"),
    (r"run to (.+)", "RUN"),
    (r"look at (.+)", "LOOKAT"),
    (r"point at (.+)", "POINTAT"),
    (r"turn to (.+)", "TURNTO"),
    (r"switch on (.+)", "SWITCHON"),
    (r"turn on (.+)", "SWITCHON"),
    (r"switch off (.+)", "SWITCHOFF"),
    (r"turn off (.+)", "SWITCHOFF"),
    (r"plug in (.+)", "PLUGIN"),
    (r"plug out (.+)", "PLUGOUT"),
    (r"put back (.+)", "PUTOBJBACK"),
    (r"put on (.+)", "PUTON"),
    (r"take off (.+)", "PUTOFF"),
    (r"put (.+?) (?:in|into|inside) (.+)", "PUTIN"),
    (r"put (.+?) on (.+)", "PUTBACK"),
    (r"pour (.+?) (?:into|in|on) (.+)", "POUR"),
    (r"sit on (.+)", "SIT"),
    (r"sit (?:down )?(?:at|in) (.+)", "SIT"),
    (r"lie on (.+)", "LIE"),
    (r"type on (.+)", "TYPE"),
    (r"stand up", "STANDUP"),
    (r"wake up", "WAKEUP"),
    (r"sleep", "SLEEP"),
    (r"(find|grab|open|close|drink|read|wash|watch|wipe|touch|rinse|scrub|squeeze|pull|push|move|drop|eat|cut"
     r"|greet|release) (.+)", None),
]
_COMPILED = [(re.compile(f"^{pattern}$"), action) for pattern, action in _PATTERNS]
_NAME = re.compile(r"^[a-z0-9][a-z0-9_'\-]*$")


class ConversionError(ValueError):
    """A step that is no VirtualHome script line (unknown verb, bad object name)."""


@dataclass(frozen=True)
class ScriptStep:
    """A step as a script line: the action and its object names (not yet grounded)."""

    step: str
    action: str
    objects: tuple[str, ...]

    def line(self, ids: tuple[int, ...] | None = None) -> str:
        ids = ids or (1,) * len(self.objects)
        return f"[{self.action}]" + "".join(f" <{name}> ({i})" for name, i in zip(self.objects, ids, strict=True))


def object_name(text: str) -> str:
    """``"Kitchen counter"`` -> ``"kitchen_counter"``; refuses what a script line cannot hold."""
    name = "_".join(text.strip().lower().split())
    if not _NAME.match(name):
        raise ConversionError(f"object name {text.strip()!r} has characters no VirtualHome object name has")
    return name


def to_script(step: str) -> ScriptStep:
    """One RobotHow step (``"put cup on table"``) as a script step (``PUTBACK``, ``("cup", "table")``)."""
    text = " ".join(str(step).strip().lower().rstrip(".").split())
    if not text:
        raise ConversionError("empty step")
    for pattern, action in _COMPILED:
        match = pattern.match(text)
        if match is None:
            continue
        groups = match.groups()
        if action is None:  # "<verb> <object>": the verb is the action
            action, groups = groups[0].upper(), groups[1:]
        return ScriptStep(str(step), action, tuple(object_name(g) for g in groups))
    raise ConversionError(f"unknown verb in {text!r}: no VirtualHome action reads it")
