import json
import os
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"  # small fixtures that travel with the repository
# The full shared data sets sit beside a checkout on the project's machines (and in CI); a bare clone has none.
# Tests that need them are marked ``shared_data`` and take the ``shared`` fixture, which skips where absent.
SHARED = Path(os.environ.get("PLAN_KG_SHARED_DATA", ROOT.parent / "shared" / "data"))

# Tests see the built-in plugins alone unless a test installs one on purpose; files go to a scratch home.
os.environ["PLAN_KG_PLUGINS"] = ""
os.environ["PLAN_KG_SERVER"] = ""  # and plan in their own process, whatever plan-kg serve runs beside them
os.environ.setdefault("HF_HUB_OFFLINE", "1")
# Converted models and embedding caches are shared by the whole session (and by CI runs, where set).
if "PLAN_KG_CACHE" not in os.environ:
    os.environ["PLAN_KG_CACHE"] = tempfile.mkdtemp(prefix="plan-kg-cache-")


# Fixtures that load a real model: a test that takes one, directly or through another fixture, is slow.
REAL_MODEL_FIXTURES = {"translator", "admissible", "planner", "backend", "served_model"}


def pytest_collection_modifyitems(config, items):
    skip = pytest.mark.skip(reason=f"needs the shared data sets: {SHARED} is absent")
    for item in items:
        if REAL_MODEL_FIXTURES & set(item.fixturenames):
            item.add_marker(pytest.mark.slow)
        if "bolt" in item.fixturenames:
            item.add_marker(pytest.mark.bolt)
        if "shared_data" in item.keywords and not SHARED.is_dir():
            item.add_marker(skip)


@pytest.fixture
def shared(request) -> Path:
    """The shared data folder; a test taking it must be marked ``shared_data`` (checked, so none is missed)."""
    if request.node.get_closest_marker("shared_data") is None:
        pytest.fail("a test that reads the shared data sets must be marked @pytest.mark.shared_data")
    return SHARED


@pytest.fixture(autouse=True)
def plan_kg_home(tmp_path, monkeypatch):
    home = tmp_path / "home"
    monkeypatch.setenv("PLAN_KG_HOME", str(home))
    return home


@pytest.fixture
def cli(capsys):
    """Run ``plan-kg ARGS`` in this process; returns (exit code, stdout, stderr)."""
    from plan_kg.cli import main

    def run(*args):
        code = main([str(arg) for arg in args])
        captured = capsys.readouterr()
        return code, captured.out, captured.err

    return run


def run_plan_kg(*args, env=None, timeout=300):
    """Run the installed ``plan-kg`` in a child process, as a user would."""
    return subprocess.run(
        [sys.executable, "-m", "plan_kg", *map(str, args)],
        capture_output=True,
        text=True,
        env={**os.environ, **(env or {})},
        timeout=timeout,
    )


