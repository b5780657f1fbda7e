// Hop 1 of the breadth-first walk, the seed's own edges: the top $top_k of them, the relations taking turns (each
// relation's best, then each one's second, ...; see plan_kg.kg.store). Later hops are subgraph_hop. An empty
// $relations list means every relation. An edge whose gen is above $published belongs to an import that has not
// finished: not there yet. An edge's ends are never newer than the edge.
MATCH (h:Concept)-[r:EDGE]->(t:Concept)
WHERE h.key IN $frontier
  AND coalesce(r.gen, 0) <= $published
  AND (size($relations) = 0 OR r.relation IN $relations)
  AND r.weight >= $min_weight
WITH r.relation AS relation, h.text AS head, t.text AS tail, r.weight AS weight
ORDER BY weight DESC, tail, head
WITH relation, collect({head: head, tail: tail, weight: weight}) AS ranked
UNWIND range(0, size(ranked) - 1) AS turn
WITH turn, relation, ranked[turn] AS edge
RETURN edge.head AS head, relation, edge.tail AS tail, edge.weight AS weight
ORDER BY turn, weight DESC, relation, tail, head
LIMIT $top_k
