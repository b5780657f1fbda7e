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
os.environ.setdefault("HF_HUB_OFFLINE", "1")
# Converted models and embedding caches are shared by the whole session (and by CI runs, where set).
if "PLAN_KG_CACHE" not in os.environ:
    os.environ["PLAN_KG_CACHE"] = tempfile.mkdtemp(prefix="plan-kg-cache-")


def pytest_collection_modifyitems(config, items):
    if SHARED.is_dir():
        return
    skip = pytest.mark.skip(reason=f"needs the shared data sets: {SHARED} is absent")
    for item in items:
        if "shared_data" in item.keywords:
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
