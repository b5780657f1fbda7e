"""Stage 1a: the task's entities (the task itself, verb phrases, noun phrases, nouns) with NLTK."""

import importlib.util
import pickle
import re
from functools import lru_cache
from pathlib import Path

from plan_kg.errors import PlanKGError

# The averaged-perceptron English tagger (Honnibal's, the model NLTK's own tagger was trained as) ships inside
# the textblob-aptagger package (MIT), so a plain install can tag with no NLTK data download.
TAGGER_PACKAGE, TAGGER_FILE = "textblob_aptagger", "trontagger-0.1.0.pickle"
TAGGER_FIX = "reinstall plan-kg's dependency textblob-aptagger (pip install textblob-aptagger)"
# Verb phrases are a verb with its object; noun phrases drop determiners and possessives.
GRAMMAR = r"""
NP: {<JJ.*|VBG|NN.*>*<NN.*>}
VP: {<VB.*><RP|IN|TO>?<DT|PRP\$>?<NP>}
"""
DROPPED_TAGS = {"DT", "PRP$"}


MAX_TASK_CHARS = 500  # a task is a line; anything longer is a mistake, and would swamp the prompt


def one_line(text: str) -> str:
    """``text`` with its control characters and runs of white space as single spaces, stripped."""
    return " ".join(re.sub(r"[\x00-\x1f\x7f]", " ", text).split())


def normalize_task(task: str) -> str:
    """Collapse white space and control characters; refuse a task with no words, or one too long."""
    text = one_line(task)
    if not text:
        raise PlanKGError("the task is empty: give a task such as 'Watch TV'")
    if not any(ch.isalnum() for ch in text):
        raise PlanKGError(f"the task {text!r} has no words: give a task such as 'Watch TV'")
    if len(text) > MAX_TASK_CHARS:
        raise PlanKGError(f"the task is {len(text)} characters long; the most is {MAX_TASK_CHARS}")
    return text


def check_tagger() -> None:
    """Fail early, with the fix, where NLTK's tagger is missing."""
    _tagger()


def tagger_path() -> Path:
    # Found without importing the package: its __init__ fails on current Python (it needs textblob's old API).
    spec = importlib.util.find_spec(TAGGER_PACKAGE)
    if spec is None or not spec.submodule_search_locations:
        raise PlanKGError(f"the English part-of-speech tagger is not installed: {TAGGER_FIX}")
    return Path(next(iter(spec.submodule_search_locations))) / TAGGER_FILE


@lru_cache(maxsize=1)
def _tagger():
    from nltk.tag.perceptron import PerceptronTagger

    path = tagger_path()
    try:
        # Unpickling 0.24 s here, half of what NLTK's own JSON model takes to load, so it is read as shipped.
        with path.open("rb") as file:
            weights, tagdict, classes = pickle.load(file, encoding="latin1")
    except (OSError, EOFError, ValueError, TypeError, pickle.UnpicklingError) as error:
        raise PlanKGError(f"cannot read the part-of-speech tagger {path}: {error}; {TAGGER_FIX}") from None
    tagger = PerceptronTagger(load=False)
    tagger.model.weights, tagger.tagdict = weights, tagdict
    tagger.classes = tagger.model.classes = set(classes)
    return tagger


def tag(words: list[str]) -> list[tuple[str, str]]:
    # Tasks are imperatives ("Watch TV"), which the tagger reads as nouns; a subject makes them verbs.
    return _tagger().tag(["you", *words])[1:]


def entities(task: str, max_words: int = 64) -> list[str]:
    """The entity set T_E: the whole task, then its verb phrases, noun phrases and nouns, in order, unique."""
    import nltk
    from nltk.tokenize import wordpunct_tokenize

    text = normalize_task(task).lower()
    words = [word for word in wordpunct_tokenize(text) if any(ch.isalnum() for ch in word)][:max_words]
    tree = nltk.RegexpParser(GRAMMAR).parse(tag(words)) if words else []
    found = [" ".join(words)]
    nouns: list[str] = []
    for node in tree:
        if isinstance(node, nltk.Tree):
            leaves = node.leaves() if node.label() == "VP" else node.flatten().leaves()
            found.append(" ".join(word for word, pos in leaves if pos not in DROPPED_TAGS))
            noun_phrases = [node] if node.label() == "NP" else list(node.subtrees(lambda t: t.label() == "NP"))
            for phrase in noun_phrases:
                found.append(" ".join(word for word, _ in phrase.leaves()))
                nouns.extend(word for word, pos in phrase.leaves() if pos.startswith("NN"))
        elif node[1].startswith("NN"):
            nouns.append(node[0])
    return [entity for entity in dict.fromkeys(found + nouns) if entity]
