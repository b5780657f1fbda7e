// One hop of the breadth-first walk: the top $top_k edges leaving the frontier (see plan_kg.kg.store).
// An empty $relations list means every relation. An edge whose gen is above $published belongs to an import
// that has not finished: not there yet. An edge's ends are never newer than the edge.
MATCH (h:Concept)-[r:EDGE]->(t:Concept)
WHERE h.key IN $frontier
  AND coalesce(r.gen, 0) <= $published
  AND (size($relations) = 0 OR r.relation IN $relations)
  AND r.weight >= $min_weight
RETURN h.text AS head, r.relation AS relation, t.text AS tail, r.weight AS weight
ORDER BY weight DESC, relation, tail, head
LIMIT $top_k
