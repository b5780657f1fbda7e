"""``plan-kg evaluate``: run planners over a dataset's tasks, score every plan, write the results.

Into the output folder go ``plans.jsonl`` (one line per planner and task: the plan, its trace, its
metrics or its error), ``metrics.csv`` (per task) and ``summary.md`` (a table like the paper's Table 3),
with ``run.json`` naming the dataset and setting. A rerun into the same folder skips what is finished
and retries what failed; an error on one task is recorded and the run goes on.
"""

import csv
import inspect
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from plan_kg import config, plugins, workers
from plan_kg.datasets import SETTINGS, Example
from plan_kg.errors import PlanKGError
from plan_kg.metrics import NAMES as METRICS
from plan_kg.protocols import Dataset


@dataclass
class Options:
    dataset: str
    out: Path
    data_dir: Path | None = None
    setting: str = "original"
    planners: list[str] = field(default_factory=lambda: ["plan", "llmap", "vanilla"])
    ablations: list[str] = field(default_factory=list)
    metrics: list[str] = field(default_factory=lambda: list(METRICS))
    limit: int | None = None
    skip: int = 0  # tasks left out at the start
    seed: int = 0
    constructed: bool = False  # build the counterfactual tasks with the seed instead of the shipped ones
    backend: str | None = None
    model: str | None = None
    jobs: int = 1  # worker processes planning at once (see plan_kg.workers)
    unseen: float | None = None  # keep pool tasks at least this similar to the task (and copies of it) out
    backend_options: dict = field(default_factory=dict)  # the backend's own (plan_kg.plugins.backend_options)
    settings: dict = field(default_factory=dict)  # the planner's settings (-o), under every plan planner


def planner_names(options: Options) -> list[str]:
    """The planners to run: those asked for, with PLAN first where ablations are asked for, each
    ablation ``a`` as the planner ``plan-a`` right after it."""
    from plan_kg.settings import ABLATIONS

    for name in options.planners:
        plugins.planner(name)  # an unknown name is an error that lists the planners
    bad = [name for name in options.ablations if name not in ABLATIONS]
    if bad:
        raise PlanKGError(f"unknown ablation {bad[0]!r}; choose from: {', '.join(ABLATIONS)}")
    names = list(dict.fromkeys(options.planners))
    if options.ablations and "plan" not in names:
        names.insert(0, "plan")
    at = names.index("plan") + 1 if "plan" in names else 0
    return names[:at] + [f"plan-{a}" for a in dict.fromkeys(options.ablations)] + names[at:]


def select_tasks(dataset: Dataset, setting: str, seed: int, constructed: bool) -> list[Example]:
    from plan_kg.counterfactual import construct

    if setting not in SETTINGS:
        raise PlanKGError(f"unknown setting {setting!r}; choose from: {', '.join(SETTINGS)}")
    shipped = (dataset.data_dir / "counterfactual" / f"{setting}.json").exists()
    if setting != "original" and (constructed or not shipped):
        return construct(dataset.tasks(), setting, seed)
    return dataset.tasks(setting)


