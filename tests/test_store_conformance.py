"""One suite, every store: the embedded SQLite store and the Neo4j store over a real Bolt connection.

The Bolt server is ArcadeDB (PyPI ``arcadedb-embedded``, Neo4j 5 compatible), started once per session in a
child process on 127.0.0.1 and killed by its PID at the end. ``PLAN_KG_TEST_NEO4J_URI`` (with
``PLAN_KG_TEST_NEO4J_USER``, ``_PASSWORD``, ``_DATABASE``) points the same tests at a real Neo4j instead;
they clear that database.
"""

import ast
import logging
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from conftest import DATA, free_port

from plan_kg import plugins
from plan_kg.errors import PlanKGError
from plan_kg.kg.conceptnet import ConceptNetReader
from plan_kg.kg.concepts import normalize
from plan_kg.kg.edges import Edge
from plan_kg.testing import GRAPH, GraphStoreConformance, triples

ROOT = Path(__file__).resolve().parents[1]
PASSWORD = "plan-kg-test-secret"


@pytest.fixture(scope="session")
def bolt(tmp_path_factory):
    """Connection options of a Bolt server that these tests may clear."""
    if os.environ.get("PLAN_KG_TEST_NEO4J_URI"):
        yield {
            "uri": os.environ["PLAN_KG_TEST_NEO4J_URI"],
            "user": os.environ.get("PLAN_KG_TEST_NEO4J_USER", "neo4j"),
            "password": os.environ.get("PLAN_KG_TEST_NEO4J_PASSWORD"),
            "database": os.environ.get("PLAN_KG_TEST_NEO4J_DATABASE"),
        }
        return
    root = tmp_path_factory.mktemp("arcadedb")
    bolt_port, http_port = free_port(), free_port()
    log = open(root / "server.log", "w")  # noqa: SIM115 (open for the server's whole life)
    server = subprocess.Popen(
        [sys.executable, str(ROOT / "tests" / "arcadedb_server.py"), str(root), str(bolt_port), str(http_port)]
        + [PASSWORD, "plankg"],
        stdout=subprocess.PIPE,
        stderr=log,
        text=True,
    )
    ready = threading.Event()
    threading.Thread(target=lambda: server.stdout.readline() == "ready\n" and ready.set(), daemon=True).start()
    try:
        if not ready.wait(180):
            raise RuntimeError(f"ArcadeDB did not start; see {root / 'server.log'}")
        yield {"uri": f"bolt://127.0.0.1:{bolt_port}", "user": "root", "password": PASSWORD, "database": "plankg"}
    finally:
        server.send_signal(signal.SIGTERM)
        try:
            server.wait(5)
        except subprocess.TimeoutExpired:  # it may ignore SIGTERM
            os.kill(server.pid, signal.SIGKILL)
            server.wait(30)
        log.close()


class TestEveryStore(GraphStoreConformance):
    """The suite plugin authors run (plan_kg.testing), on the embedded store and the Neo4j store."""

    @pytest.fixture(params=["sqlite", "neo4j"])
    def store(self, request, tmp_path):
        if request.param == "sqlite":
            graph = plugins.store("sqlite", db=tmp_path / "graph.sqlite")
        else:
            graph = plugins.store("neo4j", **request.getfixturevalue("bolt"))
            graph.clear()
        yield graph
        graph.close()

    def test_hostile_texts_from_a_file_round_trip(self, store):
        store.import_edges(GRAPH)
        reader = ConceptNetReader(DATA / "bad-inputs" / "hostile-texts.tsv")
        counts = store.import_edges(reader)
        assert counts.imported == 8 and reader.counts.malformed == 0
        stats = store.stats()
        assert stats["edges"] == len(GRAPH) + 8
        lines = (DATA / "bad-inputs" / "hostile-texts.tsv").read_text(encoding="utf-8").splitlines()
        assert max(len(line.split("\t")[1]) for line in lines) == 10000
        for line in lines:
            relation, head, tail = line.split("\t")
            # Verbatim up to the normalization (lower case, whitespace collapsed): quotes, $, \ and all.
            assert store.find_concepts([head, tail]) == {head: normalize(head), tail: normalize(tail)}
            assert triples(store.subgraph([head], relations=[relation])) == [
                (normalize(head), relation, normalize(tail), 1.0, 1, normalize(head))
            ]