def free_port() -> int:
    """A TCP port free on 127.0.0.1 right now, for a server a test starts."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


# Helpers the test modules share (imported from here, never from one another).

PROMPT = "Task: Watch TV\nStep 1: Walk to living room\nStep 2:"
TEXT = [
    "Task: Watch TV\nStep 1: Walk to living room\nStep 2: Switch on television\nStep 3: Sit on sofa\n",
    "Task: Wash dishes\nStep 1: Walk to kitchen\nStep 2: Grab plate\nStep 3: Put plate in sink\n",
] * 4


def train_tokenizer(special_tokens):
    # Byte-level BPE learnt from two plans: every string encodes, and nothing is downloaded.
    from tokenizers import Tokenizer, decoders, pre_tokenizers, trainers
    from tokenizers import models as token_models

    tokenizer = Tokenizer(token_models.BPE())
    tokenizer.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
    tokenizer.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(
        vocab_size=300, special_tokens=special_tokens, initial_alphabet=pre_tokenizers.ByteLevel.alphabet()
    )
    tokenizer.train_from_iterator(TEXT, trainer)
    return tokenizer


def build_tiny_gpt2(path, positions=256):
    """A randomly initialised two-layer GPT-2 with its own tokenizer (and a chat template), saved to ``path``;
    ``positions`` tokens of context."""
    import torch
    from transformers import GPT2Config, GPT2LMHeadModel, PreTrainedTokenizerFast

    torch.manual_seed(0)
    tokenizer = PreTrainedTokenizerFast(
        tokenizer_object=train_tokenizer(["<|endoftext|>"]), eos_token="<|endoftext|>", bos_token="<|endoftext|>"
    )
    tokenizer.chat_template = "{% for m in messages %}{{ m['role'] }}: {{ m['content'] }}\n{% endfor %}assistant:"
    config = GPT2Config(vocab_size=len(tokenizer), n_positions=positions, n_embd=32, n_layer=2, n_head=2)
    config.bos_token_id = config.eos_token_id = tokenizer.eos_token_id
    GPT2LMHeadModel(config).save_pretrained(path)
    tokenizer.save_pretrained(path)
    return str(path)


def build_tiny_bart(path):
    import torch
    from tokenizers import processors
    from transformers import BartConfig, BartForConditionalGeneration, PreTrainedTokenizerFast

    torch.manual_seed(0)
    raw = train_tokenizer(["<s>", "<pad>", "</s>", "<unk>", "<mask>"])
    raw.post_processor = processors.TemplateProcessing(single="<s> $A </s>", special_tokens=[("<s>", 0), ("</s>", 2)])
    tokenizer = PreTrainedTokenizerFast(
        tokenizer_object=raw, bos_token="<s>", eos_token="</s>", pad_token="<pad>", unk_token="<unk>"
    )
    tokenizer.add_special_tokens({"mask_token": "<mask>"})
    config = BartConfig(
        vocab_size=len(tokenizer),
        d_model=32,
        encoder_layers=1,
        decoder_layers=1,
        encoder_attention_heads=2,
        decoder_attention_heads=2,
        encoder_ffn_dim=64,
        decoder_ffn_dim=64,
        max_position_embeddings=256,
        bos_token_id=0,
        pad_token_id=1,
        eos_token_id=2,
        decoder_start_token_id=2,
        forced_eos_token_id=2,
    )
    BartForConditionalGeneration(config).save_pretrained(path)
    tokenizer.save_pretrained(path)
    return str(path)


def write_layout(folder, tasks, programs=None, steps=("walk to kitchen", "open fridge")):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "tasks.json").write_text(json.dumps(tasks), encoding="utf-8")
    if programs is not None:
        (folder / "programs.json").write_text(json.dumps(programs), encoding="utf-8")
    (folder / "actions.json").write_text(json.dumps(list(steps)), encoding="utf-8")
    return folder


def start_serve(*args, env=None, log=None, timeout=900):
    """``plan-kg serve --port 0 ARGS`` in a child process, as a user starts it; returns (process, its URL) once
    it prints that it is ready. Its stderr goes to ``log`` (a path). Stop it with ``stop_serve``."""
    import queue
    import re
    import threading

    with open(log or os.devnull, "w") as stderr:  # the child keeps its own copy
        process = subprocess.Popen([sys.executable, "-m", "plan_kg", "serve", "--port", "0", *map(str, args)],
                                   stdout=subprocess.PIPE, stderr=stderr, text=True, env={**os.environ, **(env or {})})
    lines: queue.Queue = queue.Queue()

    def read() -> None:
        for line in process.stdout:
            lines.put(line)
        lines.put(None)

    threading.Thread(target=read, daemon=True).start()
    try:
        while True:
            line = lines.get(timeout=timeout)
            if line is None:
                tail = Path(log).read_text(encoding="utf-8")[-3000:] if log else ""
                raise AssertionError(f"plan-kg serve exited ({process.wait()}) before it was ready: {tail}")
            found = re.search(r"plan-kg serve: (http://\S+)", line)
            if found:
                return process, found.group(1)
    except BaseException:
        stop_serve(process)
        raise


def stop_serve(process, sig=None) -> int:
    """Stop a server that ``start_serve`` started, by its PID: SIGTERM (or ``sig``), SIGKILL if it will not go."""
    import signal

    if process.poll() is None:
        process.send_signal(sig or signal.SIGTERM)
        try:
            return process.wait(60)
        except subprocess.TimeoutExpired:
            process.kill()
    return process.wait()
