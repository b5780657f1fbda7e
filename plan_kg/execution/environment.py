"""A task's environment: a scene graph prepared for the task from its reference program.

The definition, the same for every planner (docs/execution.md has the figures behind it):

1. the scene (``TrimmedTestScene1`` unless told otherwise);
2. every switchable object off and every openable one closed, unless the scene says otherwise;
3. every object the reference program names that the scene lacks (no node of its class or of an
   equivalent class) added, with the properties of ``properties_data.json``: inside the container the
   program has open when it first uses the object (it opens the fridge, then finds the milk), else where
   VirtualHome's ``object_script_placing.json`` puts it (on a surface, or in a container that does not
   open), in that place's room;
4. the states the reference program presumes: an object it switches off before it switches it on starts
   on, one it closes before opening starts open, one it plugs in first starts plugged out (and the other
   way round); clothes it takes off before putting on start worn.

A plan that names an object the environment lacks fails on grounding, as it would on a real robot.
"""

from dataclasses import dataclass, field

from plan_kg.execution.scenes import DEFAULT_SCENE, Scenes, load_scene, resources, shipped_scene
from plan_kg.execution.script import ConversionError, ScriptStep, to_script

# The first action on an object that presumes a state, and the state it presumes.
_PRESUMED_STATES = {"SWITCHOFF": ("ON", "OFF"), "SWITCHON": ("OFF", "ON"), "CLOSE": ("OPEN", "CLOSED"),
                    "OPEN": ("CLOSED", "OPEN"), "PLUGOUT": ("PLUGGED_IN", "PLUGGED_OUT"),
                    "PLUGIN": ("PLUGGED_OUT", "PLUGGED_IN")}
_UNDONE_BY = {"SWITCHOFF": "SWITCHON", "SWITCHON": "SWITCHOFF", "CLOSE": "OPEN", "OPEN": "CLOSE",
              "PLUGOUT": "PLUGIN", "PLUGIN": "PLUGOUT"}


def _equivalence() -> dict[str, list[str]]:
    return resources()["equivalence"]


@dataclass
class Environment:
    """A prepared scene graph and what the preparation did (``added``, ``presumed``)."""

    scene: str
    graph: dict
    added: list[str] = field(default_factory=list)
    presumed: list[str] = field(default_factory=list)
    _classes: set[str] = field(default_factory=set, repr=False)
    _resolved: dict[str, str | None] = field(default_factory=dict, repr=False)
    _simulator_graph: object = field(default=None, repr=False)

    def __post_init__(self):
        self._classes = {node["class_name"] for node in self.graph["nodes"]}

    def resolve(self, name: str) -> str | None:
        """The script name under which the executor finds ``name`` in this scene, or None (a grounding failure).

        Tried in turn: the name itself; a class the equivalences list for it (``computer`` -> ``cpu_case``);
        the name an equivalence lists it under (``tv`` is listed under ``television``); the name without
        underscores or a plural ``s``."""
        if name not in self._resolved:
            self._resolved[name] = self._resolve(name)
        return self._resolved[name]

    def _resolve(self, name: str) -> str | None:
        equivalence = _equivalence()
        for candidate in dict.fromkeys([name, name.replace("_", ""), name.removesuffix("s")]):
            if candidate in self._classes or set(equivalence.get(candidate, [])) & self._classes:
                return candidate
            for key, values in equivalence.items():
                if candidate in values and (key in self._classes or set(values) & self._classes):
                    return key
        return None

    def simulator_graph(self):
        """The graph as the simulator's EnvironmentGraph, built once (runs only overlay their changes)."""
        if self._simulator_graph is None:
            from virtualhome_eval.simulation.evolving_graph.environment import EnvironmentGraph

            self._simulator_graph = EnvironmentGraph(self.graph)
        return self._simulator_graph


def _script(steps: list[str]) -> list[ScriptStep]:
    converted = []
    for step in steps:
        try:
            converted.append(to_script(step))
        except ConversionError:
            continue  # a reference step no action reads adds nothing to the environment
    return converted


def prepare(reference: list[str] | None = None, scene: str | None = None, *, scenes: Scenes = shipped_scene,
            defaults: bool = True, add: bool = True, presume: bool = True) -> Environment:
    """The environment of a task whose reference program is ``reference`` (None: the scene with its defaults),
    in the scene named ``scene`` as ``scenes`` gives it (the shipped ones; the command line passes the plugin
    registry's getter).

    ``defaults``, ``add`` and ``presume`` switch steps 2, 3 and 4 of the definition (for the measurements
    in docs/execution.md that justify it); planners are always judged with all three."""
    graph = load_scene(scene, scenes)
    if defaults:
        _default_states(graph)
    environment = Environment(scene or DEFAULT_SCENE, graph)
    lines = _script(reference or [])
    if add:
        _add_missing(environment, lines)
    if presume:
        _presume(environment, lines)
    return environment


