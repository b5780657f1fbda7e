"""``plan-kg plan TASK``: write a plan, print its steps (``--explain`` for the trace, ``--json``)."""

from typing import Annotated, Any

import typer

from plan_kg.cli.output import console, err_console, print_json, print_table
from plan_kg.errors import PlanKGError

OPTION_HELP = ("A backend option, repeatable: -o threads 2 (hf, bart), -o base_url http://127.0.0.1:8000/v1 "
               "(openai); the same keys as \\[backends.NAME] in config.toml. An unknown key lists the valid ones.")
SEED_HELP = ("Seed of sampling (passed to the backend with each request); PLAN decodes greedily, so its plan "
             "is the same whatever the seed.")


def backend_options(pairs: list[str] | None) -> dict[str, str]:
    """``-o KEY VALUE`` pairs (joined by ``plan_kg.cli.pair_options``) as a dict; the backend's options class
    reads each value as its type."""
    from plan_kg.cli import PAIR

    options: dict[str, str] = {}
    for pair in pairs or []:
        key, separator, value = pair.partition(PAIR)
        if not separator:
            raise PlanKGError(f"-o takes a key and a value: -o KEY VALUE, got -o {pair}")
        if key in options:
            raise PlanKGError(f"backend option {key!r} given twice")
        options[key] = value
    return options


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
    hops: int = typer.Option(None, help="Subgraph hops, 1 to 3 (default 3)."),
    top_k: int = typer.Option(None, help="Edges kept per hop (default 10)."),
    max_steps: int = typer.Option(None, help="Most steps in a plan (default 20)."),
    threshold: float = typer.Option(None, help="Stop when the best admissible match scores below (default 0.7)."),
    concept_ratio: int = typer.Option(None, help="Concepts kept per word of the task (default 3)."),
    cosine_threshold: float = typer.Option(None, help="Least cosine of a concept to the task (default 0.4)."),
    edge_threshold: float = typer.Option(None, help="Least adapted edge weight (default 0.6)."),
    no_adaption: bool = typer.Option(False, "--no-adaption", help="Ablation: rank edges by stored weight."),
    no_symbolic: bool = typer.Option(False, "--no-symbolic", help="Ablation: raw concepts as the prompt."),
    no_knowledge_translation: bool = typer.Option(
        False, "--no-knowledge-translation", help="Ablation: P_G instead of the admissible P^_G."
    ),
    no_knowledge: bool = typer.Option(False, "--no-knowledge", help="Ablation: no knowledge prompt at all."),
    preset: str = typer.Option(None, help="paper: the paper's method (hand-written exemplar, generate selector)."),
    selector: str = typer.Option(None, help="Step selector: score (default) or generate (the paper's)."),
    retrieve: int = typer.Option(None, help="Programs retrieved from the domain's pool as exemplars (default 3)."),
    execute: bool = typer.Option(False, "--execute", help="Run each step in VirtualHome's simulator before "
                                 "accepting it; a failing step gives way to the next candidate."),
    scene: str = typer.Option(None, help="The scene of --execute (default TrimmedTestScene1)."),
    option: Annotated[list[str] | None, typer.Option(
        "--option", "-o", metavar="KEY VALUE", help=OPTION_HELP)] = None,
    explain: bool = typer.Option(False, "--explain", help="Show entities, edges, prompts and each step's match."),
    json_output: bool = typer.Option(False, "--json", help="Print JSON."),
    server: str = typer.Option(None, envvar="PLAN_KG_SERVER", help="A plan-kg serve to plan on (default: the "
                               "one on 127.0.0.1:7526, where one runs)."),
    no_server: bool = typer.Option(False, "--no-server", help="Plan in this process, even where a server runs."),
) -> None:
    """Write a step-by-step plan for TASK."""
    from plan_kg import Planner, parsing

    task = parsing.normalize_task(task)  # a bad task fails before any model loads
    settings: dict[str, Any] = {
        "hops": hops,
        "top_k": top_k,
        "max_steps": max_steps,
        "threshold": threshold,
        "concept_ratio": concept_ratio,
        "cosine_threshold": cosine_threshold,
        "edge_threshold": edge_threshold,
        "adaption": False if no_adaption else None,
        "symbolic": False if no_symbolic else None,
        "knowledge_translation": False if no_knowledge_translation else None,
        "knowledge": False if no_knowledge else None,
        "selector": selector,
        "retrieve": retrieve,
        "execute": True if execute else None,
        "scene": scene,
    }
    options = backend_options(option)
    from plan_kg.serve import client  # a running plan-kg serve plans instead: no model loads here (issue 25)

    result = client.plan_on_server(server, no_server, task, domain=domain, settings=settings, seed=seed,
                                   preset=preset, local_only={"--backend": backend, "--model": model,
                                   "--translator": translator, "--translator-model": translator_model,
                                   "--steps-file": steps_file, "--store": store, "--db": db, "-o": options})
    if result is None:
        err_console.print("Loading models and the knowledge graph ...")
        planner = Planner(
            backend=backend,
            model=model,
            translator=translator,
            translator_model=translator_model,
            domain=domain,
            steps_file=steps_file,
            store=store,
            store_options={"db": db} if db else None,
            seed=seed,
            backend_options=options,
            preset=preset,
            **{key: value for key, value in settings.items() if value is not None},
        )
        planner.admissible()  # embeds the domain's steps on the first run (cached on disk after), with progress
        with err_console.status("planning", spinner="dots"):
            result = planner.plan(task)
    if json_output:
        print_json(result.to_dict())
        return
    if explain:
        explain_plan(result)
    if "execution" in result.trace:
        from plan_kg.execution.scenes import DEFAULT_SCENE

        scene = result.trace["settings"]["scene"] or DEFAULT_SCENE
        print_table(f"Plan: {result.task} ({result.domain}), each step run in {scene}",
                    ["#", "step", "simulator", "refused before it"], execution_rows(result))
    else:
        print_table(f"Plan: {result.task} ({result.domain})", ["#", "step"], list(enumerate(result.steps, 1)))
    for note in result.trace["notes"]:
        err_console.print(f"Note: {note}")


