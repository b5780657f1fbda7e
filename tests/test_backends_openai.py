"""The "openai" backend against a real OpenAI-compatible server (``transformers serve`` in a child process on
127.0.0.1, serving a tiny GPT-2 from a local directory), and against small local servers that answer 500 or
never answer, for the retries and the timeouts."""

import http.server
import json
import os
import shutil
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import pytest
from conftest import PROMPT, build_tiny_gpt2, free_port, run_plan_kg

from plan_kg import plugins
from plan_kg.backends.openai_api import OpenAICompatible, is_chat_model
from plan_kg.errors import PlanKGError
from plan_kg.generation import Candidate, GenerationOptions

pytestmark = pytest.mark.slow  # a real OpenAI-compatible server (transformers serve) in a child process

SECRET = "sk-test-never-shown-0123456789"


@pytest.fixture(scope="session")
def served_model(tmp_path_factory):
    pytest.importorskip("fastapi", reason="transformers[serving] is not installed")
    # Context enough for a whole plan's prompt: its tokenizer has a few hundred tokens, about one a character.
    model = build_tiny_gpt2(tmp_path_factory.mktemp("served-gpt2"), positions=4096)
    port = free_port()
    serve = [str(Path(sys.executable).with_name("transformers")), "serve", model]
    serve += ["--host", "127.0.0.1", "--port", str(port), "--device", "cpu", "--log-level", "warning"]
    if shutil.which("timeout"):
        serve = ["timeout", "900", *serve]  # the server goes away by itself even if this session is killed
    log = tmp_path_factory.mktemp("serve") / "serve.log"
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "TRANSFORMERS_OFFLINE": "1"}
    with open(log, "wb") as output:
        server = subprocess.Popen(serve, stdout=output, stderr=subprocess.STDOUT, env=env)
    base_url = f"http://127.0.0.1:{port}/v1"
    try:
        deadline = time.monotonic() + 180
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=2):
                    break
            except OSError:
                if server.poll() is not None or time.monotonic() > deadline:
                    pytest.fail(f"transformers serve did not start:\n{log.read_text(errors='replace')[-3000:]}")
                time.sleep(0.5)
        yield model, base_url
    finally:
        server.terminate()
        try:
            server.wait(timeout=20)
        except subprocess.TimeoutExpired:
            server.kill()


def test_completions_match_the_local_backend(served_model):
    model, base_url = served_model
    remote = plugins.backend("openai", model=model, base_url=base_url, chat=False)
    local = plugins.backend("hf", model=model)
    options = GenerationOptions(n=1, max_new_tokens=8, temperature=0, stop=())
    [[answer]] = remote.generate([PROMPT], options)
    [[expected]] = local.generate([PROMPT], options)
    assert answer.text == expected.text  # the same weights greedily decoded by the server and by us
    assert answer.logprob is None  # transformers serve gives no log-probabilities
    # The server answers one choice whatever n says: the backend asks again until it has n.
    [three] = remote.generate([PROMPT], GenerationOptions(n=3, max_new_tokens=4, temperature=1.0, seed=1, stop=()))
    assert len(three) == 3


def test_chat_completions(served_model):
    model, base_url = served_model
    remote = OpenAICompatible(model=model, base_url=base_url, chat=True)
    [[answer], [other]] = remote.generate([PROMPT, "Task: Wash dishes\nStep 1:"], GenerationOptions(max_new_tokens=6))
    assert isinstance(answer.text, str) and "\n" not in answer.text and "\n" not in other.text


def test_plan_command_reaches_the_server_through_backend_options(served_model):
    model, base_url = served_model
    result = run_plan_kg("plan", "Watch TV", "--backend", "openai", "--model", model, "-o", "base_url", base_url,
                         "-o", "retries", "0", "--json")
    assert result.returncode == 0, result.stderr
    plan = json.loads(result.stdout)
    robothow = set(plugins.domain("robothow").steps)
    assert plan["trace"]["steps"] and all(step in robothow for step in plan["steps"])
    # Every line the server wrote is in the trace: the model was asked, through the URL given by -o.
    assert all(isinstance(s["generated"], str) for s in plan["trace"]["steps"])
    assert plan["trace"]["settings"]["selector"] == "generate"  # the API gives no scores of given steps
    assert any("cannot score steps" in note for note in plan["trace"]["notes"])