class EvaluationContext:
    """What planner plugins share in one evaluation: the PLAN planner (its backend, domain and admissible
    steps serve the baselines too), the translator and the dataset's program pool; each planner is built on
    first use (``register_planners`` in plan_kg.hookspecs)."""

    def __init__(self, dataset: Dataset, options: Options):
        self.dataset = dataset
        self.options = options
        self.built: dict[str, Callable[[Example], dict]] = {}
        self._planner: Any = None
        self._translator: Any = None
        self._pool: Any = None

    def translator(self):
        if self._translator is None:
            self._translator = plugins.translator(config.setting("plan", "translator", None),
                                                  config.setting("plan", "translator_model", None))
        return self._translator

    def pool(self):
        from plan_kg.retrieval import Pool

        if self._pool is None:
            self._pool = Pool(self.dataset.programs(), self.translator(), unseen=self.options.unseen)
        return self._pool

    def domain(self):
        """The dataset's domain (its plugin, or one of its admissible steps alone) with the dataset's steps."""
        from plan_kg.domains import Domain

        name, steps = self.dataset.name, tuple(self.dataset.admissible_steps())
        return plugins.domain(name, steps=steps) if plugins.registered("domains", name) else Domain(name, steps)

    def plan_planner(self):
        """The PLAN planner (a ``plan_kg.Planner``) on the dataset's domain and admissible steps, built once."""
        if self._planner is None:
            self._planner = plugins.get_planner(backend=self.options.backend, model=self.options.model,
                                                domain=self.domain(), seed=self.options.seed,
                                                backend_options=self.options.backend_options, **self.options.settings)
        return self._planner

    def retriever(self, example: Example) -> Callable[..., list[Example]]:
        """The planner's retriever for ``example``: the pool without the task under test (nor those a variant was
        made from), most similar last, as the planner retrieves, for the task or for each part of a composite one."""

        def retrieve(text: str, k: int, by: str, pick: str, about: str, weight: float) -> list[Example]:
            query = replace(example, task=text, sources=example.source_tasks)
            return self.pool().nearest(query, k, by=by, pick=pick, about=about, weight=weight)[::-1]

        return retrieve

    def nearest(self, example: Example) -> Example | None:
        """The most similar other task in the pool: LLMaP's one exemplar."""
        return next(iter(self.pool().nearest(example)), None)

    def exemplar(self, example: Example) -> str | None:
        """PLAN gets the exemplar LLMaP retrieves (the nearest other task's program), so the two differ only
        in what each adds: PLAN its knowledge prompt, LLMaP its sampling and scoring. A 270M base model
        cannot keep the step format with no exemplar at all, as the paper's PLAN does with GPT-3."""
        from plan_kg.datasets import format_program

        nearest = self.nearest(example)
        return format_program(nearest.task, list(nearest.steps)) if nearest else None

    def get(self, name: str) -> Callable[[Example], dict]:
        if name not in self.built:
            self.built[name] = plugins.planner(name)(self)
        return self.built[name]


def plan_result(plan) -> dict:
    return {"steps": plan.steps, "trace": plan.trace, "timings": plan.timings}


def _read_records(path: Path) -> dict[tuple[str, str], dict]:
    records = {}
    if path.exists():
        for line in path.read_text(encoding="utf-8").splitlines():
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line cut short by an interrupted run: that task is run again
            records[(record["planner"], record["id"])] = record  # the latest line wins
    return records


def _check_run(out: Path, meta: dict) -> None:
    path = out / "run.json"
    if path.exists():
        before = json.loads(path.read_text(encoding="utf-8"))
        if any(before.get(key) != value for key, value in meta.items()):
            raise PlanKGError(
                f"{out} holds a run of {before.get('dataset')}/{before.get('setting')} with other options; "
                "give another --out"
            )
    path.write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")


def evaluate(options: Options, progress: Callable[[int, int, str], None] | None = None) -> dict:
    """Run every planner on every task not yet finished in ``options.out``; return the summary."""
    dataset = plugins.dataset(options.dataset, options.data_dir)
    names = planner_names(options)
    # A misspelt option or setting fails before any work.
    if options.backend_options:
        plugins.backend_options(options.backend, options.backend_options)
    if options.settings:
        from plan_kg.settings import Settings

        Settings.resolve(plugins.step_selectors(), **options.settings)
    metrics = {name: plugins.metric(name) for name in options.metrics}
    examples = select_tasks(dataset, options.setting, options.seed, options.constructed)[options.skip : options.limit]
    out = Path(options.out)
    out.mkdir(parents=True, exist_ok=True)
    meta = {"dataset": options.dataset, "data_dir": str(dataset.data_dir), "setting": options.setting,
            "seed": options.seed, "constructed": options.constructed, "backend": options.backend,
            "model": options.model}
    # Only where given, so that a run from before these options existed resumes.
    if options.backend_options:
        meta["backend_options"] = options.backend_options
    if options.settings:
        meta["settings"] = options.settings
    if options.unseen is not None:
        meta["unseen"] = options.unseen
    _check_run(out, meta)
    path = out / "plans.jsonl"
    records = _read_records(path)
    todo = [(name, example) for name in names for example in examples
            if (name, example.id) not in records or records[(name, example.id)].get("error") is not None]
    if todo:
        _check_metrics(metrics, dataset.name)
    with path.open("a", encoding="utf-8") as sink:

        def keep(record: dict) -> None:
            records[(record["planner"], record["id"])] = record
            sink.write(json.dumps(record, ensure_ascii=False) + "\n")
            sink.flush()  # an interrupted run keeps every finished task

        if options.jobs > 1 and len(todo) > 1:
            # Written in the order the tasks finish; a rerun resumes from them all the same.
            finished = []

            def arrived(_index: int, record: dict) -> None:
                keep(record)
                finished.append(record)
                if progress:
                    progress(len(finished), len(todo), f"{record['planner']}: {record['task']}")

            workers.run(options.jobs, _worker_planners, (dataset, options), _worker_task, todo, arrived)
        else:
            planners = EvaluationContext(dataset, options)
            for done, (name, example) in enumerate(todo):
                if progress:
                    progress(done, len(todo), f"{name}: {example.task}")
                keep(_run_one(name, example, planners))
    if progress:
        progress(len(todo), len(todo), "scoring")
    if _score(list(records.values()), metrics, dataset.name):
        _rewrite(path, records)
    return write_results(out, options, names, examples, records, list(metrics))


