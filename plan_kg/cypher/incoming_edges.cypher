// The top $top_k edges INTO one concept (see plan_kg.kg.store, incoming). An empty $relations list means every
// relation; an edge whose gen is above $published belongs to an import that has not finished.
MATCH (h:Concept)-[r:EDGE]->(t:Concept {key: $key})
WHERE coalesce(r.gen, 0) <= $published
  AND (size($relations) = 0 OR r.relation IN $relations)
  AND r.weight >= $min_weight
RETURN h.text AS head, r.relation AS relation, t.text AS tail, r.weight AS weight
ORDER BY weight DESC, relation, head
LIMIT $top_k
