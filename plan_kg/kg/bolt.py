"""The Neo4j store: the official ``neo4j`` driver over Bolt, every query from ``plan_kg/cypher``.

Schema: ``(:Concept {key, text, gen})-[:EDGE {relation, weight, gen}]->(:Concept)``. The ConceptNet relation is a
property, not the relationship type, because Cypher cannot take a type as a parameter: with a property every
query stays fully parameterised and one relationship index serves the relation filter. ``key`` is the
SHA-256 of the normalized text and carries the uniqueness constraint; the text itself stays unindexed, since
Neo4j refuses index keys over about 8 kB and ConceptNet has longer texts.

Imports commit a batch at a time and stay all or nothing through generations: ``(:PlanKgState {name:
'graph'})`` holds ``published``, the newest finished import; an import writes its new elements with ``gen =
published + 1`` and sets ``published`` to it at the end; every read passes ``$published`` and ignores elements
above it (no ``gen``: older than generations, visible). A failed or interrupted import deletes what it wrote,
or the next import does (``pending`` above ``published`` says so). One import at a time per database: a second
one running at once would take the first one's part for leftovers.

Every query runs in a managed transaction: reads (``subgraph``, ``find_concepts``, ``stats``) through
``session.execute_read``, so that on a cluster or Aura the driver sends them to a reader, and writes through
``session.execute_write``, on the leader. Both retry a transaction the server calls transient (a deadlock, a
leader switch, a lost connection) for up to 30 s. Sessions share the driver's bookmark manager, so a read
sees the writes this store made before it, whichever cluster member serves it. See docs/neo4j.md.

Connection settings, first found wins: the options given, then ``NEO4J_URI``, ``NEO4J_USERNAME``,
``NEO4J_PASSWORD``, ``NEO4J_DATABASE``, then the config file's ``[neo4j]`` section, then
``neo4j://localhost:7687`` as ``neo4j`` with the server's default database. ``neo4j://`` routes (a cluster,
Aura), ``bolt://`` talks to the one server named; ``+s`` adds TLS with verified certificates, ``+ssc`` TLS
with a self-signed one.
"""

import contextlib
import hashlib
import logging
import os
from itertools import islice

from plan_kg import config
from plan_kg.cypher import query
from plan_kg.errors import PlanKGError
from plan_kg.kg import concepts
from plan_kg.kg.store import ImportCounts, check_subgraph_args, expand, gather_incoming, normalized_rows

CLEAR_BATCH = 10000
SCHEMES = ("bolt", "bolt+s", "bolt+ssc", "neo4j", "neo4j+s", "neo4j+ssc")
# The driver logs its own retries as warnings; our errors say what failed in one line, so keep its quiet.
logging.getLogger("neo4j").addHandler(logging.NullHandler())
logging.getLogger("neo4j").propagate = False


