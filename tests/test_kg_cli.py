"""``plan-kg import conceptnet``, ``kg stats`` and ``subgraph`` on real ConceptNet files and on bad input."""

import gzip
import http.server
import json
import threading
from pathlib import Path

import pytest
from conftest import DATA

from plan_kg.errors import PlanKGError
from plan_kg.kg.conceptnet import LINGUISTIC_RELATIONS, ConceptNetReader
from plan_kg.knowledge import HOUSEHOLD_RELATIONS
from plan_kg.parsing import normalize_task

SAMPLE = DATA / "conceptnet" / "assertions-sample.csv"
HOUSEHOLD = DATA / "conceptnet" / "cn100k-household.tsv"
BAD = DATA / "bad-inputs"


def _json(cli, *args):
    code, out, err = cli(*args, "--json")
    assert code == 0, err
    return json.loads(out)


@pytest.mark.shared_data
def test_import_cn100k_twice_gives_the_same_counts(cli, tmp_path, shared):
    cn100k = shared / "conceptnet" / "cn100k.tsv"
    db = tmp_path / "cn.sqlite"
    first = _json(cli, "import", "conceptnet", cn100k, "--db", db)
    assert first["rows_read"] == 102400
    # 161 SymbolOf rows are linguistic; 3 rows repeat an earlier triple.
    assert first["skipped"] == {"language": 0, "relation": 161, "malformed": 0, "duplicate": 3}
    assert first["edges_imported"] == 102400 - 161 - 3
    assert first["store"] == f"sqlite:{db}" and first["edges_per_second"] > 0
    stats = _json(cli, "kg", "stats", "--db", db)
    second = _json(cli, "import", "conceptnet", cn100k, "--db", db)
    assert second["edges_imported"] == 0 and second["skipped"]["duplicate"] == first["edges_imported"] + 3
    assert _json(cli, "kg", "stats", "--db", db) == stats
    assert stats["edges"] == first["edges_imported"] and stats["relations"]["AtLocation"] == 14859
    assert "SymbolOf" not in stats["relations"]


def test_import_the_official_dump_format(cli, tmp_path):
    result = _json(cli, "import", "conceptnet", SAMPLE, "--db", tmp_path / "cn.sqlite")
    assert result["rows_read"] == 764
    assert result["skipped"]["language"] == 586 and result["skipped"]["malformed"] == 0
    # Every row read counts for rows/s, only the rows that reached the store for edges/s.
    assert result["rows_per_second"] > 3 * result["edges_per_second"] > 0
    reader = ConceptNetReader(SAMPLE)
    rows = list(reader)
    assert ("hard_questions", "AtLocation", "test", 1.0) in rows
    assert {relation for _, relation, _, _ in rows}.isdisjoint(LINGUISTIC_RELATIONS)
    # /c/en/test/n/wikt/en_1 -> "test": the part of speech and sense are dropped.
    assert all("/" not in head and "/" not in tail for head, _, tail, _ in rows)


def test_gzip_language_and_relation_options(cli, tmp_path):
    packed = tmp_path / "sample.csv.gz"
    packed.write_bytes(gzip.compress(SAMPLE.read_bytes()))
    db = tmp_path / "cn.sqlite"
    result = _json(cli, "import", "conceptnet", packed, "--db", db, "--relations", "AtLocation,UsedFor")
    assert result["edges_imported"] > 0
    assert set(_json(cli, "kg", "stats", "--db", db)["relations"]) <= {"AtLocation", "UsedFor"}
    everything = _json(cli, "import", "conceptnet", SAMPLE, "--db", tmp_path / "all.sqlite", "--lang", "all")
    assert everything["skipped"]["language"] == 0 and everything["edges_imported"] > result["edges_imported"]


def test_malformed_rows_are_counted_and_skipped(cli, tmp_path):
    result = _json(cli, "import", "conceptnet", BAD / "malformed-rows.csv", "--db", tmp_path / "cn.sqlite")
    assert result["skipped"]["malformed"] == 7
    assert result["malformed_lines"] == [11, 12, 13, 14, 15, 16, 17]
    assert result["edges_imported"] == 2  # the two English AtLocation rows; the rest is filtered


