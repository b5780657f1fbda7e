"""Import a ConceptNet dump over Bolt into a fresh ArcadeDB, measured: time, client and server peak memory, size.

    python benchmarks/import_bolt.py DUMP [--rows N] [--work /work/bench-data/bolt]

Starts ArcadeDB's Bolt server (tests/arcadedb_server.py) in a fresh folder, then runs ``plan-kg import
conceptnet DUMP --store neo4j --json`` in a child process, as a user would. ``--rows N`` imports the first N
rows of DUMP alone (written to a gzip beside it first, not timed). Reports the import's own summary, the
client's peak resident memory (``ru_maxrss`` of the child), the server's (``VmHWM`` of its process: the JVM
and its Python host) and the database folder's size on disk, with the load average before and after, as
JSON on stdout. Not part of the test suite.
"""

import argparse
import gzip
import json
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))

from kg_bench import start_arcadedb  # noqa: E402


def head(dump: Path, rows: int) -> Path:
    part = dump.with_name(f"{dump.name.split('.')[0]}-head-{rows}.csv.gz")
    if not part.exists():
        with gzip.open(dump, "rt", encoding="utf-8") as source, gzip.open(part, "wt", encoding="utf-8",
                                                                          compresslevel=1) as out:
            for _, line in zip(range(rows), source, strict=False):
                out.write(line)
    return part


def folder_bytes(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dump", type=Path)
    parser.add_argument("--rows", type=int, help="only the first N rows of the dump")
    parser.add_argument("--work", type=Path, default=Path("/work/bench-data/bolt"))
    args = parser.parse_args()
    source = head(args.dump, args.rows) if args.rows else args.dump
    if args.work.exists():
        shutil.rmtree(args.work)
    args.work.mkdir(parents=True)
    server, options = start_arcadedb(args.work / "arcadedb")
    env = {**os.environ, "NEO4J_URI": options["uri"], "NEO4J_USERNAME": options["user"],
           "NEO4J_PASSWORD": options["password"], "NEO4J_DATABASE": options["database"]}
    report = {"source": str(source), "load_before": [round(x, 2) for x in os.getloadavg()]}
    try:
        started = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "plan_kg", "import", "conceptnet", str(source), "--store",
                               "neo4j", "--json"], capture_output=True, text=True, env=env)
        report["wall_seconds"] = round(time.perf_counter() - started, 1)
        if done.returncode != 0:
            raise SystemExit(f"the import failed:\n{done.stderr[-3000:]}")
        report["import"] = json.loads(done.stdout)
        report["client_peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024)
        status = Path(f"/proc/{server.pid}/status").read_text()
        report["server_peak_rss_mb"] = round(int(status.split("VmHWM:")[1].split()[0]) / 1024)
    finally:
        server.kill()
        server.wait()
    report["database_mb"] = round(folder_bytes(args.work / "arcadedb" / "databases") / 2**20)
    report["load_after"] = [round(x, 2) for x in os.getloadavg()]
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
