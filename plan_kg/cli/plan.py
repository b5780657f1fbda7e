"""``plan-kg plan TASK``: write a plan, print its steps (``--explain`` for the trace, ``--json``)."""

from typing import Annotated, Any

import typer

from plan_kg.cli.output import console, err_console, print_json, print_table
from plan_kg.cli.settings import ABLATION_HELP, OPTION_HELP, ablation_changes, split_options, with_setting_options

SEED_HELP = ("Seed of sampling (passed to the backend with each request); PLAN decodes greedily, so its plan "
             "is the same whatever the seed.")


def plan(
    task: str = typer.Argument(..., help="The task, e.g. 'Watch TV'."),
    backend: str = typer.Option(None, help="Generation backend (default: hf)."),
    model: str = typer.Option(None, help="Model name or path for the backend."),
    translator: str = typer.Option(None, help="Translation model plugin (default: sentence-transformers)."),
    translator_model: str = typer.Option(None, help="Model name or path for the translator."),
    domain: str = typer.Option(None, help="robothow, wikihow, open, or a JSON / text file of steps."),
    steps_file: str = typer.Option(None, help="The admissible steps file of a domain that needs one (wikihow)."),
    store: str = typer.Option(None, help="Graph store (default: sqlite)."),
    db: str = typer.Option(None, help="The embedded store's file."),
    seed: int = typer.Option(0, help=SEED_HELP),
    preset: str = typer.Option(None, help="paper: the paper's method (hand-written exemplar, generate selector)."),
    ablation: Annotated[list[str] | None, typer.Option("--ablation", help=ABLATION_HELP)] = None,
    option: Annotated[list[str] | None, typer.Option(
        "--option", "-o", metavar="KEY VALUE", help=OPTION_HELP)] = None,
    explain: bool = typer.Option(False, "--explain", help="Show entities, edges, prompts and each step's match."),
    json_output: bool = typer.Option(False, "--json", help="Print JSON."),
    server: str = typer.Option(None, envvar="PLAN_KG_SERVER", help="A plan-kg serve to plan on (default: the "
                               "one on 127.0.0.1:7526, where one runs)."),
    no_server: bool = typer.Option(False, "--no-server", help="Plan in this process, even where a server runs."),
    **settings: Any,
) -> None:
    """Write a step-by-step plan for TASK."""
    from plan_kg import parsing, plugins

    task = parsing.normalize_task(task)  # a bad task fails before any model loads
    options, backend_options = split_options(option)
    # An ablation over the -o settings, and the named options over both.
    given: dict[str, Any] = {**options, **ablation_changes(ablation),
                             **{key: value for key, value in settings.items() if value is not None}}
    from plan_kg.serve import client  # a running plan-kg serve plans instead: no model loads here (issue 25)

    result = client.plan_on_server(server, no_server, task, domain=domain, settings=given, seed=seed, preset=preset,
                                   local_only={"--backend": backend, "--model": model, "--translator": translator,
                                               "--translator-model": translator_model, "--steps-file": steps_file,
                                               "--store": store, "--db": db, "-o": backend_options},
                                   explain=explain)
    if result is None:
        err_console.print("Loading models and the knowledge graph ...")
        planner = plugins.get_planner(backend=backend, model=model, translator=translator,
                                      translator_model=translator_model, domain=domain, steps_file=steps_file,
                                      store=store, store_options={"db": db} if db else None, seed=seed,
                                      backend_options=backend_options, preset=preset, **given)
        with err_console.status("planning", spinner="dots"):
            result = planner.plan(task)
    if json_output:
        print_json(result.to_dict())
        return
    if explain:
        explain_plan(result)
    state = result.state
    if state.checker is not None:
        from plan_kg.execution.scenes import DEFAULT_SCENE

        scene = result.settings["scene"] or DEFAULT_SCENE
        print_table(f"Plan: {result.task} ({result.domain}), each step run in {scene}",
                    ["#", "step", "simulator", "refused before it"], execution_rows(result))
    else:
        print_table(f"Plan: {result.task} ({result.domain})", ["#", "step"], list(enumerate(result.steps, 1)))
    for note in state.notes:
        err_console.print(f"Note: {note}")


with_setting_options(plan)


