"""The "GPT-3" backend: any OpenAI-compatible HTTP API (OpenAI, vLLM, llama.cpp's server, ``transformers serve``).

The paper's davinci engines are retired, so the default is a current completions model. Chat models get the
prompt as a user message and are asked for its continuation. Plain ``urllib``: no client library to install.
The API key comes from ``OPENAI_API_KEY`` (or the ``api_key`` option) and never appears in a message or log.
"""

import http.client
import json
import logging
import os
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Sequence

from plan_kg.backends import cut_at_stop
from plan_kg.errors import PlanKGError
from plan_kg.generation import Candidate, GenerationOptions

log = logging.getLogger("plan_kg")

DEFAULT_MODEL = "gpt-3.5-turbo-instruct"
DEFAULT_BASE_URL = "https://api.openai.com/v1"
# Model names that only the chat endpoint serves; anything else goes to /completions unless chat=True.
CHAT_PREFIXES = ("gpt-4", "gpt-5", "chatgpt", "o1", "o3", "o4")
CHAT_INSTRUCTION = "Continue the user's text where it stops. Reply with the continuation only, nothing else."
MAX_WAIT = 60.0  # seconds: the longest pause between attempts, whatever Retry-After says


def is_chat_model(model: str) -> bool:
    name = model.rsplit("/", 1)[-1].lower()
    return "instruct" not in name and (name.startswith(CHAT_PREFIXES) or name == "gpt-3.5-turbo")


