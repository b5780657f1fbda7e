"""Write a ConceptNet 5.7-shaped assertions dump (gzip), for measuring an import at full size.

    python benchmarks/conceptnet_dump.py /work/bench-data/assertions-34m.csv.gz [--rows 34074917] [--seed 0]

The real dump (``conceptnet-assertions-5.7.0.csv.gz``, 34,074,917 rows) cannot be downloaded here; this
writes rows in its exact layout, as in ../shared/data/conceptnet/assertions-sample.csv::

    /a/[/r/Rel/,/c/lang/start/,/c/lang/end/]<TAB>/r/Rel<TAB>/c/lang/start[/pos[/...]]<TAB>/c/lang/end<TAB>{json}

with the JSON info column holding ``dataset``, ``license``, ``sources``, ``weight`` and, for the crowd-sourced
English rows, ``surfaceText``/``surfaceStart``/``surfaceEnd``. The mix follows the real dump's rough shape
(approximate shares, not its exact counts): about 10 % of the rows are English-English, and among them
RelatedTo, FormOf, DerivedFrom, HasContext, IsA and Synonym dominate while the household relations PLAN uses
are a few per cent; the other 90 % are other languages (Japanese, French, German, ... among themselves),
cross-language rows (``/c/ja/...`` to ``/c/en/...``) and ExternalURL rows whose end is a URL. Concept texts
are made-up words, drawn with a steep power law so that a few concepts have thousands of edges and most
have one or two, as in ConceptNet; some repeat an earlier triple from another source. Rows are written as
they are drawn: memory stays a few megabytes whatever ``--rows`` says.
"""

import argparse
import gzip
import itertools
import json
import random
import sys
import time

ROWS = 34_074_917  # conceptnet-assertions-5.7.0.csv
ENGLISH_SHARE = 0.10
# English-English rows by relation, roughly as in ConceptNet 5.7 (the share of each, not its exact count).
ENGLISH = {
    "RelatedTo": 1700, "FormOf": 380, "DerivedFrom": 325, "HasContext": 230, "IsA": 230, "Synonym": 220,
    "EtymologicallyRelatedTo": 60, "AtLocation": 28, "UsedFor": 40, "HasSubevent": 25, "CapableOf": 23,
    "HasPrerequisite": 23, "Antonym": 20, "HasProperty": 18, "MotivatedByGoal": 9, "ReceivesAction": 6,
    "Causes": 16, "PartOf": 13, "HasA": 6, "CausesDesire": 5, "Desires": 3, "MadeOf": 2, "DistinctFrom": 3,
    "HasFirstSubevent": 3, "HasLastSubevent": 3, "SimilarTo": 30, "SymbolOf": 1, "LocatedNear": 1,
    "CreatedBy": 1, "DefinedAs": 2, "MannerOf": 12, "NotDesires": 3, "NotCapableOf": 1, "NotHasProperty": 1,
    "dbpedia/genre": 2, "dbpedia/occupation": 1, "InstanceOf": 1, "ExternalURL": 0,
}
# The other rows: same-language pairs, cross-language pairs (one side English) and links out of ConceptNet.
OTHER_KINDS = {"same": 55, "cross": 20, "url": 25}
OTHER_RELATIONS = {"Synonym": 30, "RelatedTo": 25, "FormOf": 20, "DerivedFrom": 8, "IsA": 5, "HasContext": 4,
                   "EtymologicallyRelatedTo": 4, "Antonym": 2, "SimilarTo": 1, "AtLocation": 1}
LANGUAGES = {"fr": 20, "ja": 12, "de": 12, "it": 8, "es": 8, "ru": 7, "pt": 5, "nl": 5, "fi": 5, "zh": 5, "sv": 3,
             "la": 3, "pl": 3, "mul": 2, "ms": 2, "hu": 2, "ar": 1, "ko": 1}
POS = ("", "", "", "", "/n", "/v", "/a", "/n/wn/artifact", "/v/wn/motion", "/n/wikt/en_1")
SYLLABLES = [c + v for c in "bcdfghjklmnprstvwz" for v in "aeiou"] + ["th", "sh", "ch", "st", "tr", "er", "an"]
ENGLISH_CONCEPTS = 1_500_000
OTHER_CONCEPTS = 6_000_000

# The info column: a few fixed shapes, weights from the real dump's common values.
SOURCES = {
    "/d/conceptnet/4/en": '[{"activity": "/s/activity/omcs/omcs1_possibly_free_text", '
                          '"contributor": "/s/contributor/omcs/user%d"}]',
    "/d/wiktionary/en": '[{"contributor": "/s/resource/wiktionary/en", "process": "/s/process/wikiparsec/2"}]',
    "/d/verbosity": '[{"contributor": "/s/resource/verbosity"}]',
    "/d/wordnet/3.1": '[{"contributor": "/s/resource/wordnet/rdf/3.1"}]',
    "/d/opencyc": '[{"contributor": "/s/resource/opencyc/2012"}]',
}
LICENSES = {"/d/conceptnet/4/en": "cc:by/4.0", "/d/verbosity": "cc:by/4.0"}
WEIGHTS = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 0.5, 0.25, 1.5, 2.828, 3.464, 4.0, 6.633)
URL_SITES = ("http://dbpedia.org/resource/", "http://wikidata.dbpedia.org/resource/Q", "http://sw.opencyc.org/concept/")


