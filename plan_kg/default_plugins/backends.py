"""The built-in generation backends: "hf" (causal LMs), "bart" (seq2seq mask infilling), "openai" (HTTP API).

Each factory checks its options against its options class (an unknown key is one ``Error:`` line listing the
valid ones) and returns one shared instance per (model, options) in a process, so a model loads once.
"""

from dataclasses import dataclass

from plan_kg.backends import one_per_process
from plan_kg.backends.options import BackendOptions
from plan_kg.hookspecs import hookimpl
from plan_kg.options import option


@dataclass(frozen=True)
class HFOptions(BackendOptions):
    threads: int | None = option(None, "CPU threads for torch (default: one for each core that other work leaves "
                                 "idle; one in each evaluation and server worker).")
    device: str = option("cpu", "The torch device.")
    reuse_cache: bool = option(True, "Keep the prompt's key/value cache from one step to the next.", experiment=True)


@dataclass(frozen=True)
class BartOptions(BackendOptions):
    threads: int | None = option(None, "CPU threads for torch (default: as the hf backend's).")
    device: str = option("cpu", "The torch device.")


@dataclass(frozen=True)
class OpenAIOptions(BackendOptions):
    base_url: str | None = option(None, "The API's base URL (default: OPENAI_BASE_URL, else OpenAI's own).")
    api_key: str | None = option(None, "The API key (default: OPENAI_API_KEY).")
    chat: bool | None = option(None, "Use the chat endpoint (default: by the model's name).")
    timeout: float = option(60.0, "Seconds per request.")
    retries: int = option(3, "Retries of a failed request.")
    backoff: float = option(1.0, "Seconds before the first retry, doubled each time.")
    logprobs: bool = option(True, "Ask for token log-probabilities.")


def hf(model: str | None = None, **options):
    """A causal LM: a name, a path, a .gguf file or an alias (default gemma-3-270m)."""
    from plan_kg.backends.huggingface import CausalLM

    return one_per_process(CausalLM, model, HFOptions.parse("hf", options).to_dict())


def bart(model: str | None = None, **options):
    """A seq2seq LM by mask infilling (default facebook/bart-large)."""
    from plan_kg.backends.bart import Seq2SeqLM

    return one_per_process(Seq2SeqLM, model, BartOptions.parse("bart", options).to_dict())


def openai(model: str | None = None, **options):
    """An OpenAI-compatible API (default gpt-3.5-turbo-instruct)."""
    from plan_kg.backends.openai_api import OpenAICompatible

    return one_per_process(OpenAICompatible, model, OpenAIOptions.parse("openai", options).to_dict())


# What plan_kg.plugins.backend_options checks a backend's options with, before any model loads.
hf.options = HFOptions  # type: ignore[attr-defined]
bart.options = BartOptions  # type: ignore[attr-defined]
openai.options = OpenAIOptions  # type: ignore[attr-defined]


@hookimpl
def register_backends(register):
    register("hf", hf)
    register("bart", bart)
    register("openai", openai)
