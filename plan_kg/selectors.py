"""Step selectors: how the step loop picks the next admissible step (plugins of the kind ``step_selectors``).

- ``generate`` (the paper's): the model writes the next line greedily and the line is translated to its
  nearest admissible steps; they are ranked by cosine, and the plan stops when the best is below the
  threshold or the model writes nothing.
- ``score``: the model chooses among a shortlist of admissible steps instead of writing free text. The
  shortlist is the steps of the retrieved programs, the knowledge hints P^_G (candidates only, not prompt
  text, unless ``hints_in_prompt``) and the domain's "Done". The ``width`` candidates whose first word the
  model finds likeliest after the prompt (free: the prompt's own pass gives it; ties go to the steps nearest
  the plan's position in the programs), and "Done", are scored by their mean token log-probability (newline
  included, as one batch on the prompt's key/value cache, the output layer restricted to the domain's
  words), less ``repeat_penalty`` for each time the plan already holds the step, plus ``hint_bonus`` for a
  hint; the rest rank after them. The plan stops when "Done" wins, or at the median length of the retrieved
  programs (``length_stop``); its options are ``ScoreOptions``. Without retrieved programs (a domain with no
  pool) there is nothing to choose among, and it writes the step as ``generate`` does.

A selector returns every candidate it scored, best first, so a caller that cannot carry a step out (an
executor) can take the next one. A selector class names its options class (``options``, a
``plan_kg.options.Options``) and is made from one: ``ScoreSelector(ScoreOptions(width=4))``.
"""

import statistics
from dataclasses import dataclass
from typing import cast

from plan_kg.errors import PlanKGError
from plan_kg.generation import GenerationOptions
from plan_kg.options import Options, option
from plan_kg.protocols import Admissible, Choice, Scored, ScoringBackend, StepContext

MAX_NEW_TOKENS = 24  # a step is about 8 tokens; this leaves room and bounds a runaway line
ALTERNATIVES = 5  # nearest admissible steps the generate selector ranks for a line
HINT_DISTANCE = 2  # a hint's place in the plan, for the score selector's tie-break (it has none in a program)
KNOWLEDGE = ("hint", "object", "goal")  # the candidates the graph gave, not the retrieved programs


def display(step: str) -> str:
    """A step as the prompt shows it and a human program writes it: "walk to living_room" -> "Walk to living room"."""
    text = " ".join(step.replace("_", " ").split())
    return text[:1].upper() + text[1:]


def build_prompt(task: str, steps: list[str], knowledge: list[str], exemplar: str | None = None) -> str:
    lines = [f"Task: {task}"]
    if knowledge:
        lines.append("Hints: " + "; ".join(knowledge))
    lines += [f"Step {number}: {step}" for number, step in enumerate(steps, 1)]
    lines.append(f"Step {len(steps) + 1}:")
    body = "\n".join(lines)
    return f"{exemplar}\n\n{body}" if exemplar else body


class GenerateSelector:
    """The paper's step: greedy free text, translated to the nearest admissible steps."""

    name = "generate"
    options = Options  # none of its own

    def __init__(self, options: Options | None = None):
        pass

    def choose(self, context: StepContext, steps: list[str]) -> Choice:
        options = GenerationOptions(n=1, max_new_tokens=MAX_NEW_TOKENS, temperature=0.0, stop=("\n",),
                                    seed=context.seed)
        prompt = build_prompt(context.task, steps, context.knowledge, context.exemplar)
        candidate = context.backend.generate([prompt], options)[0][0]
        # A small model sometimes copies the whole "Hints:" line; its first hint is the step it meant.
        text = " ".join(candidate.text.split(";")[0].split())
        if not text:
            return Choice([], text, "empty")
        if context.admissible is None:
            return Choice([Scored(text, candidate.logprob or 0.0, {"logprob": candidate.logprob})], text)
        ranked = [Scored(m.step, m.score, {"cosine": m.score}) for m in context.admissible.nearest(text, ALTERNATIVES)]
        stop = "below_threshold" if ranked[0].score < context.threshold else None
        return Choice(ranked, text, stop)