def _worker_planners(dataset: Dataset, options: Options) -> EvaluationContext:
    """A worker process's planners, built once; one thread each, N workers sharing the machine's cores."""
    from plan_kg.loading import set_threads

    set_threads(1)
    return EvaluationContext(dataset, options)


def _worker_task(planners: EvaluationContext, task: tuple[str, Example]) -> dict:
    return _run_one(*task, planners)


def _check_metrics(metrics: dict, domain: str | None = None) -> None:
    # A missing package or model should stop the run at once, not fail every task.
    for name, metric in metrics.items():
        try:
            call(metric, [["walk to kitchen"]], [["walk to kitchen"]], ["Cook"], domain)
        except Exception as error:
            raise PlanKGError(f"metric {name!r} cannot run: {type(error).__name__}: {error}") from None


def _run_one(name: str, example: Example, planners: EvaluationContext) -> dict:
    record: dict = {"planner": name, "id": example.id, "task": example.task, "reference": example.steps, "steps": None,
              "seconds": None, "error": None, "metrics": {}}
    planner = planners.get(name)  # a planner that cannot be built stops the run (PlanKGError)
    started = time.perf_counter()
    try:
        result = planner(example)
        record.update(steps=result["steps"], trace=result.get("trace", {}))
        if "timings" in result:
            record["timings"] = result["timings"]
    except Exception as error:  # one task's failure is recorded; the run goes on
        record["error"] = f"{type(error).__name__}: {error}"
    record["seconds"] = round(time.perf_counter() - started, 3)
    return record


def _score(records: list[dict], metrics: dict, domain: str | None = None) -> bool:
    """Fill in the metrics each plan lacks, one batched call per metric (BERTScore is much faster so)."""
    changed = False
    for name, metric in metrics.items():
        rows = [r for r in records if r["error"] is None and r["steps"] is not None and name not in r["metrics"]]
        if not rows:
            continue
        try:
            values = call(metric, [r["steps"] for r in rows], [r["reference"] for r in rows], [r["task"] for r in rows],
                          domain)
        except Exception:  # find the plan that breaks it: score one by one, record that one's error
            values = []
            for row in rows:
                try:
                    values.append(call(metric, [row["steps"]], [row["reference"]], [row["task"]], domain)[0])
                except Exception as error:
                    values.append(None)
                    row["error"] = f"metric {name}: {type(error).__name__}: {error}"
        for row, value in zip(rows, values, strict=True):
            if value is not None:
                row["metrics"][name] = value
        changed = True
    return changed


def call(metric, predictions, references, tasks, domain: str | None = None):
    """A metric's scores; one that takes ``tasks`` (the paper-format metrics score "Task: X. ...") gets them, one
    that takes ``domain`` the name of the dataset's domain (``condition_met`` reads rooms and steps in its terms)."""
    parameters = inspect.signature(metric).parameters
    given = {"tasks": tasks, "domain": domain}
    return metric(predictions, references,
                  **{name: value for name, value in given.items() if name in parameters and value is not None})


def _rewrite(path: Path, records: dict) -> None:
    temporary = path.with_suffix(".tmp")
    with temporary.open("w", encoding="utf-8") as sink:
        for record in records.values():
            sink.write(json.dumps(record, ensure_ascii=False) + "\n")
    temporary.replace(path)  # atomic: an interrupted rewrite leaves the old file