class OpenAICompatible:
    name = "openai"
    default_model = DEFAULT_MODEL

    def __init__(
        self,
        model: str | None = None,
        base_url: str | None = None,
        api_key: str | None = None,
        chat: bool | None = None,
        timeout: float = 60.0,
        retries: int = 3,
        backoff: float = 1.0,
        logprobs: bool = True,
    ):
        self.model = model or DEFAULT_MODEL
        self.base_url = (base_url or os.environ.get("OPENAI_BASE_URL") or DEFAULT_BASE_URL).rstrip("/")
        if urllib.parse.urlparse(self.base_url).scheme not in ("http", "https"):
            raise PlanKGError(f"base URL must start with http:// or https://, got {self.base_url!r}")
        self._api_key = api_key or os.environ.get("OPENAI_API_KEY") or None
        # Local servers (vLLM, llama.cpp, transformers serve) take requests without a key; OpenAI does not.
        if self._api_key is None and urllib.parse.urlparse(self.base_url).hostname == "api.openai.com":
            raise PlanKGError("OPENAI_API_KEY is not set: export it, or give a local server's URL: -o base_url URL")
        self.chat = is_chat_model(self.model) if chat is None else bool(chat)
        self.timeout = float(timeout)
        self.retries = int(retries)
        self.backoff = float(backoff)
        self.logprobs = logprobs

    def __repr__(self) -> str:
        return f"OpenAICompatible(model={self.model!r}, base_url={self.base_url!r}, chat={self.chat})"

    def generate(self, prompts: Sequence[str], options: GenerationOptions) -> list[list[Candidate]]:
        return [self._generate_one(prompt, options) for prompt in prompts]

    def _generate_one(self, prompt: str, options: GenerationOptions) -> list[Candidate]:
        n = max(1, options.n)
        candidates: list[Candidate] = []
        # Some servers (transformers serve, llama.cpp) ignore n and answer one choice: ask again for the rest.
        for _ in range(n):
            seed = None if options.seed is None else options.seed + len(candidates)
            answer = self._request(self._body(prompt, options, n - len(candidates), seed))
            choices = sorted(answer.get("choices") or [], key=lambda choice: choice.get("index", 0))
            if not choices:
                raise PlanKGError(f"{self.base_url} answered no choices for model {self.model!r}")
            candidates += [self._candidate(choice, options.stop) for choice in choices]
            if len(candidates) >= n:
                break
        return candidates[:n]

    def _body(self, prompt: str, options: GenerationOptions, n: int, seed: int | None) -> dict:
        body = {
            "model": self.model,
            "max_tokens": options.max_new_tokens,
            "temperature": max(0.0, options.temperature),
            "n": n,
        }
        if options.top_p < 1.0:
            body["top_p"] = options.top_p
        if options.stop:
            body["stop"] = list(options.stop)[:4]  # the API takes at most four; the rest are cut here
        if seed is not None:
            body["seed"] = seed
        if self.chat:
            body["messages"] = [
                {"role": "system", "content": CHAT_INSTRUCTION},
                {"role": "user", "content": prompt},
            ]
            if self.logprobs:
                body["logprobs"] = True
        else:
            body["prompt"] = prompt
            if self.logprobs:
                body["logprobs"] = 1  # an integer here: the chosen token's log-probability (and the top one)
        return body

    def _candidate(self, choice: dict, stops: Sequence[str]) -> Candidate:
        logprobs = choice.get("logprobs") or {}
        if self.chat:
            text = (choice.get("message") or {}).get("content") or ""
            tokens = [(entry.get("token", ""), entry.get("logprob")) for entry in logprobs.get("content") or []]
        else:
            text = choice.get("text") or ""
            tokens = list(zip(logprobs.get("tokens") or [], logprobs.get("token_logprobs") or [], strict=False))
        tokens = [(token, logprob) for token, logprob in tokens if logprob is not None]
        starts, at = [], 0
        for token, _ in tokens:
            starts.append(at)
            at += len(token)
        return cut_at_stop(text, starts, [logprob for _, logprob in tokens], stops)

    def _request(self, body: dict) -> dict:
        try:
            return self._post(body)
        except _Rejected as error:
            # A server that does not do log-probabilities may refuse the field: go on without them.
            if not (self.logprobs and "logprob" in error.detail.lower()):
                raise PlanKGError(str(error)) from None
            log.debug("server refused logprobs; asking without them from now on")
            self.logprobs = False
            body = {key: value for key, value in body.items() if key != "logprobs"}
            try:
                return self._post(body)
            except _Rejected as again:
                raise PlanKGError(str(again)) from None

    def _post(self, body: dict) -> dict:
        url = f"{self.base_url}/{'chat/completions' if self.chat else 'completions'}"
        data = json.dumps(body).encode()
        headers = {"Content-Type": "application/json", "Accept": "application/json", "User-Agent": "plan-kg"}
        if self._api_key:
            headers["Authorization"] = f"Bearer {self._api_key}"
        problem = ""
        for attempt in range(self.retries + 1):
            wait = min(self.backoff * 2**attempt, MAX_WAIT)
            try:
                request = urllib.request.Request(url, data=data, headers=headers, method="POST")
                with urllib.request.urlopen(request, timeout=self.timeout) as response:
                    raw = response.read()
            except urllib.error.HTTPError as error:
                detail = self._detail(error)
                if error.code in (401, 403):
                    raise PlanKGError(f"{url} refused the API key ({error.code}); check OPENAI_API_KEY") from None
                if error.code != 429 and error.code < 500:
                    raise _Rejected(f"{url} answered {error.code}: {detail}", detail) from None
                problem = f"HTTP {error.code}: {detail}"
                wait = min(retry_after(error.headers.get("Retry-After")) or wait, MAX_WAIT)
            except (TimeoutError, urllib.error.URLError, ConnectionError, http.client.HTTPException) as error:
                reason = getattr(error, "reason", error)
                problem = "no answer within the timeout" if isinstance(reason, TimeoutError) else str(reason)
            else:
                try:
                    return json.loads(raw)
                except ValueError:
                    raise PlanKGError(f"{url} answered something that is not JSON") from None
            if attempt < self.retries:
                log.debug("attempt %d at %s failed (%s); retrying in %.1f s", attempt + 1, url, problem, wait)
                time.sleep(wait)
        raise PlanKGError(f"{url} failed {self.retries + 1} times; last: {problem} (timeout {self.timeout:g} s)")

    def _detail(self, error: urllib.error.HTTPError) -> str:
        try:
            raw = error.read().decode("utf-8", "replace")
        except OSError:
            raw = ""
        try:
            parsed = json.loads(raw)
            found = parsed.get("error", parsed.get("detail", raw)) if isinstance(parsed, dict) else raw
            detail = found.get("message", str(found)) if isinstance(found, dict) else str(found)
        except ValueError:
            detail = raw or error.reason
        detail = " ".join(str(detail).split())[:300]
        return detail.replace(self._api_key, "***") if self._api_key else detail


class _Rejected(Exception):
    """A 4xx answer other than 401, 403 and 429: the request itself is wrong; retrying cannot help."""

    def __init__(self, message: str, detail: str):
        super().__init__(message)
        self.detail = detail


def retry_after(value: str | None) -> float | None:
    try:
        return max(0.0, float(value)) if value else None
    except ValueError:  # an HTTP date: rare enough to fall back to the backoff
        return None
