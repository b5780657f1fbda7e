"""Build plan_kg/data/robothow-programs.json.gz, the RobotHow exemplar pool that plan-kg ships.

Source: ../shared/data/robothow/programs.json, the human programs of the Language-Planner release (MIT
licence, Huang et al. 2022, "Language Models as Zero-Shot Planners"), themselves VirtualHome programs (MIT).
Exact duplicates are dropped (2,205 programs, 471 distinct); each program stays in the release's text format,
"Task: X\\nStep 1: ...". Run from the repository root: python scripts/build_robothow_pool.py
"""

import gzip
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SOURCE = ROOT.parent / "shared" / "data" / "robothow" / "programs.json"
TARGET = ROOT / "plan_kg" / "data" / "robothow-programs.json.gz"

programs = list(dict.fromkeys(p.strip() for p in json.loads(SOURCE.read_text(encoding="utf-8")) if p.strip()))
# mtime=0: the same source gives the same bytes, so a rebuild shows no change in git.
with gzip.GzipFile(TARGET, "wb", mtime=0) as sink:
    sink.write((json.dumps(programs, ensure_ascii=False, indent=0) + "\n").encode("utf-8"))
print(f"wrote {len(programs)} programs to {TARGET.relative_to(ROOT)}")
