"""Loading Hugging Face models quietly, on a set number of threads: shared by the hf and bart backends and
the sentence-transformers translator.

Nothing here imports torch or transformers at import time.
"""

import contextlib


def set_threads(threads: int | None) -> None:
    import torch

    # One thread is fastest on a small machine that also runs other work (see benchmarks/backends.py).
    if threads:
        torch.set_num_threads(int(threads))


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
