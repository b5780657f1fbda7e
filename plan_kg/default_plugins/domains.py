"""The built-in domains: robothow (shipped), wikihow (needs its steps file), open (no translation)."""

from plan_kg.domains import open_domain, robothow, wikihow
from plan_kg.hookspecs import hookimpl


@hookimpl
def register_domains(register):
    register("robothow", robothow)
    register("wikihow", wikihow)
    register("open", open_domain)