def _mean(values: list[float]) -> float | None:
    values = [v for v in values if v is not None and not math.isnan(v)]
    return sum(values) / len(values) if values else None


def summarise(names: list[str], examples: list[Example], records: dict, metric_names: list[str]) -> dict:
    summary = {}
    for name in names:
        rows = [records[(name, e.id)] for e in examples if (name, e.id) in records]
        scored = [r for r in rows if r["error"] is None and r["steps"] is not None]
        entry = {m: _mean([r["metrics"].get(m) for r in scored]) for m in metric_names}
        entry["steps_mean"] = _mean([len(r["steps"]) for r in scored])
        entry["seconds"] = round(sum(r["seconds"] or 0.0 for r in rows), 3)
        entry["tasks"] = len(scored)
        entry["empty"] = sum(not r["steps"] for r in scored)  # wmd leaves these out: no words, no distance
        entry["errors"] = sum(r["error"] is not None for r in rows)
        summary[name] = entry
    return summary


def write_results(out: Path, options: Options, names, examples, records, metric_names) -> dict:
    summary = summarise(names, examples, records, metric_names)
    with (out / "metrics.csv").open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["planner", "id", "task", *metric_names, "steps", "seconds", "error"])
        for name in names:
            for example in examples:
                record = records.get((name, example.id))
                if record is None:
                    continue
                steps = len(record["steps"]) if record["steps"] is not None else ""
                writer.writerow([name, example.id, example.task,
                                 *(_cell(record["metrics"].get(m)) for m in metric_names),
                                 steps, record["seconds"], record["error"] or ""])
    result = {"dataset": options.dataset, "setting": options.setting, "unseen": options.unseen, "tasks": len(examples),
              "summary": summary}
    (out / "summary.md").write_text(summary_markdown(result, metric_names), encoding="utf-8")
    return result


def _cell(value) -> str:
    return "" if value is None else f"{value:.4f}"


LEGEND = {
    "sbleu": "Sentence-BLEU (nltk, smoothing method1)",
    "rouge1_f1": "ROUGE-1 F1 (rouge-score)",
    "bertscore_f1": "BERTScore F1 (bert-score, all-MiniLM-L6-v2 layer 6 unless configured)",
    "wmd": "Word Mover's Distance on GloVe 6B 50d (gensim + POT; lower is better; empty plans left out)",
    "wmd_paper_compat": "cosine of averaged GloVe word vectors: what the paper's WMD column reports",
    "executable": "share of plans that run to the end in VirtualHome's evolving graph (docs/execution.md)",
    "executed_steps": "share of a plan's steps run before its first failure in the simulator",
    "lcs": "longest common subsequence with the reference, in steps, over the longer plan",
    "conversion_failure": "share of plans whose first failure is a step no VirtualHome script line reads",
    "grounding_failure": "share of plans whose first failure names an object the task's environment lacks",
    "precondition_failure": "share of plans whose first failure is a precondition the simulator refuses",
    "sbleu_paper": "S-BLEU as PLAN's code scores it: nltk unsmoothed on \"Task: X. Step 1: A.Step 2: B.\"",
    "rouge1_paper": "ROUGE-1 F of the rouge package on the same paper-format strings",
    "condition_met": "share of plans that satisfy the condition their task names (room first, required step, "
                     "each goal's key step; docs/counterfactual.md); tasks with none left out",
}


def summary_markdown(result: dict, metric_names: list[str]) -> str:
    header = ["planner", *metric_names, "steps_mean", "tasks", "empty", "errors", "seconds", "seconds/task"]
    unseen = f", unseen {result['unseen']}" if result["unseen"] is not None else ""  # the pool's setting too
    lines = [f"# {result['dataset']}, {result['setting']}{unseen}: {result['tasks']} tasks", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, entry in result["summary"].items():
        per_task = entry["seconds"] / max(entry["tasks"] + entry["errors"], 1)
        cells = [name, *(_cell(entry[m]) for m in metric_names), _cell(entry["steps_mean"]), str(entry["tasks"]),
                 str(entry["empty"]), str(entry["errors"]), f"{entry['seconds']:.1f}", f"{per_task:.2f}"]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", *(f"- `{m}`: {LEGEND.get(m, 'a plugin metric')}" for m in metric_names), ""]
    return "\n".join(lines)
