"""Build plan-kg's packaged starter graph from ConceptNet-100K (../shared/data/conceptnet/cn100k.tsv).

Keeps the household relations (plan_kg.knowledge.HOUSEHOLD_RELATIONS), normalizes the texts, drops
repeats and writes sorted triples to plan_kg/data/starter-graph.tsv.gz (a gzip with no timestamp, so the
same input gives the same bytes). Run: python scripts/build_starter_graph.py [CN100K_TSV]
"""

import gzip
import sys
from pathlib import Path

from plan_kg.kg.conceptnet import ConceptNetReader
from plan_kg.kg.concepts import normalize
from plan_kg.knowledge import HOUSEHOLD_RELATIONS

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT.parent / "shared" / "data" / "conceptnet" / "cn100k.tsv"
TARGET = ROOT / "plan_kg" / "data" / "starter-graph.tsv.gz"


def main(source: Path = SOURCE) -> None:
    reader = ConceptNetReader(source, relations=HOUSEHOLD_RELATIONS)
    rows = sorted({(relation, normalize(head), normalize(tail)) for head, relation, tail, _ in reader})
    text = "".join(f"{relation}\t{head}\t{tail}\n" for relation, head, tail in rows)
    with open(TARGET, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", mtime=0, filename="") as out:
        out.write(text.encode("utf-8"))
    print(f"{TARGET.relative_to(ROOT)}: {len(rows)} edges from {reader.counts.rows_read} rows of {source.name}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else SOURCE)
