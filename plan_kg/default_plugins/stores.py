"""The built-in graph stores: the embedded SQLite store (the default) and Neo4j over Bolt."""

from plan_kg.hookspecs import hookimpl


def sqlite_store(db=None):
    from plan_kg.kg.sqlite import SqliteStore

    return SqliteStore(db=db)


def neo4j_store(uri=None, user=None, password=None, database=None):
    from plan_kg.kg.bolt import Neo4jStore

    return Neo4jStore(uri=uri, user=user, password=password, database=database)


@hookimpl
def register_stores(register):
    register("sqlite", sqlite_store)
    register("neo4j", neo4j_store)