def _add_missing(environment: Environment, lines: list[ScriptStep]) -> None:
    """Add what the program names and the scene lacks: into the container the program has open when it first
    uses the object (it opens the fridge, then finds the milk), else where VirtualHome's placings put it."""
    graph = environment.graph
    opened: list[str] = []
    for script_step in lines:
        if script_step.action == "OPEN":
            opened.append(script_step.objects[0])
        elif script_step.action == "CLOSE" and script_step.objects[0] in opened:
            opened.remove(script_step.objects[0])
        for name in script_step.objects:
            if environment.resolve(name) is not None:
                continue
            container = next(iter(_instances(environment, opened[-1])), None) if opened else None
            if _add_object(graph, name, container):
                environment.added.append(name)
                environment._classes.add(name)
                environment._resolved.clear()  # a name that grounded nowhere may ground now


def _instances(environment: Environment, name: str) -> list[dict]:
    """The scene's nodes the simulator would bind ``name`` to, in the order it tries them."""
    resolved = environment.resolve(name)
    return _nodes_of(environment.graph, {resolved, *_equivalence().get(resolved, [])}) if resolved else []


def _default_states(graph: dict) -> None:
    for node in graph["nodes"]:
        states = set(node["states"])
        if "HAS_SWITCH" in node["properties"]:
            states = (states - {"ON"}) | {"OFF"}
        if "CAN_OPEN" in node["properties"] and not states & {"OPEN", "CLOSED"}:
            states.add("CLOSED")
        node["states"] = sorted(states)


def _nodes_of(graph: dict, names: set[str]) -> list[dict]:
    return [node for node in graph["nodes"] if node["class_name"] in names]


def _rooms_of(graph: dict) -> dict[int, dict]:
    """Each node's room (a room is its own), from the INSIDE edges."""
    rooms = {node["id"]: node for node in graph["nodes"] if node["category"] == "Rooms"}
    located = dict(rooms)
    for edge in graph["edges"]:
        if edge["relation_type"] == "INSIDE" and edge["to_id"] in rooms:
            located[edge["from_id"]] = rooms[edge["to_id"]]
    return located


def _add_object(graph: dict, name: str, container: dict | None = None) -> bool:
    """Add one ``name`` inside ``container``, or where VirtualHome's placings put it: on a surface, or in a
    container that does not open (one in a closed container could not be grabbed before opening it, which a
    program may not do)."""
    data = resources()
    placings = data["placing"].get(name) or []
    rooms = _rooms_of(graph)
    room = rooms.get(container["id"]) if container else None
    if container is not None and room is not None:
        _insert(graph, name, data["properties"].get(name, []), container["id"], room["id"], "INSIDE")
        return True
    ordered = sorted(placings, key=lambda p: p["relation"] != "ON")
    for placing in ordered:
        inside = placing["relation"] in ("IN", "INSIDE")
        for destination in _nodes_of(graph, {placing["destination"], *_equivalence().get(placing["destination"], [])}):
            room = rooms.get(destination["id"])
            if room is None or (inside and "CAN_OPEN" in destination["properties"]):
                continue
            _insert(graph, name, data["properties"].get(name, []), destination["id"], room["id"],
                    "INSIDE" if inside else "ON")
            return True
    # No placing known: on the floor of the first room, where a walk can reach it.
    floors = [n for n in _nodes_of(graph, {"floor"}) if n["id"] in rooms]
    if not floors:
        return False
    _insert(graph, name, data["properties"].get(name, []), floors[0]["id"],
            rooms[floors[0]["id"]]["id"], "ON")
    return True


def _insert(graph: dict, name: str, properties: list[str], destination: int, room: int, relation: str) -> None:
    new_id = max(node["id"] for node in graph["nodes"]) + 1
    states = []
    if "HAS_SWITCH" in properties:
        states.append("OFF")
    if "CAN_OPEN" in properties:
        states.append("CLOSED")
    graph["nodes"].append({"id": new_id, "class_name": name, "category": "Added", "properties": list(properties),
                           "states": states, "prefab_name": None, "bounding_box": None})
    graph["edges"] += [
        {"from_id": new_id, "relation_type": relation, "to_id": destination},
        {"from_id": new_id, "relation_type": "CLOSE", "to_id": destination},
        {"from_id": destination, "relation_type": "CLOSE", "to_id": new_id},
    ]
    if room != destination:
        graph["edges"].append({"from_id": new_id, "relation_type": "INSIDE", "to_id": room})


def _presume(environment: Environment, lines: list[ScriptStep]) -> None:
    """Set the states the program presumes, on the first instance of each object (the one the simulator binds
    first), from what the program does to that object first."""
    graph = environment.graph
    seen: dict[str, set[str]] = {}
    character = next(node for node in graph["nodes"] if node["class_name"] == "character")
    for script_step in lines:
        for name in script_step.objects:
            done = seen.setdefault(name, set())
            action = script_step.action
            nodes = _instances(environment, name)
            if not nodes:
                continue
            node = nodes[0]
            if action in _PRESUMED_STATES and _UNDONE_BY[action] not in done and action not in done:
                wanted, other = _PRESUMED_STATES[action]
                if wanted not in node["states"]:
                    node["states"] = sorted((set(node["states"]) - {other}) | {wanted})
                    environment.presumed.append(f"{name} {wanted.lower().replace('_', ' ')}")
            elif action == "PUTOFF" and not done & {"PUTON", "PUTOFF"}:
                graph["edges"].append({"from_id": node["id"], "relation_type": "ON", "to_id": character["id"]})
                environment.presumed.append(f"{name} worn")
            done.add(action)