def concept_key(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _write_batch(tx, batch: list, gen: int, merged: dict[str, str], seen: set | None) -> int:
    """One batch in one transaction; the edges it created (a repeat of a stored edge creates none). With
    ``seen`` (the import's edges so far, into a graph that had none) the new edges are created, not merged."""
    unique: dict[tuple[str, str, str], float] = {}
    for head, relation, tail, weight in batch:
        unique.setdefault((head, relation, tail), weight)
    if seen is not None:
        unique = {edge: weight for edge, weight in unique.items() if edge not in seen}
    texts = {text for head, _, tail in unique for text in (head, tail)}
    keys = {text: concept_key(text) for text in texts}
    concepts = [{"key": keys[text], "text": text} for text in sorted(texts) if text not in merged]
    if concepts:
        tx.run(query("merge_concepts"), concepts=concepts, gen=gen).consume()
    if not unique:
        return 0
    payload = [{"head": keys[h], "relation": r, "tail": keys[t], "weight": float(w)} for (h, r, t), w in unique.items()]
    created = tx.run(query("merge_edges" if seen is None else "create_edges"), edges=payload, gen=gen).consume()
    return created.counters.relationships_created


def _records(tx, text: str, parameters: dict) -> list[dict]:
    """A transaction function: one query's records. Lists, not a live result: a result cannot outlive its
    transaction, and a retried transaction must start its result afresh."""
    return [record.data() for record in tx.run(text, parameters)]


def _option(key: str, given, env: str, default=None):
    return config.setting("neo4j", key, given if given is not None else os.environ.get(env), default)


class Neo4jStore:
    name = "neo4j"

    def __init__(self, uri=None, user=None, password=None, database=None):
        import neo4j  # imported here: the embedded store must work without a server's driver loading

        self._errors = neo4j.exceptions
        self.uri = _option("uri", uri, "NEO4J_URI", "neo4j://localhost:7687")
        self.user = _option("user", user, "NEO4J_USERNAME", "neo4j")
        password = _option("password", password, "NEO4J_PASSWORD")
        self.database = _option("database", database, "NEO4J_DATABASE")
        auth = (self.user, password) if password is not None else None
        scheme = str(self.uri).partition("://")[0]
        if scheme not in SCHEMES:
            raise PlanKGError(f"bad Neo4j URI {self.uri!r}: it must start with one of "
                              f"{', '.join(name + '://' for name in SCHEMES)}")
        try:
            self._driver = neo4j.GraphDatabase.driver(self.uri, auth=auth)
        except (ValueError, self._errors.ConfigurationError) as error:
            raise PlanKGError(f"bad Neo4j URI {self.uri!r}: {error}") from None
        try:
            self._driver.verify_connectivity()
            for name in ("schema_concept_key", "schema_edge_relation"):
                self._write(name)
        except BaseException as error:
            self._driver.close()
            raise self._failure(error) from None

    def __repr__(self) -> str:
        return f"Neo4jStore({self.uri!r}, database={self.database!r})"

    def _failure(self, error: BaseException) -> BaseException:
        """A PlanKGError naming the URI (never the password) for a driver error; anything else unchanged."""
        where = f"Neo4j at {self.uri}"
        if isinstance(error, self._errors.AuthError):
            return PlanKGError(f"{where} refused the credentials of user {self.user!r}")
        if isinstance(error, self._errors.ServiceUnavailable | OSError):
            return PlanKGError(f"cannot connect to {where}: the server is unreachable")
        if isinstance(error, self._errors.Neo4jError):
            return PlanKGError(f"{where}: {error.message or error.code}")
        if isinstance(error, self._errors.DriverError):
            return PlanKGError(f"{where}: {type(error).__name__}: {error}")
        return error

    def _session(self):
        # The driver's own bookmark manager, shared by every session of this store: read-your-writes across
        # sessions on a cluster, where a reader may lag the leader.
        return self._driver.session(database=self.database,
                                    bookmark_manager=self._driver.execute_query_bookmark_manager)

    def _read(self, name: str, **parameters) -> list[dict]:
        return self._transaction("execute_read", name, parameters)

    def _write(self, name: str, **parameters) -> list[dict]:
        return self._transaction("execute_write", name, parameters)

    def _transaction(self, mode: str, name: str, parameters: dict, session=None) -> list[dict]:
        """``name``'s records from one managed transaction (``mode``: execute_read or execute_write), in
        ``session`` or a new one."""
        try:
            if session is not None:
                return getattr(session, mode)(_records, query(name), parameters)
            with self._session() as own:
                return getattr(own, mode)(_records, query(name), parameters)
        except self._errors.DriverError as error:  # Neo4jError included
            raise self._failure(error) from None

    def import_edges(self, edges, batch_size: int = 10000, progress=None) -> ImportCounts:
        if batch_size < 1:
            raise PlanKGError(f"batch size must be at least 1, not {batch_size}")
        rows = normalized_rows(edges)
        received = imported = 0
        try:
            with self._session() as session:
                # Committed a batch at a time, so no transaction grows with the file (the full dump needs no
                # big transaction memory), yet all or nothing: the import's elements carry the next generation,
                # which every read ignores until the one small write of publish_import.
                [state] = self._transaction("execute_write", "graph_state", {}, session)  # MERGE: a write
                published = state["published"]
                if state["pending"] > published:  # a failed import left part of itself behind
                    self._discard(session)
                gen = published + 1
                # Into a graph without edges, edges are created rather than merged and this import's repeats
                # are dropped here, from the set of its edges (about 100 bytes an edge).
                found = self._transaction("execute_read", "any_edge", {}, session)[0]["found"]
                seen: set | None = None if found else set()
                self._transaction("execute_write", "begin_import", {"gen": gen}, session)
                merged: dict[str, str] = {}  # concepts an earlier batch of this import wrote: not sent again
                try:
                    while batch := list(islice(rows, batch_size)):
                        received += len(batch)
                        imported += session.execute_write(_write_batch, batch, gen, merged, seen)
                        # Noted once the batch is in (a retried transaction must see the same state); texts
                        # through `merged`, so that the remembered edges share one copy of each text.
                        for head, relation, tail, _ in batch:
                            head = merged.setdefault(head, head)
                            tail = merged.setdefault(tail, tail)
                            if seen is not None:
                                seen.add((head, relation, tail))
                        if progress is not None:
                            progress(received)
                    self._transaction("execute_write", "publish_import", {"gen": gen}, session)
                except BaseException:
                    # Invisible already; deleted now if the server is still there, else by the next import.
                    with contextlib.suppress(self._errors.DriverError, PlanKGError), self._session() as cleanup:
                        self._discard(cleanup)
                    raise
        except self._errors.DriverError as error:
            raise self._failure(error) from None
        return ImportCounts(received, imported)

    def _discard(self, session) -> None:
        """Delete what unpublished imports wrote, a batch per transaction. ``published`` is read afresh: an
        interrupt can land after publish_import went through, and then there is nothing to delete."""
        [state] = self._transaction("execute_write", "graph_state", {}, session)
        published = state["published"]
        for name in ("discard_staged_edges", "discard_staged_concepts"):
            parameters = {"published": published, "limit": CLEAR_BATCH}
            while self._transaction("execute_write", name, parameters, session)[0]["deleted"]:
                pass
        self._transaction("execute_write", "begin_import", {"gen": published}, session)

    def subgraph(self, seeds, relations=None, hops=1, top_k=10, min_weight=0.0):
        seeds = check_subgraph_args(seeds, hops, top_k)
        relations = list(dict.fromkeys(relations or []))
        published = self._published() if seeds else 0

        def one_hop(frontier, turns):
            records = self._read(
                "subgraph_first_hop" if turns else "subgraph_hop",
                published=published,
                frontier=[concept_key(text) for text in frontier],
                relations=relations,
                min_weight=float(min_weight),
                top_k=int(top_k),
            )
            return [(r["head"], r["relation"], r["tail"], float(r["weight"])) for r in records]

        return expand(seeds, hops, one_hop)

    def incoming(self, concepts, relations=None, top_k=10, min_weight=0.0):
        concepts = check_subgraph_args(concepts, 1, top_k)
        relations = list(dict.fromkeys(relations or []))
        published = self._published() if concepts else 0

        def one_concept(concept):
            records = self._read("incoming_edges", published=published, key=concept_key(concept),
                                 relations=relations, min_weight=float(min_weight), top_k=int(top_k))
            return [(r["head"], r["relation"], r["tail"], float(r["weight"])) for r in records]

        return gather_incoming(concepts, one_concept)

    def _published(self) -> int:
        # Read once per call and passed as a parameter: matched inside each query, the state node costs
        # ArcadeDB its index on the frontier (a hop took 25 ms instead of 4).
        return self._read("published")[0]["published"]

    def _existing(self, texts: list[str]) -> set[str]:
        keys = [concept_key(text) for text in texts]
        return {record["text"] for record in self._read("find_concepts", keys=keys, published=self._published())}

    def find_concepts(self, texts):
        return concepts.resolve(texts, self._existing)

    def stats(self) -> dict:
        published = self._published()
        relations = {r["relation"]: r["edges"] for r in self._read("count_relations", published=published)}
        return {
            "nodes": self._read("count_concepts", published=published)[0]["nodes"],
            "edges": sum(relations.values()),
            "relations": dict(sorted(relations.items())),
        }

    def clear(self) -> None:
        while self._write("clear_batch", limit=CLEAR_BATCH)[0]["deleted"]:
            pass

    def close(self) -> None:
        self._driver.close()
