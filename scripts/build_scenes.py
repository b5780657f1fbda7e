"""Build plan_kg/data/scenes/*.json.xz, the VirtualHome scene graphs plan-kg ships (the ``scenes`` plugins).

Source: ../shared/data/virtualhome/example_graphs_v2.0.0.tar.xz, VirtualHome's example graphs (MIT licence,
Puig et al. 2018; TestScene1-7 and TrimmedTestScene1-7). Each graph is written compact and xz-compressed.
Run from the repository root: python scripts/build_scenes.py
"""

import json
import lzma
import tarfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SOURCE = ROOT.parent / "shared" / "data" / "virtualhome" / "example_graphs_v2.0.0.tar.xz"
TARGET = ROOT / "plan_kg" / "data" / "scenes"

TARGET.mkdir(parents=True, exist_ok=True)
with tarfile.open(SOURCE) as archive:
    for member in sorted(archive.getmembers(), key=lambda m: m.name):
        if not member.name.endswith("_graph.json"):
            continue
        graph = json.load(archive.extractfile(member))
        name = Path(member.name).name.removesuffix("_graph.json")
        data = json.dumps(graph, separators=(",", ":"), sort_keys=True).encode("utf-8")
        (TARGET / f"{name}.json.xz").write_bytes(lzma.compress(data, preset=9))
        print(f"{name}: {len(graph['nodes'])} nodes, {len(graph['edges'])} edges")