def test_unknown_backend_option_lists_the_valid_ones():
    result = run_plan_kg("plan", "Watch TV", "--backend", "openai", "-o", "threads", "2")
    assert result.returncode == 1
    assert result.stderr.splitlines()[-1] == ("Error: backend 'openai' has no option 'threads'; its options: "
                                              "base_url, api_key, chat, timeout, retries, backoff, logprobs")


def test_backend_options_from_config_toml(tmp_path, monkeypatch):
    monkeypatch.setenv("PLAN_KG_HOME", str(tmp_path))
    (tmp_path / "config.toml").write_text('[backends.openai]\nbase_url = "http://127.0.0.1:9/v1"\nretries = 0\n')
    options = plugins.backend_options("openai", {"timeout": "2.5"})
    assert (options["base_url"], options["retries"], options["timeout"]) == ("http://127.0.0.1:9/v1", 0, 2.5)
    (tmp_path / "config.toml").write_text("[backends.hf]\nthread = 2\n")
    with pytest.raises(PlanKGError, match="backend 'hf' has no option 'thread'; its options: threads, device"):
        plugins.backend_options("hf")


def test_wrong_model_is_one_clear_error(served_model):
    _, base_url = served_model
    remote = OpenAICompatible(model="no-such-model", base_url=base_url, retries=3)
    started = time.monotonic()
    with pytest.raises(PlanKGError, match=r"answered 400: .*no-such-model") as error:
        remote.generate([PROMPT], GenerationOptions(max_new_tokens=4))
    assert "\n" not in str(error.value)
    assert time.monotonic() - started < 10  # a 4xx is not retried


class Counting(http.server.ThreadingHTTPServer):
    daemon_threads = True
    hits = 0


@pytest.fixture
def local_server():
    """Start a small HTTP server on 127.0.0.1 in a thread with the given handler; stopped after the test."""
    started = []

    def start(handler):
        server = Counting(("127.0.0.1", 0), handler)
        threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True).start()
        started.append(server)
        return server, f"http://127.0.0.1:{server.server_address[1]}/v1"

    yield start
    for server in started:
        server.shutdown()
        server.server_close()


def answering(code, body, headers=()):
    class Handler(http.server.BaseHTTPRequestHandler):
        def do_POST(self):
            self.server.hits += 1
            self.rfile.read(int(self.headers.get("Content-Length", 0)))
            payload = json.dumps(body(self) if callable(body) else body).encode()
            self.send_response(code)
            for name, value in headers:
                self.send_header(name, value)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(payload)))
            self.end_headers()
            self.wfile.write(payload)

        def log_message(self, *args):
            pass

    return Handler


@pytest.mark.parametrize("code", [500, 503, 429])
def test_retries_with_backoff_then_one_error(local_server, code):
    server, base_url = local_server(answering(code, {"error": {"message": "overloaded"}}, [("Retry-After", "0.1")]))
    remote = OpenAICompatible(model="m", base_url=base_url, retries=2, backoff=0.05, timeout=5)
    started = time.monotonic()
    with pytest.raises(PlanKGError, match=rf"failed 3 times; last: HTTP {code}: overloaded"):
        remote.generate([PROMPT], GenerationOptions())
    assert server.hits == 3
    assert 0.2 <= time.monotonic() - started < 5  # two waits of Retry-After's 0.1 s