def _store_state(cli, db):
    return _json(cli, "kg", "stats", "--db", db), _json(cli, "subgraph", "Watch TV", "--db", db)["edges"]


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("truncated.csv.gz", "truncated or corrupt gzip"),
        ("latin1.csv", "line 6 is not UTF-8 text"),
        ("not-conceptnet.csv", "is not a ConceptNet file"),
        ("missing.csv", "no such file"),
        ("empty.tsv", "the file is empty"),
        ("all-bad.tsv", "no row could be read"),
    ],
)
def test_unusable_input_is_one_error_line_and_changes_nothing(cli, tmp_path, name, message):
    (tmp_path / "empty.tsv").write_text("")
    (tmp_path / "all-bad.tsv").write_text("AtLocation\t\tshelf\n\nAtLocation\tcup\t \nUsedFor\tcup\tdrink\tlots\n")
    source = BAD / name if (BAD / name).exists() else tmp_path / name
    db = tmp_path / "cn.sqlite"
    cli("import", "conceptnet", BAD / "hostile-texts.tsv", "--db", db)
    cli("import", "conceptnet", SAMPLE, "--db", db)
    before = _store_state(cli, db)
    code, out, err = cli("import", "conceptnet", source, "--db", db)
    assert code == 1 and out == ""
    assert err.startswith("Error: ") and err.count("\n") == 1 and message in err and "Traceback" not in err
    assert _store_state(cli, db) == before


def test_ctrl_c_midway_leaves_the_store_as_it_was(cli, tmp_path, monkeypatch):
    from plan_kg.cli import kg

    db = tmp_path / "cn.sqlite"
    cli("import", "conceptnet", SAMPLE, "--db", db)
    before = _store_state(cli, db)
    calls = []

    def interrupt(*args, **kwargs):
        calls.append(kwargs)
        if len(calls) == 3:
            raise KeyboardInterrupt

    monkeypatch.setattr(kg._NoBar, "update", interrupt)
    code, out, err = cli("import", "conceptnet", HOUSEHOLD, "--db", db, "--batch-size", "100")
    assert (code, out, err) == (1, "", "Error: interrupted: nothing was imported, the store is as it was\n")
    assert _store_state(cli, db) == before


@pytest.mark.slow
def test_default_store_is_the_starter_graph_until_an_import(cli, plan_kg_home):
    stats = _json(cli, "kg", "stats")
    assert stats["edges"] > 50000 and set(stats["relations"]) <= set(HOUSEHOLD_RELATIONS)
    result = _json(cli, "subgraph", "Watch TV", "--hops", "2", "--top-k", "3")
    assert result["entities"][0] == "watch tv" and result["concepts"]["watch tv"] == "watch tv"
    assert [e["hop"] for e in result["edges"]][:3] == [1, 1, 1] and {e["hop"] for e in result["edges"]} == {1, 2}
    assert all(e["relation"] in HOUSEHOLD_RELATIONS for e in result["edges"])
    # What the planner keeps of it: --top-k edges after adaption, each over the edge threshold.
    kept = [e for e in result["edges"] if e["kept"]]
    assert len(kept) == result["kept"] == 3 and all(e["adapted"] >= 0.6 and e["cosine"] >= 0.4 for e in kept)
    assert (plan_kg_home / "conceptnet.sqlite").exists()
    # The first import replaces the starter graph instead of mixing with it.
    cli("import", "conceptnet", BAD / "malformed-rows.csv")
    assert _json(cli, "kg", "stats")["edges"] == 2
    code, _, err = cli("kg", "stats", "--store", "neo4j", "--db", "x.sqlite")
    assert code == 1 and err == "Error: --db is for the sqlite store, not 'neo4j'\n"


@pytest.mark.slow
def test_subgraph_of_awkward_tasks_never_tracebacks(cli):
    tasks = json.loads((BAD / "tasks.json").read_text(encoding="utf-8"))
    assert len(tasks) >= 10
    for item in tasks:
        task = item["task"] if isinstance(item, dict) else item
        code, out, err = cli("subgraph", task, "--json")
        assert "Traceback" not in err
        try:
            normalized = normalize_task(task)
        except PlanKGError as error:  # refused before the store opens, with the planner's own words
            assert (code, err) == (1, f"Error: {error}\n")
        else:
            assert code == 0 and json.loads(out)["task"] == normalized


class _RangeHandler(http.server.SimpleHTTPRequestHandler):
    """Serves the ConceptNet fixtures folder, with the byte ranges that a resumed download asks for."""

    ranges: list = []

    def __init__(self, *args, **kwargs):
        super().__init__(*args, directory=str(SAMPLE.parent), **kwargs)

    def log_message(self, *args):
        pass

    def do_GET(self):
        header = self.headers.get("Range")
        self.ranges.append(header)
        if not header:
            return super().do_GET()
        data = (SAMPLE.parent / Path(self.path).name).read_bytes()
        start = int(header.removeprefix("bytes=").rstrip("-"))
        self.send_response(206)
        self.send_header("Content-Length", str(len(data) - start))
        self.end_headers()
        self.wfile.write(data[start:])


