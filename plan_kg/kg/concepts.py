"""Concept text: the one normalization every store applies on import and on lookup, and lookup fallbacks."""

# Words that never name a concept on their own; dropped from the front of a phrase before a lookup.
_DETERMINERS = frozenset(
    ("a", "an", "the", "my", "your", "his", "her", "its", "our", "their", "this", "that", "these", "those", "some")
)
# ConceptNet says a person's own things with "your" ("brush your tooth", "wash your face"): a task says "my".
_POSSESSIVES = frozenset(("my", "his", "her", "our", "their"))
# Plurals that no suffix rule undoes, as ConceptNet-100K lemmatises them ("brush your tooth").
_IRREGULAR = {"teeth": "tooth", "feet": "foot", "mice": "mouse", "children": "child", "people": "person",
              "men": "man", "women": "woman", "knives": "knife", "leaves": "leaf", "shelves": "shelf"}


def normalize(text: str) -> str:
    """Lower case, underscores to spaces, runs of whitespace (newlines included) to one space, trimmed."""
    return " ".join(text.replace("_", " ").lower().split())


def singular(word: str) -> str:
    """A naive English singular, good enough for a fallback lookup ("cups" -> "cup", "dishes" -> "dish")."""
    if word in _IRREGULAR:
        return _IRREGULAR[word]
    if len(word) > 4 and word.endswith("ies"):
        return word[:-3] + "y"
    if len(word) > 4 and word.endswith(("ches", "shes", "sses", "xes")):
        return word[:-2]
    if len(word) > 3 and word.endswith("s") and not word.endswith(("ss", "us", "is")):
        return word[:-1]
    return word


def _verb_stems(word: str) -> list[str]:
    # ConceptNet-100K is lemmatised ("live room" for "living room"); try the likely stems of an -ing word.
    if len(word) < 6 or not word.endswith("ing"):
        return []
    stem = word[:-3]
    stems = [stem + "e", stem]
    if stem[-1] == stem[-2]:  # running -> run
        stems.append(stem[:-1])
    return stems


def candidates(text: str) -> list[str]:
    """The concept texts to try for ``text``, best first: exact, without determiners, singular, -ing stems,
    "your" for an inner possessive and its singular, the phrase less an inner measure ("a cup of"), the head noun
    (last word) and its singular."""
    exact = normalize(text)
    words = exact.split(" ")
    while len(words) > 1 and words[0] in _DETERMINERS:
        words = words[1:]
    rest, last = words[:-1], words[-1]
    found = [exact, " ".join(words), " ".join([*rest, singular(last)])]
    for index, word in enumerate(words):
        found.extend(" ".join([*words[:index], stem, *words[index + 1 :]]) for stem in _verb_stems(word))
    yours = ["your" if word in _POSSESSIVES else word for word in words]
    if yours != words:
        found += [" ".join(yours), " ".join([*yours[:-1], singular(last)])]
    for index in range(1, len(words) - 3):  # a measure of a thing is the thing: "make a cup of coffee" -> make coffee
        if words[index] in ("a", "an") and words[index + 2] == "of":
            found.append(" ".join([*words[:index], *words[index + 3 :]]))
    found += [last, singular(last)]  # English noun phrases put the head noun last
    return [candidate for index, candidate in enumerate(found) if candidate and candidate not in found[:index]]


def resolve(texts, existing) -> dict[str, str | None]:
    """Map each text to its first candidate that ``existing(candidates) -> set`` reports stored, or None."""
    options = {text: candidates(text) for text in texts}
    present = existing(sorted({c for cs in options.values() for c in cs}))
    return {text: next((c for c in cs if c in present), None) for text, cs in options.items()}