def test_server_that_never_answers_times_out(local_server):
    release = threading.Event()

    class Silent(http.server.BaseHTTPRequestHandler):
        def do_POST(self):
            self.server.hits += 1
            release.wait(10)  # hold the connection, say nothing; bounded so the thread ends by itself

    server, base_url = local_server(Silent)
    remote = OpenAICompatible(model="m", base_url=base_url, retries=1, backoff=0.05, timeout=0.5)
    started = time.monotonic()
    try:
        with pytest.raises(PlanKGError, match="failed 2 times; last: no answer within the timeout"):
            remote.generate([PROMPT], GenerationOptions())
    finally:
        release.set()
    assert server.hits == 2
    assert time.monotonic() - started < 5


def test_the_key_is_sent_but_never_shown(local_server, monkeypatch):
    def echo_key(handler):  # a server that quotes the Authorization header back in its error
        return {"error": {"message": f"model not found (you sent {handler.headers.get('Authorization')})"}}

    server, base_url = local_server(answering(404, echo_key))
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    remote = plugins.backend("openai", model="m", base_url=base_url)
    assert SECRET not in repr(remote)
    with pytest.raises(PlanKGError) as error:
        remote.generate([PROMPT], GenerationOptions())
    assert "answered 404: model not found (you sent Bearer ***)" in str(error.value)
    assert SECRET not in str(error.value) and server.hits == 1

    refused, refused_url = local_server(answering(401, echo_key))
    with pytest.raises(PlanKGError, match="refused the API key") as error:
        OpenAICompatible(model="m", base_url=refused_url).generate([PROMPT], GenerationOptions())
    assert SECRET not in str(error.value)


def test_missing_key_is_one_error_line(monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    monkeypatch.delenv("OPENAI_BASE_URL", raising=False)
    with pytest.raises(PlanKGError, match="^OPENAI_API_KEY is not set") as error:
        OpenAICompatible()
    assert "\n" not in str(error.value)


def test_server_refusing_logprobs_is_asked_again_without(local_server):
    class Picky(http.server.BaseHTTPRequestHandler):
        def do_POST(self):
            self.server.hits += 1
            body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
            refused = "logprobs" in body
            choice = {"text": " Walk to kitchen\n"}
            answer = {"detail": "logprobs is not supported"} if refused else {"choices": [choice]}
            payload = json.dumps(answer).encode()
            self.send_response(400 if refused else 200)
            self.send_header("Content-Length", str(len(payload)))
            self.end_headers()
            self.wfile.write(payload)

        def log_message(self, *args):
            pass

    server, base_url = local_server(Picky)
    remote = OpenAICompatible(model="m", base_url=base_url)
    assert remote.generate([PROMPT], GenerationOptions()) == [[Candidate(" Walk to kitchen", None)]]
    assert remote.logprobs is False and server.hits == 2
    remote.generate([PROMPT], GenerationOptions())
    assert server.hits == 3  # remembered: no second refusal


def test_log_probabilities_in_the_openai_formats():
    # The documented shapes of a completions choice (logprobs=1) and a chat choice (logprobs=true).
    completion = {
        "text": " Walk to kitchen\nStep",
        "logprobs": {"tokens": [" Walk", " to", " kitchen", "\n", "Step"], "token_logprobs": [-1, -2, -3, -9, -9]},
    }
    legacy = OpenAICompatible(model="gpt-3.5-turbo-instruct", api_key="x")
    assert legacy.chat is False
    assert legacy._candidate(completion, ("\n",)) == Candidate(" Walk to kitchen", -2.0)
    chat = OpenAICompatible(model="gpt-4o-mini", api_key="x")
    assert chat.chat is True
    message = {
        "message": {"role": "assistant", "content": "Walk to kitchen"},
        "logprobs": {"content": [{"token": "Walk", "logprob": -0.5}, {"token": " to", "logprob": -1.5}]},
    }
    assert chat._candidate(message, ("\n",)) == Candidate("Walk to kitchen", -1.0)


def test_chat_or_completions_by_model_name():
    assert [is_chat_model(m) for m in ["gpt-4o", "gpt-3.5-turbo", "o3-mini", "openai/gpt-5"]] == [True] * 4
    assert [is_chat_model(m) for m in ["gpt-3.5-turbo-instruct", "davinci-002", "/models/tiny", "llama"]] == [False] * 4
