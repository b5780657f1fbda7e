"""For plugin authors' tests: the conformance suite every GraphStore passes (the built-in stores included).

Subclass ``GraphStoreConformance`` in a test module and give it a ``store`` fixture that yields an empty store;
pytest runs every case on it::

    import pytest
    from plan_kg.testing import GraphStoreConformance


    class TestMyStore(GraphStoreConformance):
        @pytest.fixture
        def store(self, tmp_path):
            store = MyStore(tmp_path / "graph")
            yield store
            store.close()

The cases pin the walk that ``plan_kg.kg.store`` documents, on a small graph worked out by hand.
"""

import pytest

from plan_kg.errors import PlanKGError
from plan_kg.kg.concepts import normalize
from plan_kg.kg.edges import Edge

# A small graph whose subgraphs are worked out by hand below.
GRAPH = [
    Edge("watch tv", "HasPrerequisite", "turn on tv", 2.0),
    Edge("watch tv", "UsedFor", "relax", 1.0),
    Edge("watch tv", "AtLocation", "living room", 1.0),
    Edge("watch tv", "AtLocation", "bedroom", 1.0),
    Edge("watch tv", "Causes", "boredom", 0.5),
    Edge("turn on tv", "HasPrerequisite", "find remote", 3.0),
    Edge("turn on tv", "AtLocation", "living room", 1.0),
    Edge("living room", "AtLocation", "house", 1.0),
    Edge("living room", "UsedFor", "watch tv", 1.5),
    Edge("find remote", "AtLocation", "couch", 1.0),
    Edge("bedroom", "AtLocation", "house", 2.0),
]


def triples(edges) -> list[tuple]:
    return [(e.head, e.relation, e.tail, e.weight, e.hop, e.seed) for e in edges]


