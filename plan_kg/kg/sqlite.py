"""The embedded store: one SQLite file (stdlib ``sqlite3``, WAL), no server.

Tables: ``concept(id, text)`` with a unique index on the text; ``relation(id, name)``; ``edge(head,
relation, tail, weight)`` of integer ids, keyed by (head, relation, tail), which also serves the outgoing
lookups, with an index on (tail, relation) for the incoming ones (built on the first open of a store from
before it: a one-time write). Integer edges make an import several times faster than text
keys: the edge B-tree holds 16-byte keys instead of two texts, and the texts are written once each.

The default file, ``PLAN_KG_HOME/conceptnet.sqlite``, starts as a copy of the packaged starter graph (see
``plan_kg/data/STARTER-GRAPH.md``), so planning works right after install. The first import into it replaces
the starter graph rather than mixing with it (its lemmatised texts, "live room", differ from the dump's).
A file given with ``db=`` starts empty. A file of another schema version is refused with one error line.
"""

import hashlib
import os
import shutil
import sqlite3
from contextlib import closing, contextmanager
from importlib import resources
from itertools import islice
from pathlib import Path

from plan_kg import config
from plan_kg.errors import PlanKGError
from plan_kg.kg import concepts
from plan_kg.kg.store import ImportCounts, check_subgraph_args, expand, gather_incoming

DEFAULT_FILE = "conceptnet.sqlite"
STARTER = "starter-graph.tsv.gz"
SCHEMA_VERSION = "2"
_SCHEMA = """
CREATE TABLE IF NOT EXISTS concept (id INTEGER PRIMARY KEY, text TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS relation (id INTEGER PRIMARY KEY, name TEXT NOT NULL UNIQUE);
CREATE TABLE IF NOT EXISTS edge (
    head INTEGER NOT NULL, relation INTEGER NOT NULL, tail INTEGER NOT NULL, weight REAL NOT NULL,
    PRIMARY KEY (head, relation, tail)
) WITHOUT ROWID;
"""
# Separate from the tables, so an import into an empty store can drop them and build them once, sorted, at the end.
_CONCEPT_INDEX = "CREATE UNIQUE INDEX IF NOT EXISTS concept_by_text ON concept (text)"
_TAIL_INDEX = "CREATE INDEX IF NOT EXISTS edge_by_tail ON edge (tail, relation)"
_CHUNK = 900  # stay under SQLite's bound-parameter limit, whatever the build


