"""Loading Hugging Face models and tokenizers quietly, on a set number of threads: shared by the hf and bart
backends and the sentence-transformers translator.

Nothing here imports torch or transformers at import time.
"""

import contextlib
import os
import time
from pathlib import Path

from plan_kg.backends.models import resolve
from plan_kg.errors import PlanKGError

_chosen = False  # whether this process's torch threads were set: a worker's one thread outlives the default


def set_threads(threads: int | None) -> None:
    """Torch's threads for this process: ``threads`` where given; otherwise, where neither a caller (an evaluation
    or server worker: one each) nor ``OMP_NUM_THREADS`` chose, one for each core that other work leaves idle. On
    the 2-core machine two threads plan 1.3 to 1.5 times as fast as one when it is quiet, and 2.2 to 2.4 times as
    slowly when another process keeps a core busy (``benchmarks/threads.py``, docs/results.md)."""
    import torch

    global _chosen
    if threads:
        torch.set_num_threads(int(threads))
    elif not _chosen and "OMP_NUM_THREADS" not in os.environ:
        torch.set_num_threads(idle_cores())
    _chosen = True


def idle_cores(seconds: float = 0.1) -> int:
    """The cores this process may use that other work left idle over the next ``seconds``, at least one: the
    machine's idle and waiting time from /proc/stat, and this process's own (its other threads: the domain's steps
    load while the model does); time a virtual machine's host took ("steal") counts as busy. One where there is no
    /proc/stat. A load average would lag: a plan run just before would count as busy."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    try:
        idle, total, count = cpu_times()
        time.sleep(seconds)
        later_idle, later_total, _ = cpu_times()
    except (OSError, ValueError, IndexError):
        return 1
    share = (later_idle - idle) / max(1, later_total - total)
    return max(1, min(cores, round(share * count)))


def cpu_times() -> tuple[int, int, int]:
    """In clock ticks: the time the machine was idle, waiting or running this process; its total time; and its
    number of CPUs."""
    lines = Path("/proc/stat").read_text().splitlines()
    ticks = [int(field) for field in lines[0].split()[1:]]  # user nice system idle iowait irq softirq steal ...
    count = sum(1 for line in lines if line.startswith("cpu") and line[3:4].isdigit())
    # This process's fields follow its command's name, which may hold spaces; utime and stime are the 12th and 13th.
    own = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
    return ticks[3] + ticks[4] + int(own[11]) + int(own[12]), sum(ticks[:8]), count


@contextlib.contextmanager
def quiet_loading():
    """No "Loading weights" progress bar on every start: the CLI's stderr is for notes and errors."""
    from transformers.utils import logging as hf_logging

    shown = hf_logging.is_progress_bar_enabled()
    hf_logging.disable_progress_bar()
    try:
        yield
    finally:
        if shown:
            hf_logging.enable_progress_bar()


def load_pretrained(auto_class, model: str, device: str, plain_tokenizer: bool = False):
    """The tokenizer and the float32 model of ``model`` (an alias, a .gguf file, a path or a cached name).
    ``plain_tokenizer``: a PlainTokenizer where the model folder allows one (see there)."""
    import torch
    from transformers import AutoTokenizer

    path = resolve(model)
    try:
        with quiet_loading():
            tokenizer = (PlainTokenizer.read(Path(path)) if plain_tokenizer else None) or \
                AutoTokenizer.from_pretrained(path)
            loaded = auto_class.from_pretrained(path, dtype=torch.float32).to(device).eval()
    except (OSError, ValueError) as error:
        raise PlanKGError(
            f"cannot load model {model!r}: not a model directory, a packaged alias or a model in the local "
            f"Hugging Face cache ({type(error).__name__}: {error})"
        ) from None
    return tokenizer, loaded


class PlainTokenizer:
    """A model folder's tokenizer.json run by the tokenizers library alone, for the calls the causal backend
    makes: the same ids and texts as transformers' tokenizer of that folder (a test compares them), read in a
    fraction of the time, since transformers re-reads and rebuilds Gemma's 262k-token vocabulary in Python
    on every load. Only for a folder whose tokenizer_config.json says nothing beyond the special tokens
    (``read`` gives None otherwise, and transformers' tokenizer is used)."""

    SETTINGS = {"backend", "tokenizer_class", "bos_token", "eos_token", "pad_token", "unk_token", "mask_token",
                "model_max_length", "is_local", "local_files_only", "added_tokens_decoder"}

    def __init__(self, tokenizer, settings: dict):
        self._tokenizer = tokenizer

        def token_id(key: str):
            token = settings.get(key)
            token = token.get("content") if isinstance(token, dict) else token
            return None if token is None else tokenizer.token_to_id(token)

        self.bos_token_id, self.eos_token_id, self.pad_token_id = map(token_id, ("bos_token", "eos_token", "pad_token"))

    @classmethod
    def read(cls, folder: Path) -> "PlainTokenizer | None":
        import json

        from tokenizers import Tokenizer

        try:
            settings = json.loads((folder / "tokenizer_config.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if not isinstance(settings, dict) or not set(settings) <= cls.SETTINGS:
            return None
        if not (folder / "tokenizer.json").is_file():
            return None
        return cls(Tokenizer.from_file(str(folder / "tokenizer.json")), settings)

    def __call__(self, text, add_special_tokens: bool = True) -> dict:
        if isinstance(text, str):
            return {"input_ids": self._tokenizer.encode(text, add_special_tokens=add_special_tokens).ids}
        encodings = self._tokenizer.encode_batch(list(text), add_special_tokens=add_special_tokens)
        return {"input_ids": [encoding.ids for encoding in encodings]}

    def decode(self, ids, skip_special_tokens: bool = False) -> str:
        return self._tokenizer.decode(list(ids), skip_special_tokens=skip_special_tokens)