class GraphStoreConformance:
    """The cases; a subclass provides the ``store`` fixture (an empty store, closed after the test)."""

    def test_subgraph_semantics(self, store):
        assert store.import_edges(GRAPH).imported == len(GRAPH)
        # hop 1: 3 edges, the relations taking turns (each relation's best by weight, ties by tail; each turn by
        # weight, ties by relation), so UsedFor's edge comes before AtLocation's second; hop 2 from the kept tails
        # not yet visited ("relax" has none), top 3 by weight, ties by relation then tail.
        assert triples(store.subgraph(["Watch_TV"], hops=2, top_k=3)) == [
            ("watch tv", "HasPrerequisite", "turn on tv", 2.0, 1, "watch tv"),
            ("watch tv", "AtLocation", "bedroom", 1.0, 1, "watch tv"),
            ("watch tv", "UsedFor", "relax", 1.0, 1, "watch tv"),
            ("turn on tv", "HasPrerequisite", "find remote", 3.0, 2, "watch tv"),
            ("bedroom", "AtLocation", "house", 2.0, 2, "watch tv"),
            ("turn on tv", "AtLocation", "living room", 1.0, 2, "watch tv"),
        ]
        # The same edges at hop 1 (the relations taking turns) and at hop 2 (the plain order).
        store.import_edges([Edge("sofa", "UsedFor", "nap"), Edge("nap", "AtLocation", "couch"),
                            Edge("nap", "AtLocation", "bed"), Edge("nap", "Causes", "rest")])
        assert triples(store.subgraph(["nap"], top_k=2)) == [
            ("nap", "AtLocation", "bed", 1.0, 1, "nap"), ("nap", "Causes", "rest", 1.0, 1, "nap")]
        assert triples(store.subgraph(["sofa"], hops=2, top_k=2))[1:] == [
            ("nap", "AtLocation", "bed", 1.0, 2, "sofa"), ("nap", "AtLocation", "couch", 1.0, 2, "sofa")]
        # The relation filter, min weight, and a third hop from the tails hop 2 reached first.
        assert triples(store.subgraph(["watch tv"], relations=["HasPrerequisite", "AtLocation"], hops=3, top_k=1)) == [
            ("watch tv", "HasPrerequisite", "turn on tv", 2.0, 1, "watch tv"),
            ("turn on tv", "HasPrerequisite", "find remote", 3.0, 2, "watch tv"),
            ("find remote", "AtLocation", "couch", 1.0, 3, "watch tv"),
        ]
        assert triples(store.subgraph(["living room"], hops=3, min_weight=1.2)) == [
            ("living room", "UsedFor", "watch tv", 1.5, 1, "living room"),
            ("watch tv", "HasPrerequisite", "turn on tv", 2.0, 2, "living room"),
            ("turn on tv", "HasPrerequisite", "find remote", 3.0, 3, "living room"),
        ]
        # Seeds expand independently, repeats and unknown seeds give nothing more.
        both = store.subgraph(["bedroom", "no such thing", "Bedroom", "find remote"], hops=1)
        assert triples(both) == [
            ("bedroom", "AtLocation", "house", 2.0, 1, "bedroom"),
            ("find remote", "AtLocation", "couch", 1.0, 1, "find remote"),
        ]
        assert store.subgraph([], hops=2) == []

    def test_incoming_edges(self, store):
        store.import_edges(GRAPH + [Edge("remote", "UsedFor", "watch tv", 1.5), Edge("couch", "UsedFor", "watch tv")])
        # The edges into each concept: by weight, ties by relation then head; hop 1, the concept as seed.
        assert triples(store.incoming(["Watch_TV", "house", "no such thing", "watch tv"], top_k=2)) == [
            ("living room", "UsedFor", "watch tv", 1.5, 1, "watch tv"),
            ("remote", "UsedFor", "watch tv", 1.5, 1, "watch tv"),
            ("bedroom", "AtLocation", "house", 2.0, 1, "house"),
            ("living room", "AtLocation", "house", 1.0, 1, "house"),
        ]
        assert triples(store.incoming(["living room"], relations=["AtLocation"], min_weight=0.5)) == [
            ("turn on tv", "AtLocation", "living room", 1.0, 1, "living room"),
            ("watch tv", "AtLocation", "living room", 1.0, 1, "living room"),
        ]
        assert store.incoming(["watch tv"], relations=["Causes"]) == [] and store.incoming([]) == []
        with pytest.raises(PlanKGError):
            store.incoming(["watch tv"], top_k=0)

    def test_bad_subgraph_arguments(self, store):
        for kwargs in ({"hops": 0}, {"hops": 4}, {"top_k": 0}):
            with pytest.raises(PlanKGError):
                store.subgraph(["watch tv"], **kwargs)
        with pytest.raises(PlanKGError, match="list"):
            store.subgraph("watch tv")

    def test_import_twice_counts_duplicates_and_keeps_first_weight(self, store):
        first = store.import_edges(GRAPH + [("Watch_TV", "UsedFor", "relax", 9.0)], batch_size=4)
        assert (first.received, first.imported, first.duplicates) == (12, 11, 1)
        again = store.import_edges(GRAPH, batch_size=5)
        assert (again.imported, again.duplicates) == (0, 11)
        assert store.stats() == {
            "nodes": 9,
            "edges": 11,
            "relations": {"AtLocation": 6, "Causes": 1, "HasPrerequisite": 2, "UsedFor": 2},
        }
        assert [e.weight for e in store.subgraph(["watch tv"], relations=["UsedFor"])] == [1.0]

    def test_find_concepts_exact_then_fallbacks(self, store):
        store.import_edges(GRAPH + [Edge("cup", "AtLocation", "cupboard"), Edge("live room", "AtLocation", "house"),
                                    Edge("brush your tooth", "UsedFor", "clean tooth"),
                                    Edge("tooth", "UsedFor", "chew"),
                                    Edge("make coffee", "HasSubevent", "pour coffee into coffee maker")])
        texts = ["Watch  TV", "the cups", "Living Room", "a big couch", "xyzzy", "", "Brush my teeth", "teeth",
                 "Make a cup of coffee"]
        assert store.find_concepts(texts) == {
            "Watch  TV": "watch tv",
            "the cups": "cup",
            "Living Room": "living room",  # exact wins over the lemmatised form
            "a big couch": "couch",  # the head noun
            "xyzzy": None,
            "": None,
            "Brush my teeth": "brush your tooth",  # ConceptNet's "your" for "my", and an irregular plural
            "teeth": "tooth",
            "Make a cup of coffee": "make coffee",  # a measure of a thing is the thing
        }
        store.clear()
        assert store.find_concepts(["Living Room"]) == {"Living Room": None}

    def test_clear_and_stats(self, store):
        store.import_edges(GRAPH)
        store.clear()
        assert store.stats() == {"nodes": 0, "edges": 0, "relations": {}}
        assert store.subgraph(["watch tv"]) == []

    def test_interrupted_import_leaves_the_store_as_it_was(self, store):
        store.import_edges(GRAPH)
        before = store.stats()

        def interrupt(done):
            if done >= 4:
                raise KeyboardInterrupt

        more = [Edge(f"thing {i}", "AtLocation", "house") for i in range(10)]
        with pytest.raises(KeyboardInterrupt):
            store.import_edges(more, batch_size=2, progress=interrupt)
        assert store.stats() == before
        assert store.find_concepts(["thing 1"]) == {"thing 1": None}

    def test_hostile_text_is_stored_normalized_and_found_verbatim(self, store):
        store.import_edges(GRAPH)
        # Text from the API with quotes, $, a real newline and Cypher: stored as normalized, found verbatim.
        nasty = 'it\'s "quoted" $x \\ MATCH (n) DETACH DELETE n\nRETURN 1 }'
        store.import_edges([Edge(nasty, "UsedFor", "'; DROP TABLE edge;--")])
        assert store.find_concepts([nasty])[nasty] == " ".join(nasty.lower().split())
        assert "\\" in normalize(nasty) and "$x" in normalize(nasty)
        assert [e.tail for e in store.subgraph([nasty])] == ["'; drop table edge;--"]
        assert triples(store.subgraph(["watch tv"], hops=2, top_k=3))[:3] == [
            ("watch tv", "HasPrerequisite", "turn on tv", 2.0, 1, "watch tv"),
            ("watch tv", "AtLocation", "bedroom", 1.0, 1, "watch tv"),
            ("watch tv", "UsedFor", "relax", 1.0, 1, "watch tv"),
        ]
