"""The plugin host: the plugin manager, the registry of everything plugins register, and the getters.

The getters below (``backend``, ``translator``, ``store``, ``domain``, ``dataset``, ``metric``, ``scene``,
``step_selectors``, ``relation_operators``, ...) are the only place a name becomes a plugin's thing: stage
code takes the things (annotated with ``plan_kg.protocols``) and never imports this module. ``get_planner``
builds a ``plan_kg.planner.Planner`` from names.

Built-in plugins are the modules of ``plan_kg.default_plugins`` listed in ``BUILTINS``, registered like any
other (by name: this module imports none of them); external ones come from the entry-point group ``plan_kg``.
``PLAN_KG_PLUGINS`` (comma-separated entry-point names) limits which external plugins load; set to an empty
string it loads none. A plugin that fails to import or to
register is reported in one warning line and skipped, so one broken package never takes the program down.
"""

import importlib
import importlib.metadata
import inspect
import logging
import os
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pluggy

from plan_kg import config, hookspecs
from plan_kg.errors import PlanKGError
from plan_kg.options import Declared, Options
from plan_kg.protocols import Backend, Dataset, GraphStore, Metric, PlannerFactory, RelationOperator, Translator

if TYPE_CHECKING:
    from plan_kg.domains import Domain
    from plan_kg.planner import Planner

log = logging.getLogger("plan_kg")

# The kinds of things plugins register, each with the hook that registers it.
KINDS = {
    "backends": "register_backends",
    "translators": "register_translators",
    "relation_operators": "register_relation_operators",
    "stores": "register_stores",
    "domains": "register_domains",
    "datasets": "register_datasets",
    "metrics": "register_metrics",
    "scenes": "register_scenes",
    "step_selectors": "register_step_selectors",
    "planners": "register_planners",
    "commands": "register_commands",
}
# Singular nouns for messages such as "unknown backend 'x'".
NOUNS = {
    "backends": "backend",
    "translators": "translator",
    "relation_operators": "relation operator",
    "stores": "store",
    "domains": "domain",
    "datasets": "dataset",
    "metrics": "metric",
    "scenes": "scene",
    "step_selectors": "step selector",
    "planners": "planner",
    "commands": "command",
}


@dataclass
class PluginInfo:
    name: str
    version: str
    builtin: bool


# The built-in plugins, in the order they register.
BUILTINS = (
    "backends",
    "translators",
    "operators",
    "stores",
    "domains",
    "datasets",
    "metrics",
    "scenes",
    "selectors",
    "planners",
    "cli",
)
DEFAULT_BACKEND = "hf"
DEFAULT_TRANSLATOR = "sentence-transformers"
DEFAULT_STORE = "sqlite"


@dataclass
class Registry:
    """What every plugin registered: ``entries[kind][name]`` and who registered it."""

    entries: dict[str, dict[str, Any]] = field(default_factory=lambda: {kind: {} for kind in KINDS})
    owners: dict[str, dict[str, str]] = field(default_factory=lambda: {kind: {} for kind in KINDS})

    def get(self, kind: str, name: str) -> Any:
        try:
            return self.entries[kind][name]
        except KeyError:
            valid = ", ".join(sorted(self.entries[kind])) or "none registered"
            raise PlanKGError(f"unknown {NOUNS[kind]} {name!r}; choose from: {valid}") from None

    def names(self, kind: str) -> list[str]:
        return sorted(self.entries[kind])

    def registered_by(self, plugin: str) -> dict[str, list[str]]:
        return {kind: sorted(name for name, owner in self.owners[kind].items() if owner == plugin) for kind in KINDS}


_pm: pluggy.PluginManager | None = None
_infos: dict[str, PluginInfo] = {}
_registry: tuple[frozenset, Registry] | None = None


def builtin_modules() -> list[str]:
    return [f"plan_kg.default_plugins.{name}" for name in BUILTINS]


def plugin_manager() -> pluggy.PluginManager:
    """The process's plugin manager, with built-in and allowed external plugins registered."""
    global _pm
    if _pm is not None:
        return _pm
    pm = pluggy.PluginManager("plan_kg")
    pm.add_hookspecs(hookspecs)
    version = importlib.metadata.version("plan-kg")
    for module_name in builtin_modules():
        _load(pm, module_name.rsplit(".", 1)[1], version, True, lambda m=module_name: importlib.import_module(m))
    allowed = os.environ.get("PLAN_KG_PLUGINS")
    wanted = None if allowed is None else {name.strip() for name in allowed.split(",") if name.strip()}
    for entry_point in importlib.metadata.entry_points(group="plan_kg"):
        if wanted is not None and entry_point.name not in wanted:
            continue
        dist_version = entry_point.dist.version if entry_point.dist else "unknown"
        _load(pm, entry_point.name, dist_version, False, entry_point.load)
    _drop_unknown_hooks(pm)
    _pm = pm
    return pm