def test_both_stores_return_the_same_edges_on_real_data(bolt, tmp_path):
    # The ConceptNet-100K triples about tv, kitchen, cup and remote: every relation, small enough for Bolt.
    rows = list(ConceptNetReader(DATA / "conceptnet" / "cn100k-household.tsv"))
    assert len(rows) == 477
    embedded = plugins.store("sqlite", db=tmp_path / "graph.sqlite")
    remote = plugins.store("neo4j", **bolt)
    remote.clear()
    try:
        assert embedded.import_edges(rows) == remote.import_edges(rows, batch_size=500)
        assert embedded.stats() == remote.stats()
        seeds = ["television", "kitchen", "cup", "remote control", "tv"]
        for hops in (1, 2, 3):
            for top_k in (3, 10):
                expected = embedded.subgraph(seeds, hops=hops, top_k=top_k)
                assert expected and remote.subgraph(seeds, hops=hops, top_k=top_k) == expected
        for top_k in (3, 10):
            expected = embedded.incoming(seeds, top_k=top_k)
            assert expected and remote.incoming(seeds, top_k=top_k) == expected
        assert remote.find_concepts(seeds + ["the cups"]) == embedded.find_concepts(seeds + ["the cups"])
    finally:
        embedded.close()
        remote.close()


def test_bolt_import_left_behind_stays_hidden_and_the_next_import_removes_it(bolt, monkeypatch):
    from plan_kg.kg.bolt import Neo4jStore

    graph = plugins.store("neo4j", **bolt)
    graph.clear()
    try:
        graph.import_edges(GRAPH)
        before = graph.stats()

        def interrupt(done):
            if done >= 4:
                raise KeyboardInterrupt

        # As if the process died: committed batches of new edges and concepts stay on the server.
        monkeypatch.setattr(Neo4jStore, "_discard", lambda self, session: None)
        more = [Edge(f"thing {i}", "AtLocation", "house") for i in range(10)] + [Edge("watch tv", "UsedFor", "x")]
        with pytest.raises(KeyboardInterrupt):
            graph.import_edges(more, batch_size=2, progress=interrupt)
        assert graph.stats() == before
        assert graph.find_concepts(["thing 1"]) == {"thing 1": None}
        assert triples(graph.subgraph(["thing 1"])) == []
        monkeypatch.undo()
        counts = graph.import_edges(more, batch_size=3)
        assert (counts.imported, counts.duplicates) == (11, 0)
        assert graph.stats()["edges"] == len(GRAPH) + 11 and graph.stats()["nodes"] == before["nodes"] + 11
        assert triples(graph.subgraph(["thing 1"])) == [("thing 1", "AtLocation", "house", 1.0, 1, "thing 1")]
    finally:
        graph.close()


def test_sqlite_store_of_another_schema_is_refused(tmp_path):
    import sqlite3

    path = tmp_path / "other.sqlite"
    other = sqlite3.connect(path)
    other.executescript(
        "CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL) WITHOUT ROWID;"
        "INSERT INTO meta VALUES ('schema', '999');"
    )
    other.commit()
    other.close()
    with pytest.raises(PlanKGError, match="is a plan-kg store of schema 999; this version reads schema"):
        plugins.store("sqlite", db=path)


def test_bolt_wrong_password_names_the_uri_not_the_password(bolt):
    with pytest.raises(PlanKGError) as caught:
        plugins.store("neo4j", **{**bolt, "password": "not-" + PASSWORD})
    message = str(caught.value)
    assert bolt["uri"] in message and "credentials" in message and PASSWORD not in message