@dataclass(frozen=True)
class ScoreOptions(Options):
    """The ``score`` selector's options (``-o``, ``[plan]`` in config.toml, ``plan-kg options``)."""

    width: int = option(8, "Candidates scored in full each step: those whose first word is likeliest.")
    repeat_penalty: float = option(1.0, "Subtracted from a step's score once for each earlier use of it.",
                                   experiment=True)
    hint_bonus: float = option(1.0, "Added to a knowledge hint's score: a prior for the graph over the programs.",
                               experiment=True)
    object_bonus: float = option(0.0, "Added to the score of a step of the task's objects or a goal step.",
                                 experiment=True)
    length_stop: bool = option(True, "Stop at the median length of the retrieved programs.", experiment=True)
    hints_in_prompt: bool = option(False, "Show the hints on a \"Hints:\" line too, not only as candidates.",
                                   experiment=True)
    knowledge_in_full: bool = option(True, "Score the knowledge's candidates (hints, the task's objects, goal "
                                     "steps) in full every step, whatever their first word.", experiment=True)
    goal_wait: int = option(3, "Steps past the programs' median length a plan may take to reach a goal step.",
                            experiment=True)
    count_repairs: bool = option(False, "With --execute, the steps repairs take count toward the length stop (by "
                                 "default a plan may go on past them: they are the approach a program writes).",
                                 experiment=True)

    def check(self) -> None:
        if self.width < 1:
            raise PlanKGError("width must be at least 1")


