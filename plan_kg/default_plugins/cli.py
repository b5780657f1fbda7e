"""The built-in commands of ``plan-kg``: registered through the same hook as a plugin's, so a plugin's
command of the same name is refused like any other clash."""

from plan_kg.hookspecs import hookimpl


@hookimpl
def register_commands(register):
    from plan_kg.cli import evaluate, execute, kg, options, plan, plugins, serve

    register("plan", plan.plan)
    register("evaluate", evaluate.evaluate)
    register("execute", execute.execute)
    register("import", kg.import_app)
    register("kg", kg.kg_app)
    register("subgraph", kg.subgraph)
    register("plugins", plugins.list_plugins)
    register("options", options.list_options)
    register("serve", serve.serve)