def _load(pm: pluggy.PluginManager, name: str, version: str, builtin: bool, load) -> None:
    if pm.has_plugin(name):
        other = "a built-in plugin" if _infos[name].builtin else "another package"
        log.warning("plugin %r skipped: %s already uses that name", name, other)
        return
    try:
        pm.register(load(), name=name)
    except Exception as error:  # any failure of third-party code must not stop the program
        log.warning("plugin %r failed to load and was skipped: %s: %s", name, type(error).__name__, error)
        return
    _infos[name] = PluginInfo(name, version, builtin)


def _drop_unknown_hooks(pm: pluggy.PluginManager) -> None:
    # pm.check_pending() stops at the first misspelt hook; a bad plugin should be dropped with a warning.
    for hook_name, caller in vars(pm.hook).items():
        if hook_name.startswith("_") or caller.has_spec():
            continue
        for impl in caller.get_hookimpls():
            if not impl.optionalhook and pm.is_registered(impl.plugin):
                log.warning("plugin %r skipped: it implements unknown hook %r", impl.plugin_name, hook_name)
                pm.unregister(impl.plugin)
    pm.check_pending()


def register_plugin(plugin: object, name: str, version: str = "test") -> None:
    """Register a plugin object by hand (tests, notebooks); ``unregister_plugin`` removes it."""
    global _registry
    pm = plugin_manager()
    pm.register(plugin, name=name)
    pm.check_pending()
    _infos[name] = PluginInfo(name, version, False)
    _registry = None  # another object under a name seen before must not get the old registrations


def unregister_plugin(name: str) -> None:
    global _registry
    plugin_manager().unregister(name=name)
    _infos.pop(name, None)
    _registry = None


def plugins() -> list[PluginInfo]:
    pm = plugin_manager()
    return [_infos[name] for name, _ in sorted(pm.list_name_plugin()) if name in _infos]


def hooks_of(name: str) -> list[str]:
    pm = plugin_manager()
    plugin = pm.get_plugin(name)
    return sorted(caller.name for caller in pm.get_hookcallers(plugin) or [])


def registry() -> Registry:
    """Call every registering hook once (cached until a plugin is registered or unregistered)."""
    global _registry
    pm = plugin_manager()
    key = frozenset(name for name, _ in pm.list_name_plugin())
    if _registry is not None and _registry[0] == key:
        return _registry[1]
    result = Registry()
    for kind, hook_name in KINDS.items():
        for impl in getattr(pm.hook, hook_name).get_hookimpls():
            _collect(result, kind, impl)
    _registry = (key, result)
    return result


def _collect(result: Registry, kind: str, impl) -> None:
    staged: dict[str, object] = {}

    def register(name: str, thing: object) -> None:
        # The first registration of a name wins (built-ins register first): a later one is refused, with
        # one warning naming both owners, and the rest of that plugin still counts.
        owner = result.owners[kind].get(name) or (impl.plugin_name if name in staged else None)
        if owner is not None:
            log.warning("%s %r of plugin %r refused: %r already registers it", NOUNS[kind], name,
                        impl.plugin_name, owner)
            return
        staged[name] = thing

    try:
        impl.function(register=register)
    except Exception as error:  # a plugin's own bug: skip what it registered here, keep the rest
        log.warning(
            "plugin %r failed in %s and was skipped: %s: %s",
            impl.plugin_name,
            KINDS[kind],
            type(error).__name__,
            error,
        )
        return
    for name, thing in staged.items():
        result.entries[kind][name] = thing
        result.owners[kind][name] = impl.plugin_name


def get(kind: str, name: str) -> Any:
    """The thing plugin-registered under ``name``; an unknown name is an error listing the valid ones."""
    return registry().get(kind, name)


def names(kind: str) -> list[str]:
    """The names registered for ``kind``, sorted."""
    return registry().names(kind)


def registered(kind: str, name: str) -> bool:
    return name in registry().entries[kind]