def test_bolt_unreachable_is_one_error_line(cli, monkeypatch):
    uri = f"bolt://127.0.0.1:{free_port()}"
    monkeypatch.setenv("NEO4J_URI", uri)
    monkeypatch.setenv("NEO4J_PASSWORD", PASSWORD)
    code, out, err = cli("kg", "stats", "--store", "neo4j")
    assert code == 1 and out == ""
    assert err == f"Error: cannot connect to Neo4j at {uri}: the server is unreachable\n"


def test_bolt_import_through_the_cli(cli, bolt, monkeypatch):
    for key, env in (("uri", "NEO4J_URI"), ("user", "NEO4J_USERNAME"), ("password", "NEO4J_PASSWORD")):
        monkeypatch.setenv(env, bolt[key] or "")
    monkeypatch.setenv("NEO4J_DATABASE", bolt["database"] or "")
    plugins.store("neo4j").clear()
    source = DATA / "bad-inputs" / "malformed-rows.csv"
    code, out, err = cli("import", "conceptnet", source, "--store", "neo4j", "--json")
    assert code == 0, err
    assert '"edges_imported": 2' in out and f'"store": "neo4j:{bolt["uri"]}"' in out
    code, out, err = cli("import", "conceptnet", DATA / "bad-inputs" / "truncated.csv.gz", "--store", "neo4j")
    assert code == 1 and err.startswith("Error: ") and err.count("\n") == 1
    code, out, _ = cli("kg", "stats", "--store", "neo4j", "--json")
    assert code == 0 and '"edges": 2' in out


class BoltLog(logging.Handler):
    """The messages the neo4j driver sends and receives, from its own debug log: ``[#port]  C: BEGIN {...}``."""

    def __init__(self):
        super().__init__(logging.DEBUG)
        self.lines: list[str] = []

    def emit(self, record):
        self.lines.append(record.getMessage())

    def transactions(self) -> list[tuple[str, str]]:
        """``(mode, first query line)`` for each query sent, mode "r" or "w" from its transaction's BEGIN;
        a query outside BEGIN .. COMMIT/ROLLBACK (an auto-commit one) fails the test."""
        open_mode: dict[str, str] = {}
        sent = []
        for line in self.lines:
            connection, _, message = line.partition("  C: ")
            if not message:
                continue
            if message.startswith("BEGIN"):
                open_mode[connection] = "r" if "'mode': 'r'" in message else "w"
            elif message.startswith(("COMMIT", "ROLLBACK")):
                open_mode.pop(connection)
            elif message.startswith("RUN"):
                assert connection in open_mode, f"an auto-commit query: {message[:120]}"
                # RUN 'query' {parameters} {extra}: the query is the first repr.
                fields = message[len("RUN "):]
                query = ast.literal_eval(fields[: fields.index(fields[0] + " {", 1) + 1])
                sent.append((open_mode[connection], next(q for q in query.splitlines() if not q.startswith("//"))))
        return sent


@pytest.fixture
def bolt_log():
    log, driver = BoltLog(), logging.getLogger("neo4j")
    level = driver.level
    driver.setLevel(logging.DEBUG)
    driver.addHandler(log)
    yield log
    driver.removeHandler(log)
    driver.setLevel(level)


