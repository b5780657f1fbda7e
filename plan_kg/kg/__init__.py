"""ConceptNet: reading the dumps, the GraphStore protocol, the embedded and the Neo4j stores.

``plan_kg.plugins.store()`` makes one: ``store()`` (the config's ``[store] name``, else "sqlite"),
``store("sqlite", db=path)``, ``store("neo4j", uri=..., user=..., password=..., database=...)``.
"""