def listing() -> list[dict]:
    """Every plugin: its name, version, whether built in, its hooks and what it registered."""
    result = registry()
    return [
        {
            "name": info.name,
            "version": info.version,
            "builtin": info.builtin,
            "hooks": hooks_of(info.name),
            "registered": result.registered_by(info.name),
        }
        for info in plugins()
    ]


# The getters: one per kind, each the only way from a name to that kind's thing.


def backend_factory(name: str | None = None):
    """The factory of backend ``name`` (default hf), to check a name before any model loads."""
    return get("backends", name or DEFAULT_BACKEND)


def backend_options(name: str | None = None, given: dict | None = None) -> dict:
    """Backend ``name``'s options: ``[backends.NAME]`` in config.toml, overridden by ``given``, checked and typed
    by the backend's options class where its factory names one (``factory.options``, a
    ``plan_kg.backends.options.BackendOptions``): an unknown key is an error that lists the valid ones."""
    name = name or DEFAULT_BACKEND
    factory = backend_factory(name)
    configured = config.load_config().get("backends", {}).get(name, {})
    merged = {**(configured if isinstance(configured, dict) else {}), **(given or {})}
    kind = getattr(factory, "options", None)
    return kind.parse(name, merged).to_dict() if kind is not None else merged


def backend(name: str | None = None, model: str | None = None, **options) -> Backend:
    """A generation backend made with ``model`` and the backend's own ``options`` (see ``backend_options``)."""
    return backend_factory(name)(model=model, **backend_options(name, options))


def check_translator(name: str | None = None) -> None:
    get("translators", name or DEFAULT_TRANSLATOR)


@lru_cache(maxsize=8)
def translator(name: str | None = None, model: str | None = None) -> Translator:
    """The translator plugin ``name`` with ``model``, loaded once per process."""
    return get("translators", name or DEFAULT_TRANSLATOR)(model=model)


def store(name: str | None = None, **options) -> GraphStore:
    """The GraphStore registered as ``name`` (default: ``[store] name`` in config.toml, else sqlite), made
    with ``options``. Options that are None are left out, so a caller can pass its command-line options
    straight through and let the store use its own defaults."""
    name = config.setting("store", "name", name, DEFAULT_STORE)
    factory = get("stores", name)
    options = {key: value for key, value in options.items() if value is not None}
    try:
        inspect.signature(factory).bind(**options)
    except TypeError as error:
        raise PlanKGError(f"store {name!r}: {error}") from None
    except ValueError:  # a factory without a signature (a C callable): let the call itself judge
        pass
    return factory(**options)


def domain(name_or_path: str, steps_file: str | Path | None = None, steps: Sequence[str] | None = None):
    """A registered domain by name (with ``steps`` in place of its own, where given), or a JSON / text list of
    steps by path (``plan_kg.domains.Domain``)."""
    from plan_kg.domains import from_file

    if registered("domains", name_or_path):
        return get("domains", name_or_path)(steps_file=steps_file, **({"steps": steps} if steps else {}))
    path = Path(name_or_path)
    if path.suffix.lower() in (".json", ".txt") or path.exists():
        return from_file(path)
    return get("domains", name_or_path)  # raises: unknown domain, with the valid names


def dataset(name: str, data_dir: str | Path | None = None) -> Dataset:
    return get("datasets", name)(data_dir=data_dir)


def metric(name: str) -> Metric:
    return get("metrics", name)


def scene(name: str) -> dict:
    """The graph scene plugin ``name`` gives: ``{"nodes": [...], "edges": [...]}``."""
    graph = get("scenes", name)()
    if not isinstance(graph, dict) or not isinstance(graph.get("nodes"), list) or not isinstance(
            graph.get("edges"), list):
        raise PlanKGError(f"scene {name!r} is not a VirtualHome graph (a dict of 'nodes' and 'edges')")
    return graph


def step_selectors() -> dict[str, Any]:
    """Every step selector's factory by name: ``factory(options)`` gives a StepSelector, ``factory.options``
    (where it has one) is its ``plan_kg.options.Options`` class."""
    return {name: _with_options(factory) for name, factory in registry().entries["step_selectors"].items()}


def _with_options(factory):
    if hasattr(factory, "options"):
        return factory

    def no_options(options):
        return factory(options)

    no_options.options = Options  # type: ignore[attr-defined]
    return no_options


def planner(name: str) -> PlannerFactory:
    """The factory of evaluation planner ``name``: ``factory(context)`` gives ``plan(example) -> dict``."""
    return get("planners", name)


