"""The plugin manager and the registry of everything plugins register.

Built-in plugins are the modules of this package; external ones come from the entry-point group
``plan_kg``. ``PLAN_KG_PLUGINS`` (comma-separated entry-point names) limits which external plugins
load; set to an empty string it loads none. A plugin that fails to import or to register is reported
in one warning line and skipped, so one broken package never takes the program down.
"""

import importlib
import importlib.metadata
import logging
import os
import pkgutil
from dataclasses import dataclass, field

import pluggy

from plan_kg import hookspecs
from plan_kg.errors import PlanKGError, PluginError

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
    "commands": "command",
}


@dataclass
class PluginInfo:
    name: str
    version: str
    builtin: bool


@dataclass
class Registry:
    """What every plugin registered: ``things[kind][name]`` and who registered it."""

    things: dict[str, dict[str, object]] = field(default_factory=lambda: {kind: {} for kind in KINDS})
    owners: dict[str, dict[str, str]] = field(default_factory=lambda: {kind: {} for kind in KINDS})

    def get(self, kind: str, name: str):
        try:
            return self.things[kind][name]
        except KeyError:
            valid = ", ".join(sorted(self.things[kind])) or "none registered"
            raise PlanKGError(f"unknown {NOUNS[kind]} {name!r}; choose from: {valid}") from None

    def names(self, kind: str) -> list[str]:
        return sorted(self.things[kind])

    def registered_by(self, plugin: str) -> dict[str, list[str]]:
        return {kind: sorted(name for name, owner in self.owners[kind].items() if owner == plugin) for kind in KINDS}


_pm: pluggy.PluginManager | None = None
_infos: dict[str, PluginInfo] = {}
_registry: tuple[frozenset, Registry] | None = None


def builtin_modules() -> list[str]:
    return sorted(f"{__name__}.{module.name}" for module in pkgutil.iter_modules(__path__))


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
    pm = plugin_manager()
    pm.register(plugin, name=name)
    pm.check_pending()
    _infos[name] = PluginInfo(name, version, False)


def unregister_plugin(name: str) -> None:
    plugin_manager().unregister(name=name)
    _infos.pop(name, None)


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
        owner = result.owners[kind].get(name)
        if owner is not None or name in staged:
            raise PluginError(
                f"{NOUNS[kind]} {name!r} is registered by both {owner or impl.plugin_name!r} and {impl.plugin_name!r}"
            )
        staged[name] = thing

    try:
        impl.function(register=register)
    except PluginError:
        raise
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
        result.things[kind][name] = thing
        result.owners[kind][name] = impl.plugin_name


def get(kind: str, name: str):
    """The thing plugin-registered under ``name``; an unknown name is an error listing the valid ones."""
    return registry().get(kind, name)