def word(number: int) -> str:
    """A made-up word (or two, joined by "_") for a concept number: the same number, the same text."""
    parts = []
    number += 1
    while number:
        number, digit = divmod(number, len(SYLLABLES))
        parts.append(SYLLABLES[digit])
    text = "".join(parts)
    return text if len(text) < 7 else f"{text[:4]}_{text[4:]}"


def draw(rng: random.Random, table: dict):
    names, weights = zip(*table.items(), strict=True)
    cumulative = list(itertools.accumulate(weights))  # given once: choices() would add them up at every call
    return lambda: rng.choices(names, cum_weights=cumulative)[0]


def rows(count: int, seed: int):
    rng = random.Random(seed)
    english_relation, other_relation = draw(rng, ENGLISH), draw(rng, OTHER_RELATIONS)
    language, kind = draw(rng, LANGUAGES), draw(rng, OTHER_KINDS)
    recent: list[tuple] = []  # a few recent English triples, repeated now and then from another source
    for _ in range(count):
        if rng.random() < ENGLISH_SHARE:
            if recent and rng.random() < 0.03:
                relation, start, end = rng.choice(recent)
            else:
                relation = english_relation()
                start = word(int(ENGLISH_CONCEPTS * rng.random() ** 3))
                end = word(int(ENGLISH_CONCEPTS * rng.random() ** 2))
                if len(recent) < 1000:
                    recent.append((relation, start, end))
                else:
                    recent[rng.randrange(1000)] = (relation, start, end)
            start_lang = end_lang = "en"
            dataset = "/d/conceptnet/4/en" if relation in ("AtLocation", "UsedFor", "CapableOf", "HasSubevent",
                                                            "HasPrerequisite", "Causes", "MotivatedByGoal") \
                else rng.choice(("/d/wiktionary/en", "/d/verbosity", "/d/wordnet/3.1"))
        else:
            how = kind()
            relation = "ExternalURL" if how == "url" else other_relation()
            start_lang = language()
            end_lang = start_lang if how in ("same", "url") else "en"
            if how == "cross" and rng.random() < 0.3:
                start_lang, end_lang = "en", start_lang
            start = word(int(OTHER_CONCEPTS * rng.random() ** 2))
            end = word(int(OTHER_CONCEPTS * rng.random() ** 2))
            dataset = f"/d/wiktionary/{start_lang}" if how != "url" else "/d/opencyc"
        weight = rng.choice(WEIGHTS)
        start_uri = f"/c/{start_lang}/{start}"
        end_uri = f"{rng.choice(URL_SITES)}{end}" if relation == "ExternalURL" else f"/c/{end_lang}/{end}"
        sources = SOURCES.get(dataset, SOURCES["/d/wiktionary/en"])
        if "%d" in sources:
            sources = sources % rng.randrange(20000)
        info = (f'{{"dataset": "{dataset}", "license": "{LICENSES.get(dataset, "cc:by-sa/4.0")}", '
                f'"sources": {sources}')
        if dataset == "/d/conceptnet/4/en":
            surface = {"surfaceEnd": end.replace("_", " "), "surfaceStart": start.replace("_", " "),
                       "surfaceText": f"[[{start.replace('_', ' ')}]] is related to [[{end.replace('_', ' ')}]]"}
            info += ", " + json.dumps(surface, ensure_ascii=False)[1:-1]
        info += f', "weight": {weight}}}'
        yield (f"/a/[/r/{relation}/,{start_uri}/,{end_uri}/]\t/r/{relation}\t{start_uri}{rng.choice(POS)}\t"
               f"{end_uri}\t{info}\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", help="the .csv.gz to write (keep it out of the repository)")
    parser.add_argument("--rows", type=int, default=ROWS)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    started = time.perf_counter()
    with gzip.open(args.out, "wt", encoding="utf-8", compresslevel=6) as out:
        batch = []
        for number, row in enumerate(rows(args.rows, args.seed), 1):
            batch.append(row)
            if len(batch) == 10000:
                out.write("".join(batch))
                batch.clear()
            if number % 1_000_000 == 0:
                print(f"{number:,} rows, {time.perf_counter() - started:.0f} s", file=sys.stderr, flush=True)
        out.write("".join(batch))
    print(f"wrote {args.rows:,} rows to {args.out} in {time.perf_counter() - started:.0f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