@pytest.fixture
def http_server():
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _RangeHandler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    _RangeHandler.ranges = []
    yield f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


def test_import_from_a_url_resumes_a_partial_download(cli, tmp_path, plan_kg_home, http_server):
    downloads = plan_kg_home / "downloads"
    downloads.mkdir(parents=True)
    (downloads / "assertions-sample.csv.part").write_bytes(SAMPLE.read_bytes()[:1000])
    result = _json(cli, "import", "conceptnet", f"{http_server}/assertions-sample.csv", "--db", tmp_path / "cn.sqlite")
    assert _RangeHandler.ranges == ["bytes=1000-"]
    assert (downloads / "assertions-sample.csv").read_bytes() == SAMPLE.read_bytes()
    assert result["rows_read"] == 764
    code, _, err = cli("import", "conceptnet", f"{http_server}/no-such.csv", "--db", tmp_path / "cn.sqlite")
    assert code == 1 and err.startswith("Error: cannot download") and "404" in err


def test_processes_opening_a_fresh_home_at_once_all_read_the_starter_graph(plan_kg_home, tmp_path):
    # As `evaluate --jobs N` does on a first run: N workers open the default store of an empty home together.
    import subprocess
    import sys

    from plan_kg.kg.sqlite import SqliteStore

    SqliteStore().close()  # builds the starter graph into the cache, so the processes race on the copy alone
    (plan_kg_home / "conceptnet.sqlite").unlink()
    for suffix in ("-wal", "-shm"):
        (plan_kg_home / f"conceptnet.sqlite{suffix}").unlink(missing_ok=True)
    go = tmp_path / "go"
    reader = (
        "import os, sys, time\n"
        "from plan_kg.kg.sqlite import SqliteStore\n"
        f"while not os.path.exists({str(go)!r}): time.sleep(0.001)\n"
        "store = SqliteStore()\n"
        "for _ in range(20): n = store.stats()['edges']\n"
        "print(n)\n"
    )
    runs = [subprocess.Popen([sys.executable, "-c", reader], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True) for _ in range(6)]
    go.touch()
    results = [run.communicate(timeout=120) for run in runs]
    assert all(run.returncode == 0 for run in runs), [err for _, err in results]
    assert len({out for out, _ in results}) == 1 and int(results[0][0]) > 50000
    assert not list(plan_kg_home.glob("*.tmp"))


def test_a_fresh_default_store_opens_while_another_process_reads_it(plan_kg_home):
    # The race behind the test above: a worker opens the starter graph the moment another worker has linked it
    # into place and is reading it. Switching a file to WAL needs it alone, and SQLite refuses that at once,
    # without waiting, while someone reads; so the file must already be WAL when it appears.
    import sqlite3

    from plan_kg.kg.sqlite import DEFAULT_FILE, SqliteStore, _install_starter

    SqliteStore().close()  # the starter graph built into the cache
    path = plan_kg_home / DEFAULT_FILE
    for name in (path.name, f"{path.name}-wal", f"{path.name}-shm"):
        (plan_kg_home / name).unlink(missing_ok=True)
    _install_starter(path)  # the first worker's copy, linked into place
    other = sqlite3.connect(path, isolation_level=None)
    other.execute("BEGIN")
    edges = other.execute("SELECT count(*) FROM edge").fetchone()[0]
    store = SqliteStore()
    assert store.stats()["edges"] == edges > 50000
    store.close()
    other.close()
    assert not list(plan_kg_home.glob("*.tmp*"))


def test_a_damaged_cached_starter_graph_is_one_error_and_leaves_the_home_empty(cli, plan_kg_home, tmp_path,
                                                                                monkeypatch):
    monkeypatch.setenv("PLAN_KG_CACHE", str(tmp_path / "cache"))
    code, _, err = cli("kg", "stats")
    assert code == 0, err
    for built in (tmp_path / "cache" / "starter-graph").glob("*.sqlite"):
        built.write_bytes(b"not a database" * 100)
    home = tmp_path / "other-home"
    monkeypatch.setenv("PLAN_KG_HOME", str(home))
    code, _, err = cli("kg", "stats")
    assert code == 1 and err.strip().splitlines() == [
        f"Error: cannot open the SQLite store {home / 'conceptnet.sqlite'}: file is not a database"]
    assert not home.exists() or not list(home.iterdir())
