"""The built-in generation backends (registered by ``plan_kg.default_plugins.backends``) and what they share.

Nothing here imports torch or transformers: the CLI imports every plugin at start-up.
"""

from collections.abc import Sequence

from plan_kg.generation import Candidate

_loaded: dict[tuple, object] = {}


def one_per_process(cls, model: str | None, options: dict):
    """One instance per process for each (backend, model, options): a second Planner does not reload the model."""
    model = model or cls.default_model  # None and the default's name are the same model
    try:
        key = (cls.__module__, cls.__qualname__, model, tuple(sorted(options.items())))
        hash(key)
    except TypeError:  # an unhashable option: build a fresh one rather than guess
        return cls(model=model, **options)
    if key not in _loaded:
        _loaded[key] = cls(model=model, **options)
    return _loaded[key]


def stop_index(text: str, stops: Sequence[str]) -> int:
    """Where the first stop string starts in ``text``, or -1."""
    found = [i for i in (text.find(stop) for stop in stops if stop) if i >= 0]
    return min(found) if found else -1


def cut_at_stop(text: str, starts: Sequence[int], logprobs: Sequence[float], stops: Sequence[str]) -> Candidate:
    """Cut ``text`` before its first stop string, scored by the mean log-probability of the tokens kept.

    ``starts[i]`` is where token i begins in ``text``. A token that begins at or after the cut (the stop
    string's own token) is not counted; when none is left the first token stands for the candidate, so an
    empty step is still scored. No log-probabilities give None.
    """
    cut = stop_index(text, stops)
    if cut >= 0:
        text = text[:cut]
    kept = [lp for start, lp in zip(starts, logprobs, strict=True) if start < len(text)] or list(logprobs[:1])
    return Candidate(text, sum(kept) / len(kept) if kept else None)