class SqliteStore:
    name = "sqlite"

    def __init__(self, db: str | Path | None = None):
        if db is None:
            path = config.home() / DEFAULT_FILE
        else:
            path = Path(db).expanduser()
            if path.is_dir():
                raise PlanKGError(f"{path} is a directory, not a SQLite store file")
            path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        try:
            if db is None and not path.exists():
                _install_starter(path)  # inside the try: a damaged cached copy is this store's one-line error
            self._db = sqlite3.connect(path, isolation_level=None)  # transactions are explicit
            self._db.executescript(
                "PRAGMA page_size=16384; PRAGMA journal_mode=WAL; PRAGMA synchronous=NORMAL; PRAGMA temp_store=MEMORY;"
                "PRAGMA cache_size=-262144;"
                "CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL) WITHOUT ROWID;"
            )
            schema = self._meta("schema")
            if schema and schema != SCHEMA_VERSION:
                self._db.close()
                raise PlanKGError(
                    f"{path} is a plan-kg store of schema {schema}; this version reads schema {SCHEMA_VERSION}: "
                    "import into a new file"
                )
            self._db.executescript(f"{_SCHEMA}{_CONCEPT_INDEX};{_TAIL_INDEX};")
            self._db.execute("INSERT OR IGNORE INTO meta VALUES ('schema', ?)", (SCHEMA_VERSION,))
        except sqlite3.DatabaseError as error:
            raise PlanKGError(f"cannot open the SQLite store {path}: {error}") from None

    def __repr__(self) -> str:
        return f"SqliteStore({str(self.path)!r})"

    def _meta(self, key: str, default: str = "") -> str:
        row = self._db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return row[0] if row else default

    def import_edges(self, edges, batch_size: int = 10000, progress=None) -> ImportCounts:
        if batch_size < 1:
            raise PlanKGError(f"batch size must be at least 1, not {batch_size}")
        db = self._db
        with self._transaction():
            if self._meta("starter") == "1":
                self._delete_all()
            db.execute("INSERT OR REPLACE INTO meta VALUES ('starter', '0')")
            fresh = not db.execute("SELECT EXISTS (SELECT 1 FROM concept)").fetchone()[0]
            if fresh:  # one sorted build at the end is faster than inserting into the indexes row by row
                db.execute("DROP INDEX concept_by_text")
                db.execute("DROP INDEX edge_by_tail")
            ids = _ConceptIds(db, fresh)
            relations = dict(db.execute("SELECT name, id FROM relation"))
            # Staged without an index, then merged in key order: sorted inserts into the key's B-tree are
            # several times faster than random ones, and a rollback undoes both.
            db.execute("CREATE TEMP TABLE staged (head INTEGER, relation INTEGER, tail INTEGER, weight REAL)")
            known = ids.known
            concept_id = ids.of
            received = 0
            rows = iter(edges)
            while True:
                batch: list[tuple] = []
                append = batch.append
                for edge in islice(rows, batch_size):
                    head, relation, tail, weight = (
                        edge if type(edge) is tuple else (edge.head, edge.relation, edge.tail, edge.weight)
                    )
                    # Ids start at 1, so a miss (None) and only a miss takes the slow path.
                    append(
                        (
                            known.get(head) or concept_id(head, edge),
                            relations.get(relation) or _relation_id(db, relations, relation, edge),
                            known.get(tail) or concept_id(tail, edge),
                            weight,
                        )
                    )
                if not batch:
                    break
                db.executemany("INSERT INTO staged VALUES (?, ?, ?, ?)", batch)
                received += len(batch)
                if progress is not None:
                    progress(received)
            # rowid in the order keeps the first weight of an edge that the source repeats.
            imported = db.execute(
                "INSERT OR IGNORE INTO edge SELECT head, relation, tail, weight FROM staged "
                "ORDER BY head, relation, tail, rowid"
            ).rowcount
            db.executemany("INSERT INTO concept VALUES (?, ?)", ids.new)  # ascending ids: appended
            db.execute("DROP TABLE temp.staged")
            if fresh:
                db.execute(_CONCEPT_INDEX)
                db.execute(_TAIL_INDEX)
        return ImportCounts(received, imported)

    def subgraph(self, seeds, relations=None, hops=1, top_k=10, min_weight=0.0):
        seeds = check_subgraph_args(seeds, hops, top_k)
        relations = list(dict.fromkeys(relations or []))
        relation_filter = (
            f"AND e.relation IN (SELECT id FROM relation WHERE name IN ({', '.join('?' * len(relations))}))"
            if relations
            else ""
        )

        def one_hop(frontier, turns):
            # The frontier is at most top_k nodes, well under the parameter limit. Each edge's turn: its place in its
            # relation's ranking at hop 1 (the relations take turns), 0 at later hops (the plain order).
            turn = "row_number() OVER (PARTITION BY e.relation ORDER BY e.weight DESC, t.text, h.text)" if turns \
                else "0"
            sql = (
                "SELECT head, relation, tail, weight FROM (SELECT h.text AS head, r.name AS relation, "
                f"t.text AS tail, e.weight AS weight, {turn} AS turn "
                "FROM edge AS e JOIN concept AS h ON h.id = e.head JOIN relation AS r ON r.id = e.relation "
                "JOIN concept AS t ON t.id = e.tail "
                f"WHERE e.head IN (SELECT id FROM concept WHERE text IN ({', '.join('?' * len(frontier))})) "
                f"{relation_filter} AND e.weight >= ?) "
                "ORDER BY turn, weight DESC, relation, tail, head LIMIT ?"
            )
            return self._db.execute(sql, (*frontier, *relations, min_weight, top_k)).fetchall()

        return expand(seeds, hops, one_hop)

    def incoming(self, concepts, relations=None, top_k=10, min_weight=0.0):
        concepts = check_subgraph_args(concepts, 1, top_k)
        relations = list(dict.fromkeys(relations or []))
        relation_filter = (
            f"AND e.relation IN (SELECT id FROM relation WHERE name IN ({', '.join('?' * len(relations))}))"
            if relations
            else ""
        )
        sql = (
            "SELECT h.text, r.name, t.text, e.weight FROM edge AS e "
            "JOIN concept AS h ON h.id = e.head JOIN relation AS r ON r.id = e.relation "
            "JOIN concept AS t ON t.id = e.tail "
            f"WHERE e.tail = (SELECT id FROM concept WHERE text = ?) {relation_filter} AND e.weight >= ? "
            "ORDER BY e.weight DESC, r.name, h.text LIMIT ?"
        )
        return gather_incoming(concepts, lambda concept: self._db.execute(
            sql, (concept, *relations, min_weight, top_k)).fetchall())

    def _existing(self, texts: list[str]) -> set[str]:
        found: set[str] = set()
        for start in range(0, len(texts), _CHUNK):
            chunk = texts[start : start + _CHUNK]
            sql = f"SELECT text FROM concept WHERE text IN ({', '.join('?' * len(chunk))})"
            found.update(text for (text,) in self._db.execute(sql, chunk))
        return found

    def find_concepts(self, texts):
        return concepts.resolve(texts, self._existing)

    def stats(self) -> dict:
        db = self._db
        counts = db.execute(
            "SELECT r.name, c.edges FROM (SELECT relation, count(*) AS edges FROM edge GROUP BY relation) AS c "
            "JOIN relation AS r ON r.id = c.relation ORDER BY r.name"
        )
        relations = dict(counts)
        return {
            "nodes": db.execute("SELECT count(*) FROM concept").fetchone()[0],
            "edges": sum(relations.values()),
            "relations": relations,
        }

    def clear(self) -> None:
        with self._transaction():
            self._delete_all()
            self._db.execute("INSERT OR REPLACE INTO meta VALUES ('starter', '0')")

    @contextmanager
    def _transaction(self):
        """All or nothing: an error or Ctrl-C inside rolls back everything, so the store stays as it was."""
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield
            self._db.execute("COMMIT")
        except BaseException:
            self._db.execute("ROLLBACK")
            raise

    def _delete_all(self) -> None:
        for table in ("edge", "concept", "relation"):
            self._db.execute(f"DELETE FROM {table}")

    def close(self) -> None:
        self._db.close()


