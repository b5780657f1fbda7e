"""Knowledge-graph benchmark: import throughput and subgraph latency, embedded SQLite store and Bolt.

    python benchmarks/kg_bench.py [--edges 1000000] [--bolt-edges 0] [--out bench-out]

Imports ../shared/data/conceptnet/cn100k.tsv and a generated ConceptNet-shaped graph (skewed degrees: a few
hub concepts with thousands of edges, most with one or two) into fresh stores, then times ``subgraph`` for
100 seeds at 1, 2 and 3 hops (top-k 10); it also times the ConceptNet reader alone on each file. The Bolt
store runs against ArcadeDB started by tests/arcadedb_server.py (or NEO4J_URI etc. when set); ``--bolt-edges
N`` also imports the first N generated edges over Bolt. The machine is shared: the report carries the load
average before and after, and only ratios within one run compare well. Not part of the test suite.
"""

import argparse
import json
import os
import random
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CN100K = ROOT.parent / "shared" / "data" / "conceptnet" / "cn100k.tsv"
RELATIONS = {"AtLocation": 15, "UsedFor": 14, "CapableOf": 10, "HasSubevent": 7, "HasPrerequisite": 6, "Causes": 5}


def generate(path: Path, edges: int, seed: int = 0) -> None:
    """A triples TSV with weights; heads and tails drawn so that degrees follow a steep power law."""
    rng = random.Random(seed)
    concepts = max(edges // 3, 10)
    names, weights = list(RELATIONS), list(RELATIONS.values())
    with open(path, "w", encoding="utf-8") as out:
        for _ in range(edges):
            head = int(concepts * rng.random() ** 3)
            tail = int(concepts * rng.random() ** 2)
            relation = rng.choices(names, weights)[0]
            weight = rng.choice((1.0, 1.0, 1.0, 1.0, 2.0, 0.5, 1.5, 3.46))
            out.write(f"{relation}\tconcept_{head}\tconcept_{tail}\t{weight}\n")


def timed_import(store, path: Path, batch_size: int = 10000) -> dict:
    from plan_kg.kg.conceptnet import import_file

    summary = import_file(store, path, relations=["*"], batch_size=batch_size)
    return {
        "edges": summary["edges_imported"],
        "seconds": summary["seconds"],
        "edges_per_second": summary["edges_per_second"],
    }


def reader_only(path: Path) -> dict:
    from plan_kg.kg.conceptnet import ConceptNetReader

    started = time.perf_counter()
    rows = sum(1 for _ in ConceptNetReader(path, relations=["*"]))
    seconds = time.perf_counter() - started
    return {"rows": rows, "seconds": round(seconds, 3), "rows_per_second": round(rows / seconds)}


def latency(store, seeds: list[str]) -> dict:
    result = {}
    for hops in (1, 2, 3):
        times = []
        for seed in seeds:
            started = time.perf_counter()
            store.subgraph([seed], hops=hops, top_k=10)
            times.append((time.perf_counter() - started) * 1000)
        times.sort()
        result[f"{hops}-hop"] = {
            "p50_ms": round(statistics.median(times), 2),
            "p95_ms": round(times[int(len(times) * 0.95) - 1], 2),
        }
    return result


def seeds_of(path: Path, count: int = 100) -> list[str]:
    with open(path, encoding="utf-8") as lines:
        heads = sorted({line.split("\t", 2)[1] for line in lines})
    return random.Random(1).sample(heads, count)


def start_arcadedb(root: Path):
    ports = []
    for _ in range(2):
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            ports.append(probe.getsockname()[1])
    server = subprocess.Popen(
        [
            sys.executable,
            str(ROOT / "tests" / "arcadedb_server.py"),
            str(root),
            str(ports[0]),
            str(ports[1]),
            "bench-password",
            "bench",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    ready = threading.Event()
    threading.Thread(target=lambda: server.stdout.readline() == "ready\n" and ready.set(), daemon=True).start()
    if not ready.wait(180):
        server.kill()
        raise SystemExit("ArcadeDB did not start")
    options = {"uri": f"bolt://127.0.0.1:{ports[0]}", "user": "root", "password": "bench-password", "database": "bench"}
    return server, options


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--edges", type=int, default=1_000_000)
    parser.add_argument("--bolt-edges", type=int, default=0)
    parser.add_argument("--out", type=Path, default=ROOT / "bench-out")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("PLAN_KG_PLUGINS", "")
    from plan_kg import plugins

    generated = args.out / f"generated-{args.edges}-v2.tsv"
    if not generated.exists():
        generate(generated, args.edges)
    report = {
        "machine": f"{os.cpu_count()} cores",
        "load_before": os.getloadavg(),
        "reader": {},
        "sqlite": {},
        "bolt": {},
    }
    scratch = Path(tempfile.mkdtemp(prefix="kg-bench-", dir=args.out))

    for name, source in (("cn100k", CN100K), (f"generated-{args.edges}", generated)):
        report["reader"][name] = reader_only(source)
        store = plugins.store("sqlite", db=scratch / f"{name}.sqlite")
        report["sqlite"][name] = {"import": timed_import(store, source), "subgraph": latency(store, seeds_of(source))}
        store.close()
        print(name, "sqlite", json.dumps(report["sqlite"][name]), flush=True)

    server = None
    if not os.environ.get("NEO4J_URI"):
        server, options = start_arcadedb(scratch / "arcadedb")
    else:
        options = {}
    try:
        # The first import meets a cold JVM (ArcadeDB's JIT still compiling); the second cn100k is warm.
        sources = [("cn100k", CN100K)]
        if args.bolt_edges:
            part = args.out / f"generated-{args.bolt_edges}-head.tsv"
            with open(generated, encoding="utf-8") as full, open(part, "w", encoding="utf-8") as out:
                for _, line in zip(range(args.bolt_edges), full, strict=False):
                    out.write(line)
            sources.append((f"generated-{args.bolt_edges}", part))
        sources.append(("cn100k-warm", CN100K))
        for name, source in sources:
            store = plugins.store("neo4j", **options)
            store.clear()
            imported = timed_import(store, source)
            report["bolt"][name] = {"import": imported, "subgraph": latency(store, seeds_of(source))}
            store.close()
            print(name, "bolt", json.dumps(report["bolt"][name]), flush=True)
    finally:
        if server is not None:
            server.send_signal(signal.SIGTERM)
            try:
                server.wait(5)
            except subprocess.TimeoutExpired:  # ArcadeDB may ignore SIGTERM
                server.kill()
                server.wait()
    report["load_after"] = os.getloadavg()
    (args.out / "kg.json").write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