@pytest.mark.parametrize("scheme", ["bolt", "neo4j"])
def test_bolt_reads_are_read_transactions_and_writes_write_transactions(bolt, bolt_log, scheme):
    # neo4j:// asks the server for its routing table first (ArcadeDB names itself for every role).
    graph = plugins.store("neo4j", **{**bolt, "uri": bolt["uri"].replace("bolt://", f"{scheme}://", 1)})
    try:
        graph.clear()
        graph.import_edges(GRAPH, batch_size=4)
        writes = bolt_log.transactions()
        routed = any("C: ROUTE" in line for line in bolt_log.lines)
        bolt_log.lines.clear()
        graph.subgraph(["watch tv"], hops=2)
        graph.find_concepts(["the cups"])
        graph.stats()
        reads = bolt_log.transactions()
    finally:
        graph.close()
    assert routed == (scheme == "neo4j")
    # Every write, the import's bookkeeping included, is a write transaction; the one check whether the graph
    # has edges is a read.
    assert {query for mode, query in writes if mode == "w"} == {
        "CREATE CONSTRAINT plan_kg_concept_key IF NOT EXISTS FOR (c:Concept) REQUIRE c.key IS UNIQUE",
        "CREATE INDEX plan_kg_edge_relation IF NOT EXISTS FOR ()-[r:EDGE]-() ON (r.relation)",
        "MATCH (c:Concept)",  # clear
        "MERGE (s:PlanKgState {name: 'graph'})",  # the import's state, made if absent
        "MATCH (s:PlanKgState {name: 'graph'})",  # begin and publish
        "UNWIND $concepts AS concept",
        "UNWIND $edges AS edge",
    }
    assert [query for mode, query in writes if mode == "r"] == ["MATCH ()-[r:EDGE]->()"]
    assert sum(query.startswith("UNWIND $edges") for _, query in writes) == 3  # 11 edges, 4 a batch
    # Reads go to readers: every query of subgraph, find_concepts and stats ran in a read transaction.
    assert len(reads) >= 6 and {mode for mode, _ in reads} == {"r"}
    assert {query for _, query in reads} >= {"MATCH (h:Concept)-[r:EDGE]->(t:Concept)", "UNWIND $keys AS key"}


def test_bolt_transient_errors_are_retried(bolt, bolt_log, monkeypatch):
    """A transaction the server calls transient (here raised in the client as the server's error would arrive,
    in the middle of a transaction on the real server) is rolled back and run again by the driver."""
    import neo4j
    from neo4j.exceptions import Neo4jError

    graph = plugins.store("neo4j", **bolt)
    graph.clear()
    real_run, failed = neo4j.ManagedTransaction.run, []

    def flaky(tx, query, parameters=None, **kwargs):
        # Once each for the edges of an import's batch (its concepts already written in that transaction)
        # and a subgraph hop.
        kind = next((k for k in ("UNWIND $edges", "MATCH (h:Concept)-[r:EDGE]") if k in query), None)
        if kind and kind not in failed:
            failed.append(kind)
            raise Neo4jError._hydrate_neo4j(code="Neo.TransientError.Transaction.DeadlockDetected",
                                            message="deadlock (injected)")
        return real_run(tx, query, parameters, **kwargs)

    monkeypatch.setattr(neo4j.ManagedTransaction, "run", flaky)
    try:
        assert graph.import_edges(GRAPH, batch_size=4).imported == len(GRAPH)
        assert triples(graph.subgraph(["watch tv"], top_k=1)) == [
            ("watch tv", "HasPrerequisite", "turn on tv", 2.0, 1, "watch tv")
        ]
        monkeypatch.undo()
        assert len(failed) == 2 and sum(line.endswith("C: ROLLBACK") for line in bolt_log.lines) == 2
        # The rolled-back batch left nothing twice: the graph is exactly GRAPH.
        assert graph.stats() == {"nodes": 9, "edges": 11,
                                 "relations": {"AtLocation": 6, "Causes": 1, "HasPrerequisite": 2, "UsedFor": 2}}
    finally:
        graph.close()


@pytest.mark.parametrize("uri", ["http://127.0.0.1:7474", "localhost:7687", "neo4j+x://example.com"])
def test_bolt_uri_of_another_scheme_is_one_error_line(cli, monkeypatch, uri):
    monkeypatch.setenv("NEO4J_URI", uri)
    code, out, err = cli("kg", "stats", "--store", "neo4j")
    assert code == 1 and out == ""
    assert err.startswith(f"Error: bad Neo4j URI {uri!r}: it must start with one of bolt://") and err.count("\n") == 1