def relation_operators() -> dict[str, RelationOperator]:
    """Every relation operator by ConceptNet relation name."""
    return dict(registry().entries["relation_operators"])


def commands() -> dict[str, Any]:
    """Every CLI command by name: a function or a ``typer.Typer`` group."""
    return dict(registry().entries["commands"])


def declared_options() -> list[Declared]:
    """Every option a user can set: each stage's settings, each step selector's and each backend's options."""
    from plan_kg.settings import STAGE_SETTINGS

    found = [item for stage, kind in STAGE_SETTINGS.items() for item in kind.declared(stage)]
    for name, factory in sorted(step_selectors().items()):
        found += factory.options.declared(f"selector {name}")
    for name, factory in sorted(registry().entries["backends"].items()):
        kind = getattr(factory, "options", None)
        found += kind.declared(f"backend {name}") if kind is not None else []
    return found


# get_planner's arguments take the getters' names (translator=, store=, ...): these keep them in reach.
_translator, _store, _domain, _backend_options = translator, store, domain, backend_options


def get_planner(
    backend: str | None = None,
    model: str | None = None,
    translator: str | None = None,
    translator_model: str | None = None,
    domain: "str | Domain | None" = None,
    steps_file: str | None = None,
    store: str | None = None,
    store_options: dict | None = None,
    seed: int | None = 0,
    backend_options: dict | None = None,
    preset: str | None = None,
    generation: bool = True,
    **settings,
) -> "Planner":
    """A ``plan_kg.Planner`` from plugin names and settings (``plan_kg.settings``): names default to
    ``[plan]`` in config.toml, then to the built-ins (hf's Gemma 3 270M, sentence-transformers, the sqlite
    store, robothow). Every name and setting is checked before any model loads. ``generation=False`` loads no
    language model: the planner runs the knowledge stages alone (``plan-kg subgraph``)."""
    from plan_kg import parsing
    from plan_kg.domains import Domain
    from plan_kg.planner import Planner, admissible_steps
    from plan_kg.settings import Settings

    selectors = step_selectors()
    resolved = Settings.resolve(selectors, preset, **settings)
    parsing.check_tagger()
    backend_name = config.setting("plan", "backend", backend)
    factory = backend_factory(backend_name) if generation else None
    options = _backend_options(backend_name, backend_options) if generation else {}
    translator_name = config.setting("plan", "translator", translator, DEFAULT_TRANSLATOR)
    check_translator(translator_name)
    the_domain: Domain = domain if isinstance(domain, Domain) else \
        _domain(config.setting("plan", "domain", domain, "robothow"), steps_file)
    graph = _store(store, **(store_options or {}))
    embedder = _translator(translator_name, config.setting("plan", "translator_model", translator_model))
    # The domain's steps are embedded (first run) or read from the cache while the language model loads. Only
    # this overlaps, after one embedding here has done the translator's own lazy imports: importing
    # transformers from two threads at once can fail in its lazy module.
    embedder.embed(["warm up"])
    steps_ready = _in_background(lambda: the_domain.steps is not None and admissible_steps(the_domain, embedder))
    model_backend = factory(model=config.setting("plan", "model", model), **options) if factory else None
    steps_ready()
    notes: tuple[str, ...] = ()
    if model_backend is not None and settings.get("selector") is None and resolved.selection.selector == "score" \
            and not hasattr(model_backend, "score"):
        # An API backend gives no scores of given text: its default is the paper's selector.
        resolved = resolved.changed(selectors, selector="generate")
        notes = (f"the {model_backend.name!r} backend cannot score steps: the generate selector wrote them",)
    return Planner(model_backend, embedder, graph, the_domain, selectors, relation_operators(), settings=resolved,
                   seed=seed, scenes=scene, notes=notes)


def _in_background(work: Callable[[], object]) -> Callable[[], object]:
    """Start ``work`` in a thread; the returned call waits for its result or raises its error.

    A daemon thread, so that Ctrl-C during loading ends the process instead of waiting for the work."""
    outcome: dict = {}

    def run() -> None:
        try:
            outcome["result"] = work()
        except BaseException as error:  # re-raised in the caller's thread
            outcome["error"] = error

    thread = threading.Thread(target=run, daemon=True)
    thread.start()

    def result():
        thread.join()
        if "error" in outcome:
            raise outcome["error"]
        return outcome["result"]

    return result
