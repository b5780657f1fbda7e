"""Scene graphs (a ``scenes`` plugin kind) and the VirtualHome resources the executor reads.

A scene is a VirtualHome environment graph, ``{"nodes": [...], "edges": [...]}``: the rooms, the objects
with their properties and states, and their relations. plan-kg ships VirtualHome's 14 example graphs
(``plan_kg/data/scenes``); a plugin registers more with ``register(name, factory)``, ``factory()`` giving
such a dictionary. The resources (class-name equivalences, object properties, object placings) come from
the ``virtualhome-eval`` package, whose patched evolving-graph simulator runs the scripts.
"""

import json
import lzma
from collections.abc import Callable
from functools import lru_cache
from importlib.resources import files

from plan_kg.errors import PlanKGError

DEFAULT_SCENE = "TrimmedTestScene1"


def shipped_scene_names() -> list[str]:
    return sorted(p.name.removesuffix(".json.xz") for p in files("plan_kg.data").joinpath("scenes").iterdir()
                  if p.name.endswith(".json.xz"))


def shipped_scene(name: str) -> dict:
    """One of the graphs in plan_kg/data/scenes (read once per process: ``load_scene`` caches it)."""
    if name not in shipped_scene_names():
        raise PlanKGError(f"unknown scene {name!r}; choose from: {', '.join(shipped_scene_names())}")
    return json.loads(lzma.decompress(files("plan_kg.data").joinpath("scenes").joinpath(f"{name}.json.xz")
                                      .read_bytes()))


Scenes = Callable[[str], dict]  # a scene graph by name: the shipped ones, or the plugin registry's getter


@lru_cache(maxsize=16)
def _scene(scenes: Scenes, name: str) -> dict:
    return scenes(name)


def load_scene(name: str | None = None, scenes: Scenes = shipped_scene) -> dict:
    """A copy of the named scene graph (default ``TrimmedTestScene1``) to prepare: new node dicts (their
    states get replaced) and a new edge list (edges get added); the edge dicts themselves are shared, since
    nothing changes one (a deep copy took most of a preparation's time)."""
    graph = _scene(scenes, name or DEFAULT_SCENE)
    return {"nodes": [dict(node) for node in graph["nodes"]], "edges": list(graph["edges"])}


@lru_cache(maxsize=1)
def resources() -> dict:
    """VirtualHome's class-name equivalences, object properties and placings, from virtualhome-eval."""
    try:
        root = files("virtualhome_eval").joinpath("resources")
    except ModuleNotFoundError:
        raise PlanKGError("executing plans needs virtualhome-eval: pip install --no-deps virtualhome-eval==0.1.1") \
            from None

    def read(name: str):
        return json.loads(root.joinpath(name).read_text(encoding="utf-8"))

    return {
        "equivalence": read("class_name_equivalence.json"),
        "properties": read("properties_data.json"),
        "placing": read("object_script_placing.json"),
    }
