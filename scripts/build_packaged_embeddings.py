"""Build plan_kg/data/embeddings/: the packaged RobotHow actions, and the texts of its exemplar pool's programs
(the consensus's voters are retrieved by them), embedded by the packaged all-MiniLM-L6-v2.

The file is named as the embedding cache names it (``embeddings_name``: the model and the steps hashed) and
stored as float16: half the size, the same nearest steps, scores within 1e-4 of float32. Rebuild it whenever
plan_kg/data/robothow-actions.json, plan_kg/data/robothow-programs.json.gz or the default translator changes
(a test fails until then).
Run from the repository root: python scripts/build_packaged_embeddings.py (minutes: it embeds every action).
"""

import os

import numpy as np
import torch

from plan_kg import plugins
from plan_kg.retrieval import Pool
from plan_kg.translate import PACKAGED_EMBEDDINGS, embed_steps, embeddings_name

torch.set_num_threads(os.cpu_count() or 1)  # every core: this runs once, on purpose
domain = plugins.domain("robothow")
translator = plugins.translator()
steps = list(dict.fromkeys(domain.steps))  # as AdmissibleSteps keeps them
programs = Pool(list(domain.programs), translator).texts("program")
PACKAGED_EMBEDDINGS.mkdir(exist_ok=True)
for old in PACKAGED_EMBEDDINGS.glob("*.npy"):
    old.unlink()
for texts in (steps, programs):
    vectors = embed_steps(texts, translator)
    target = PACKAGED_EMBEDDINGS / embeddings_name(texts, translator.model_id)
    np.save(target, vectors.astype(np.float16))
    print(f"wrote {vectors.shape[0]} x {vectors.shape[1]} to {target}")
