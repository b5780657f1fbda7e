"""The built-in scenes: VirtualHome's example graphs TestScene1-7 and TrimmedTestScene1-7 (see plan_kg.execution)."""

from functools import partial

from plan_kg.execution.scenes import shipped_scene, shipped_scene_names
from plan_kg.hookspecs import hookimpl


@hookimpl
def register_scenes(register):
    for name in shipped_scene_names():
        register(name, partial(shipped_scene, name))
