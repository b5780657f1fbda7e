"""Build plan_kg/data/rooms.json: the rooms of the shipped VirtualHome scenes and, for each object class, how many
of its instances stand in each room (an object INSIDE a room). The planner reads which room a task's objects are
in from it: the domain's own data, not a list written by hand.

Source: plan_kg/data/scenes/*.json.xz (built by scripts/build_scenes.py; VirtualHome's example graphs, MIT).
Run from the repository root: python scripts/build_room_index.py
"""

import json
from collections import Counter, defaultdict
from pathlib import Path

from plan_kg.execution.scenes import shipped_scene, shipped_scene_names

TARGET = Path(__file__).resolve().parent.parent / "plan_kg" / "data" / "rooms.json"

rooms: set[str] = set()
inside: defaultdict[str, Counter] = defaultdict(Counter)
for name in shipped_scene_names():
    graph = shipped_scene(name)
    nodes = {node["id"]: node for node in graph["nodes"]}
    room_ids = {node["id"] for node in graph["nodes"] if node.get("category") == "Rooms"}
    rooms |= {nodes[i]["class_name"] for i in room_ids}
    for edge in graph["edges"]:
        if edge["relation_type"] == "INSIDE" and edge["to_id"] in room_ids:
            inside[nodes[edge["from_id"]]["class_name"]][nodes[edge["to_id"]]["class_name"]] += 1
objects = {name: dict(sorted(counts.items())) for name, counts in sorted(inside.items())}
index = {"rooms": sorted(rooms), "objects": objects}
TARGET.write_text(json.dumps(index, indent=0, sort_keys=True) + "\n", encoding="utf-8")
print(f"{len(rooms)} rooms, {len(inside)} object classes -> {TARGET}")
