"""Wall time of ``plan-kg plan "Watch TV"``: first runs on a fresh home and warm runs, before and after a change.

    python benchmarks/first_run.py --before ff2bd99 [--after REV] [--first-runs 3] [--warm-runs 3] [--json]

Each variant is a checkout (a revision is checked out into a temporary git worktree; "after" is this
checkout unless ``--after`` names a revision) run as a child process with the same Python. A first run gets
a new ``PLAN_KG_HOME`` and no ``PLAN_KG_CACHE``, so it converts the model and embeds the admissible actions;
warm runs reuse the home of the last first run. The variants take turns, so the load of a shared machine
falls on both alike. Reports the median wall time of each, the CPU time it took (user + system, which a
loaded machine inflates less than the wall time), the planner's own time (``timings.total``) and the ratio of
warm wall time to planning time, with load averages.
"""

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# Checkouts from before the packaged tagger need NLTK's data; later ones ignore it.
NLTK_DATA = ROOT.parent / "shared" / "data" / "nltk_data"


def children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_plan(checkout: Path, home: Path) -> tuple[float, float, float]:
    env = {k: v for k, v in os.environ.items() if k not in ("PLAN_KG_CACHE", "PYTHONPATH")}
    env.update(PLAN_KG_HOME=str(home), PYTHONPATH=str(checkout), NLTK_DATA=str(NLTK_DATA), HF_HUB_OFFLINE="1")
    started, cpu = time.perf_counter(), children_cpu()
    done = subprocess.run(
        [sys.executable, "-m", "plan_kg", "plan", "Watch TV", "--json"],
        cwd=checkout, env=env, capture_output=True, text=True, timeout=1800,
    )
    wall, cpu = time.perf_counter() - started, children_cpu() - cpu
    if done.returncode != 0:
        raise SystemExit(f"{checkout}: plan-kg failed: {done.stderr.strip().splitlines()[-1:]}")
    return wall, cpu, json.loads(done.stdout)["timings"]["total"]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--before", required=True, help="the git revision to compare against")
    parser.add_argument("--after", help="the git revision to measure (default: this checkout as it is)")
    parser.add_argument("--first-runs", type=int, default=3)
    parser.add_argument("--warm-runs", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    scratch = Path(tempfile.mkdtemp(prefix="plan-kg-first-run-"))
    variants = {"before": scratch / "before", "after": scratch / "after" if args.after else ROOT}
    revisions = {"before": args.before, "after": args.after}
    for name, revision in revisions.items():
        if revision:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "-q", "--detach", str(variants[name]), revision],
                           check=True)
    runs: dict[str, dict[str, list[float]]] = {
        name: {"first": [], "first_cpu": [], "warm": [], "warm_cpu": [], "planning": []} for name in variants
    }
    load = [os.getloadavg()[0]]
    try:
        homes = {}
        for turn in range(args.first_runs):
            for name, checkout in variants.items():
                homes[name] = scratch / f"home-{name}-{turn}"
                wall, cpu, _ = run_plan(checkout, homes[name])
                runs[name]["first"].append(wall)
                runs[name]["first_cpu"].append(cpu)
                print(f"{name} first run {turn + 1}: {wall:.1f} s, cpu {cpu:.1f} s (load {os.getloadavg()[0]:.1f})",
                      file=sys.stderr)
        for turn in range(args.warm_runs):
            for name, checkout in variants.items():
                wall, cpu, planning = run_plan(checkout, homes[name])
                runs[name]["warm"].append(wall)
                runs[name]["warm_cpu"].append(cpu)
                runs[name]["planning"].append(planning)
                print(f"{name} warm run {turn + 1}: {wall:.1f} s, cpu {cpu:.1f} s, planning {planning:.1f} s "
                      f"(load {os.getloadavg()[0]:.1f})", file=sys.stderr)
        load.append(os.getloadavg()[0])
    finally:
        for name, revision in revisions.items():
            if revision:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(variants[name])])

    report = {
        name: {
            "first_run_s": statistics.median(r["first"]),
            "first_run_cpu_s": statistics.median(r["first_cpu"]),
            "warm_run_s": statistics.median(r["warm"]),
            "warm_run_cpu_s": statistics.median(r["warm_cpu"]),
            "warm_planning_s": statistics.median(r["planning"]),
            "warm_over_planning": statistics.median(w / p for w, p in zip(r["warm"], r["planning"], strict=True)),
            "runs": r,
        }
        for name, r in runs.items()
    }
    report["load_average_start_end"] = load
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print("| variant | first run: wall (s) | CPU (s) | warm run: wall (s) | CPU (s) | planning (s) | wall / planning |")
    print("|---|---|---|---|---|---|---|")
    for name in variants:
        r = report[name]
        print(f"| {name} | {r['first_run_s']:.1f} | {r['first_run_cpu_s']:.1f} | {r['warm_run_s']:.1f} "
              f"| {r['warm_run_cpu_s']:.1f} | {r['warm_planning_s']:.1f} | {r['warm_over_planning']:.2f} |")
    print(f"medians of {args.first_runs} first and {args.warm_runs} warm runs; load average {load[0]:.1f} at the "
          f"start, {load[1]:.1f} at the end")


if __name__ == "__main__":
    main()