def execution_rows(result) -> list[list]:
    """Each step with its script line, and the candidates the simulator refused before it (and why)."""
    rows: list[list] = []
    for number, record in enumerate(result.trace["execution"], 1):
        refused = "\n".join(f"{r['step']}: {r['status']}, {r['reason']}" for r in record["refused"])
        if record["step"] is None:  # the plan ended because the simulator refused every candidate
            rows.append(["", "(none)", "every candidate refused", refused])
        else:
            rows.append([number, record["step"], record["line"] or record["status"], refused])
    return rows


def explain_plan(result) -> None:
    trace = result.trace
    console.print(f"[bold]Entities:[/bold] {', '.join(trace['entities'])}")
    mapped = [f"{entity} -> {concept}" for entity, concept in trace["concepts"].items() if concept]
    console.print(f"[bold]Concepts:[/bold] {', '.join(mapped) or 'none found'}")
    print_table(
        f"Subgraph: {len(trace['edges'])} of {trace['subgraph_edges']} edges kept",
        ["head", "relation", "tail", "hop", "stored", "cosine", "adapted"],
        [
            [
                e["head"],
                e["relation"],
                e["tail"],
                e["hop"],
                f"{e['weight']:.2f}",
                "" if e["cosine"] is None else f"{e['cosine']:.2f}",
                f"{e['adapted']:.2f}",
            ]
            for e in trace["edges"]
        ],
    )
    if trace["skipped_relations"]:
        console.print(f"Edges with no operator: {trace['skipped_relations']}")
    console.print("[bold]P_G:[/bold] " + ("; ".join(trace["procedural_prompt"]) or "(empty)"))
    console.print("[bold]P^_G:[/bold] " + ("; ".join(trace["admissible_prompt"]) or "(empty)"))
    console.print("[bold]Exemplars:[/bold] " + ("; ".join(trace["exemplars"]) or "the domain's hand-written one"))
    print_table(
        f"Steps (stopped: {trace['stop_reason']})",
        ["#", "generated", "admissible step", "score", "shortlist (score: parts)"],
        [
            [i, s["generated"] or "", s["step"] or "", "" if s["score"] is None else f"{s['score']:.2f}",
             "\n".join(candidate_line(c) for c in s["candidates"][:EXPLAINED])]
            for i, s in enumerate(trace["steps"], 1)
        ],
    )
    if trace.get("consensus"):
        consensus = trace["consensus"]
        agreed = ", ".join(f"{name} {score:.2f}" for name, score in zip(consensus["candidates"],
                                                                        consensus["agreement"], strict=True))
        voters = ", ".join(consensus["voters"]) or "none"
        console.print(f"[bold]Consensus[/bold] (mean ROUGE-1 with the others and the voters: {voters}): {agreed}; "
                      "the plan is "
                      + ("the model's" if consensus["chosen"] == "model" else f"{consensus['chosen']}'s program"))
    console.print("Timings: " + ", ".join(f"{name} {seconds:.2f}s" for name, seconds in result.timings.items()))


EXPLAINED = 5  # candidates shown per step (the trace keeps more)


def candidate_line(candidate: dict) -> str:
    """"find remote_control -1.58 (program: logprob -0.58, repeat -1.00)": a candidate and why it scored so."""
    parts = [f"{key} {value:.2f}" for key, value in candidate.items()
             if isinstance(value, float) and key not in ("score",) and value]
    source = candidate.get("source", "")
    why = f"{source}: {', '.join(parts)}" if source and parts else source or ", ".join(parts)
    return f"{candidate['step']} {candidate['score']:.2f} ({why})"