def execution_rows(result) -> list[list]:
    """Each step with its script line, and the candidates the simulator refused before it (and why)."""
    rows: list[list] = []
    for number, record in enumerate(result.state.checker.trace(len(result.state.steps)), 1):
        refused = "\n".join(f"{r['step']}: {r['status']}, {r['reason']}" for r in record["refused"])
        if record["step"] is None:  # the plan ended because the simulator refused every candidate
            rows.append(["", "(none)", "every candidate refused", refused])
        else:
            rows.append([number, record["step"], record["line"] or record["status"], refused])
    return rows


def explain_plan(result) -> None:
    explain_state(result.state)
    console.print("Timings: " + ", ".join(f"{name} {seconds:.2f}s" for name, seconds in result.timings.items()))


def explain_state(state) -> None:
    condition = state.condition
    if condition:
        console.print(f"[bold]Condition:[/bold] {condition.kind}: " + ", ".join(
            f"{key} {value!r}" for key, value in condition.to_dict().items()
            if key in ("base", "place", "required") and value))
    for number, part in enumerate(state.parts, 1):  # a composite goal: each part planned on its own
        console.print(f"[bold]Part {number}: {part.task}[/bold]")
        explain_state(part)
    if state.parts:
        return
    console.print(f"[bold]Entities:[/bold] {', '.join(state.entities)}")
    mapped = [f"{entity} -> {concept}" for entity, concept in state.concepts.items() if concept]
    console.print(f"[bold]Concepts:[/bold] {', '.join(mapped) or 'none found'}")
    print_table(
        f"Subgraph: {len(state.edges)} of {len(state.subgraph)} edges kept",
        ["head", "relation", "tail", "hop", "stored", "cosine", "adapted"],
        [[a.edge.head, a.edge.relation, a.edge.tail, a.edge.hop, f"{a.edge.weight:.2f}",
          "" if a.cosine is None else f"{a.cosine:.2f}", f"{a.adapted:.2f}"] for a in state.edges],
    )
    if state.skipped_relations:
        console.print(f"Edges with no operator: {state.skipped_relations}")
    console.print("[bold]P_G:[/bold] " + ("; ".join(state.procedural) or "(empty)"))
    console.print("[bold]P^_G:[/bold] " + ("; ".join(state.hints) or "(empty)"))
    console.print(f"[bold]Task objects:[/bold] {', '.join(state.objects) or 'none'}; goal steps: "
                  f"{'; '.join(state.goals) or 'none'}; room: {state.room or 'none'}")
    exemplars = [program.task for program in state.programs or []]
    console.print("[bold]Exemplars:[/bold] " + ("; ".join(exemplars) or "the domain's hand-written one"))
    written = state.written
    print_table(
        f"Steps (stopped: {written.stop_reason})",
        ["#", "generated", "admissible step", "score", "shortlist (score: parts)"],
        [
            [i, r.generated or "", r.step or "", "" if r.score is None else f"{r.score:.2f}",
             "\n".join(candidate_line(c) for c in r.candidates[:EXPLAINED])]
            for i, r in enumerate(written.records, 1)
        ],
    )
    consensus = state.consensus
    if consensus is not None:
        agreed = ", ".join(f"{name} {score:.2f}" for name, score in zip(consensus.candidates, consensus.agreement,
                                                                        strict=True))
        voters = ", ".join(consensus.voters) or "none"
        console.print(f"[bold]Consensus[/bold] (mean ROUGE-1 with the others and the voters: {voters}): {agreed}; "
                      "the plan is "
                      + ("the model's" if consensus.chosen == "model" else f"{consensus.chosen}'s program"))


EXPLAINED = 5  # candidates shown per step (the trace keeps more)


def candidate_line(candidate: dict) -> str:
    """"find remote_control -1.58 (program: logprob -0.58, repeat -1.00)": a candidate and why it scored so."""
    parts = [f"{key} {value:.2f}" for key, value in candidate.items()
             if isinstance(value, float) and key not in ("score",) and value]
    source = candidate.get("source", "")
    why = f"{source}: {', '.join(parts)}" if source and parts else source or ", ".join(parts)
    return f"{candidate['step']} {candidate['score']:.2f} ({why})"