class _ConceptIds:
    """Concept text -> id during one import: ``known`` by the spelling given (the hot path, one dict lookup),
    ``of`` for a spelling not met yet (normalize, then this import's texts, then the store, else a new id)."""

    def __init__(self, db: sqlite3.Connection, fresh: bool):
        self._db = db
        self._fresh = fresh
        self.known: dict[str, int] = {}
        self._by_text: dict[str, int] = {}
        self.new: list[tuple[int, str]] = []
        self._next = db.execute("SELECT coalesce(max(id), 0) + 1 FROM concept").fetchone()[0]

    def of(self, spelt: str, edge) -> int:
        text = concepts.normalize(spelt)
        if not text:
            raise PlanKGError(f"an edge needs a head, a relation and a tail: {edge!r:.200}")
        found = self._by_text.get(text)
        if found is None:
            row = None if self._fresh else self._db.execute("SELECT id FROM concept WHERE text = ?", (text,)).fetchone()
            if row is not None:
                found = row[0]
            else:
                found = self._next
                self._next += 1
                self.new.append((found, text))
            self._by_text[text] = found
        self.known[spelt] = found
        return found


def _relation_id(db: sqlite3.Connection, relations: dict[str, int], name: str, edge) -> int:
    if not name:
        raise PlanKGError(f"an edge needs a head, a relation and a tail: {edge!r:.200}")
    relations[name] = db.execute("INSERT INTO relation (name) VALUES (?) RETURNING id", (name,)).fetchone()[0]
    return relations[name]


def starter_graph_path():
    return resources.files("plan_kg") / "data" / STARTER


def _install_starter(path: Path) -> None:
    """Put the starter graph at ``path``: built once per version of it into the cache, then copied."""
    data = starter_graph_path().read_bytes()
    # The key names what the built copy holds: the data, the schema, the tail index (a copy from before it lacks it).
    key = hashlib.sha256(data + SCHEMA_VERSION.encode() + _TAIL_INDEX.encode()).hexdigest()[:16]
    built = config.cache_dir("starter-graph") / f"starter-{key}.sqlite"
    if not built.exists():
        from plan_kg.kg.conceptnet import ConceptNetReader

        scratch = built.with_name(f"{built.name}.{os.getpid()}.tmp")
        scratch.unlink(missing_ok=True)
        store = SqliteStore(scratch)
        with resources.as_file(starter_graph_path()) as source:
            store.import_edges(ConceptNetReader(source, relations=None))
        store._db.execute("INSERT OR REPLACE INTO meta VALUES ('starter', '1')")
        store._db.execute("PRAGMA journal_mode=DELETE")  # one self-contained file to copy
        store.close()
        os.replace(scratch, built)
    # Copied under a temporary name and linked into place, so a concurrent first open never sees half a file;
    # a link, not a rename, because a rename would replace a file another process already has open (its WAL
    # then belongs to a file that is gone: "disk I/O error"). The first link wins, the others drop their copy.
    # The copy is switched to WAL before it is linked: switching needs the file alone, and SQLite refuses it at
    # once, without the busy wait, while another process reads it ("database is locked" under evaluate --jobs).
    scratch = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    shutil.copyfile(built, scratch)
    try:
        with closing(sqlite3.connect(scratch)) as db:  # closed last: SQLite checkpoints, drops -wal and -shm
            db.execute("PRAGMA journal_mode=WAL")
        os.link(scratch, path)
    except FileExistsError:
        pass
    finally:
        scratch.unlink()