class ScoreSelector:
    """The model's log-likelihood of each shortlisted admissible step, with a repeat penalty."""

    name = "score"
    options = ScoreOptions

    def __init__(self, options: ScoreOptions | None = None):
        options = options or ScoreOptions()
        self.bonus = {"hint": options.hint_bonus, "object": options.object_bonus, "goal": options.object_bonus}
        self.repeat_penalty = options.repeat_penalty
        self.length_stop = options.length_stop
        self.width = options.width
        self.hints_in_prompt = options.hints_in_prompt
        self.knowledge_in_full = options.knowledge_in_full
        self.goal_wait = options.goal_wait
        self.count_repairs = options.count_repairs

    def shortlist(self, context: StepContext) -> list[tuple[str, str]]:
        """(admissible step, source) of every candidate, without repeats, "Done" last."""
        if "shortlist" not in context.memo:
            found: dict[str, str] = {}
            positions: dict[str, list[int]] = {}  # where each step stands in the programs that hold it
            for program in context.programs:
                steps = list(program.steps)
                if context.admissible is not None:
                    steps = [m.step if m.score >= context.threshold else None for m in context.admissible.match(steps)]
                for position, step in enumerate(steps):
                    if step is not None:
                        found.setdefault(step, "program")
                        positions.setdefault(step, []).append(position)
            hints = context.knowledge
            if context.admissible is not None and hints:  # raw hints (an ablation) only as admissible steps
                hints = [m.step for m in context.admissible.match(hints) if m.score >= context.threshold]
            for source, steps in (("hint", hints), ("object", context.objects), ("goal", context.goals)):
                for step in steps:
                    found.setdefault(step, source)
            found.pop(context.done, None)
            found[context.done] = "done"
            context.memo["shortlist"] = list(found.items())
            context.memo["positions"] = positions
        return context.memo["shortlist"]

    def distance(self, context: StepContext, step: str, at: int) -> int:
        """How far ``step`` stands from position ``at`` in the programs (a hint: as if two steps away)."""
        positions = context.memo["positions"].get(step)
        return min(abs(position - at) for position in positions) if positions else HINT_DISTANCE

    def target_length(self, context: StepContext) -> int | None:
        lengths = [len(program.steps) for program in context.programs]
        return round(statistics.median(lengths)) if lengths and self.length_stop else None

    def choose(self, context: StepContext, steps: list[str]) -> Choice:
        if not context.programs:
            return GenerateSelector().choose(context, steps)
        target = self.target_length(context)
        # At the programs' length the plan ends, unless it has not reached a goal step yet: then it may go on. The
        # steps the simulator's repairs took (``context.repaired``) do not count, unless ``count_repairs``: they are
        # the approach a program writes in its own steps.
        reached = not context.goals or set(context.goals) & set(steps)
        length = len(steps) - (0 if self.count_repairs else context.repaired)
        if target is not None and length >= target and (reached or length >= target + self.goal_wait):
            return Choice([], stop="length")
        shortlist = self.shortlist(context)
        if not hasattr(context.backend, "score"):
            raise PlanKGError(f"the {context.backend.name!r} backend cannot score steps: use --selector generate")
        backend = cast(ScoringBackend, context.backend)
        if "vocabulary" not in context.memo:
            texts = context.admissible.steps if context.admissible is not None else [s for s, _ in shortlist]
            context.memo["vocabulary"] = backend.vocabulary(tuple(display(text) for text in texts))
        # The retrieved programs have no "Hints:" line; by default the hints are candidates, not prompt text.
        hints = [display(h) for h in context.knowledge] if self.hints_in_prompt else []
        prompt = build_prompt(context.task, [display(s) for s in steps], hints, context.exemplar)
        # The newline ends the step: a candidate that is only the start of a likelier step scores low on it.
        texts = [f" {display(step)}\n" for step, _ in shortlist]
        vocabulary = context.memo["vocabulary"]
        first = [tokens[0] for tokens in backend.score(prompt, texts, vocabulary, first_only=True)]
        # Steps that open with the same word ("Walk to ...") tie on it; the ones standing where the plan is
        # in the retrieved programs go first.
        distances = [self.distance(context, step, len(steps)) for step, _ in shortlist]
        order = sorted(range(len(texts)), key=lambda i: (-round(first[i], 3), distances[i]))
        full = list(dict.fromkeys(order[: self.width] + [i for i, (_, source) in enumerate(shortlist)
                                                         if self.knowledge_in_full and source in KNOWLEDGE]
                                  + [len(texts) - 1]))  # and "Done"
        scored = dict(zip(full, backend.score(prompt, [texts[i] for i in full], vocabulary), strict=True))
        ranked, rest = [], []
        for i, (step, source) in enumerate(shortlist):
            repeat = -self.repeat_penalty * steps.count(step)
            if i in scored:
                mean = sum(scored[i]) / len(scored[i])
                # The prior for the graph's steps holds until the plan has them (it must not pull one back in a
                # loop), from when the plan has the steps the graph puts before them, and for a last step at the end.
                ready = (step not in steps and all(before in steps for before in context.first.get(step, ()))
                         and (step not in context.last or target is None or len(steps) + 1 >= target))
                bonus = self.bonus.get(source, 0.0) if ready else 0.0
                parts = {"source": source, "logprob": mean, "repeat": repeat}
                ranked.append(Scored(step, mean + repeat + bonus, {**parts, "bonus": bonus} if bonus else parts))
            else:  # not scored in full: after those that were, by their first word
                parts = {"source": source, "first_word": first[i], "repeat": repeat}
                rest.append(Scored(step, first[i] + repeat, parts))
        ranked.sort(key=lambda scored: -scored.score)
        rest.sort(key=lambda scored: -scored.score)
        return Choice(ranked + rest)


def admissible_program(program, admissible: Admissible, threshold: float) -> list[str]:
    """A retrieved program's steps as the domain's admissible steps, those whose nearest is below ``threshold``
    left out (as the score selector's shortlist has them)."""
    return [m.step for m in admissible.match(list(program.steps)) if m.score >= threshold]


def programs_prompt(programs: list) -> str:
    """Retrieved programs as the exemplar text, each ending in "Done", in the order given (most similar last)."""
    from plan_kg.datasets import format_program

    return "\n\n".join(format_program(p.task, [display(s) for s in p.steps] + ["Done"]) for p in programs)
