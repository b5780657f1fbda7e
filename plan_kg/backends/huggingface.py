"""Hugging Face causal language models: GPT-2 (the paper's), Gemma 3 270M, SmolLM2 and any AutoModelForCausalLM.

A plan step is a short line generated after a prompt that grew by one line since the previous step, so the
backend keeps the key/value cache of the last prompt and only runs the new tokens, stops each sample at the
first stop string, and draws the n samples of a step as one batch. The decoding loop is written out here
(rather than ``model.generate``) because that is what lets the prompt's cache outlive a call.

``score`` gives the log-probability of each of several continuations after a prompt: the continuations run
as one batch on the prompt's cache, and the output layer is applied only where a token is predicted. Gemma's
output layer has 262k rows (more multiply-adds than the rest of the model), so given a ``vocabulary`` it
computes only those rows and renormalizes over them: the model's distribution restricted to the words of a
domain's steps.
"""

import copy
import inspect
import logging
from collections.abc import Sequence
from typing import Any

from plan_kg.backends import cut_at_stop, stop_index
from plan_kg.generation import Candidate, GenerationOptions
from plan_kg.loading import load_pretrained, set_threads

log = logging.getLogger("plan_kg")

DEFAULT_MODEL = "gemma-3-270m"


class CausalLM:
    """``generate`` for a causal LM; ``reuse_cache=False`` re-reads the whole prompt every call (for measuring)."""

    name = "hf"
    default_model = DEFAULT_MODEL

    def __init__(self, model: str | None = None, threads: int | None = None, device: str = "cpu",
                 reuse_cache=True):
        from transformers import AutoModelForCausalLM

        set_threads(threads)
        self.model_name = model or DEFAULT_MODEL
        self.tokenizer, self.model = load_pretrained(AutoModelForCausalLM, self.model_name, device,
                                                     plain_tokenizer=True)
        self.device = device
        self.reuse_cache = reuse_cache
        self._cache_arg = cache_argument(self.model)
        config = self.model.config
        self.context: int = getattr(config, "max_position_embeddings", None) or getattr(config, "n_positions", 1024)  # type: ignore[assignment]  # noqa: E501
        eos = self.model.generation_config.eos_token_id
        eos = eos if isinstance(eos, list) else [eos]
        self.eos = {token for token in [*eos, self.tokenizer.eos_token_id] if token is not None}
        self._body = self.model.base_model  # the layers without the output layer, whose output we choose
        self._head = self.model.get_output_embeddings()
        self._softcap = getattr(config, "final_logit_softcapping", None)
        self._vocabularies: dict[tuple[str, ...], object] = {}
        # The previous prompt: its token ids, its key/value cache and the last hidden state, which the
        # next token's logits come from.
        self._ids: list[int] = []
        self._cache: Any = None
        self._hidden: Any = None

    def generate(self, prompts: Sequence[str], options: GenerationOptions) -> list[list[Candidate]]:
        return [self._generate_one(prompt, options) for prompt in prompts]

    def _encode(self, prompt: str, max_new_tokens: int) -> list[int]:
        ids = self.tokenizer(prompt, add_special_tokens=True)["input_ids"]
        room = self.context - max_new_tokens
        if len(ids) > room:
            # Keep the end of the prompt: it holds the task and the steps so far that the next step follows.
            log.debug("prompt of %d tokens cut to the last %d", len(ids), room)
            ids = ids[len(ids) - room :]
        if not ids:
            ids = [self.tokenizer.bos_token_id or next(iter(self.eos))]
        return ids

    def _prefill(self, ids: list[int]):
        """Run the prompt through the model, starting from the cache of the previous prompt where it fits."""
        import torch

        if self.reuse_cache and ids == self._ids:
            return
        keep = 0
        if self.reuse_cache and self._cache is not None:
            limit = min(len(ids) - 1, len(self._ids))  # at least one new token, for the next logits
            while keep < limit and ids[keep] == self._ids[keep]:
                keep += 1
        cache = self._cache if keep else None
        if cache is not None and keep < len(self._ids):
            try:
                cache.crop(keep - len(self._ids))  # a negative count removes that many tokens
            except (RuntimeError, ValueError):  # a sliding-window layer that has already dropped them
                keep, cache = 0, None
        self._ids, self._cache = [], None  # until the forward pass succeeds
        with torch.inference_mode():
            new = torch.tensor([ids[keep:]], device=self.device)
            out = self._body(input_ids=new, use_cache=True, **{self._cache_arg: cache})
        self._ids, self._cache, self._hidden = ids, returned_cache(out), out.last_hidden_state[0, -1]

    def _logits(self, hidden, rows=None):
        """The output layer on ``hidden`` (..., d), for all words or only the word ids ``rows``."""
        import torch

        with torch.inference_mode():
            weight = self._head.weight if rows is None else self._head.weight[rows]
            logits = hidden @ weight.T
            if self._head.bias is not None:
                logits = logits + (self._head.bias if rows is None else self._head.bias[rows])
            if self._softcap:
                logits = torch.tanh(logits / self._softcap) * self._softcap
            return logits.float()

    def vocabulary(self, texts: Sequence[str]):
        """The sorted word ids of the words of ``texts`` (each alone, with and without a leading space, as written
        and capitalised), computed once per text set: what a domain's steps are written in."""
        import torch

        key = tuple(texts)
        if key not in self._vocabularies:
            words = {word for text in key for word in text.split()}
            forms = [form for word in words for cased in {word, word.capitalize()} for form in (cased, " " + cased)]
            rows = self.tokenizer(forms, add_special_tokens=False)["input_ids"] if forms else []
            ids = {token for row in rows for token in row} | self.eos  # score() adds the continuations' own
            self._vocabularies[key] = torch.tensor(sorted(ids), device=self.device)
        return self._vocabularies[key]

    def score(self, prompt: str, continuations: Sequence[str], vocabulary=None, first_only=False) -> list[list[float]]:
        """The log-probability of every token of each continuation after ``prompt``.

        ``vocabulary`` (from ``vocabulary(texts)``) restricts each next-word distribution to those words (and
        the continuations' own); without it the whole output layer is computed at each predicted position.
        ``first_only`` scores each continuation's first token alone, from the prompt's own pass (the prompt's
        cache is kept, so scoring some of them in full afterwards costs only their tokens).
        """
        import torch

        rows = [self.tokenizer(text, add_special_tokens=False)["input_ids"] or [next(iter(self.eos))]
                for text in continuations]
        if not rows:
            return []
        if first_only:
            rows = [row[:1] for row in rows]
        self._prefill(self._encode(prompt, max(len(row) for row in rows)))
        words = None  # the output rows computed: the vocabulary and every continuation's own words, sorted
        if vocabulary is not None:
            words = torch.unique(torch.cat([vocabulary, torch.tensor([t for row in rows for t in row])]))
        scores: list[list[float]] = [[] for _ in rows]
        for group in length_groups([len(row) for row in rows]):
            for i, logprobs in zip(group, self._score_batch([rows[i] for i in group], words), strict=True):
                scores[i] = logprobs
        return scores

    def _score_batch(self, rows: list[list[int]], words) -> list[list[float]]:
        import torch

        width = max(len(row) for row in rows)
        pad = self.tokenizer.pad_token_id if self.tokenizer.pad_token_id is not None else rows[0][0]
        # Padded on the right: a causal model's real tokens never see the padding, so no mask is needed.
        batch = torch.tensor([row + [pad] * (width - len(row)) for row in rows], device=self.device)
        hidden = self._hidden.expand(len(rows), 1, -1)
        if width > 1:
            with torch.inference_mode():
                out = self._body(input_ids=batch[:, :-1], use_cache=True,
                                 **{self._cache_arg: self._batch_cache(len(rows))})
            hidden = torch.cat([hidden, out.last_hidden_state], dim=1)  # hidden[:, i] predicts batch[:, i]
        with torch.inference_mode():
            if words is None:
                logprobs = torch.log_softmax(self._logits(hidden), dim=-1).gather(2, batch[:, :, None])[:, :, 0]
            else:
                logprobs = torch.log_softmax(self._logits(hidden, words), dim=-1)
                logprobs = logprobs.gather(2, torch.searchsorted(words, batch)[:, :, None])[:, :, 0]
        return [logprobs[i, : len(row)].tolist() for i, row in enumerate(rows)]

    def _batch_cache(self, rows: int):
        """The prompt's cache for a batch of ``rows``, leaving the prompt's own as it is for the next step.

        Each layer's keys and values are broadcast views: the first forward pass concatenates onto them,
        which copies them once, instead of a deep copy and then a repeat."""
        layers = getattr(self._cache, "layers", None)
        if layers is None:  # a cache class without per-layer tensors
            cache = copy.deepcopy(self._cache)
            cache.batch_repeat_interleave(rows)
            return cache
        cache = copy.copy(self._cache)
        cache.layers = [copy.copy(layer) for layer in layers]
        for layer in cache.layers:
            if getattr(layer, "keys", None) is not None and layer.keys.numel():
                layer.keys = layer.keys.expand(rows, *layer.keys.shape[1:])
                layer.values = layer.values.expand(rows, *layer.values.shape[1:])
        return cache

    def _generate_one(self, prompt: str, options: GenerationOptions) -> list[Candidate]:
        import torch

        n = max(1, options.n)
        self._prefill(self._encode(prompt, options.max_new_tokens))
        cache = copy.deepcopy(self._cache)  # the prompt's own cache stays as it is for the next step
        if n > 1:
            cache.batch_repeat_interleave(n)
        logits = self._logits(self._hidden).expand(n, -1)
        generator = torch.Generator(self.device).manual_seed(options.seed) if options.seed is not None else None
        tokens: list[list[int]] = [[] for _ in range(n)]
        token_logprobs: list[list[float]] = [[] for _ in range(n)]
        starts: list[list[int]] = [[] for _ in range(n)]  # length of the text before each token
        texts = [""] * n
        alive = list(range(n))  # the samples still generating, in the cache's batch order
        for _ in range(options.max_new_tokens):
            next_tokens = choose(logits, options, generator)
            logprobs = torch.log_softmax(logits, dim=-1).gather(1, next_tokens[:, None])[:, 0]
            still = []
            for row, sample in enumerate(alive):
                token = int(next_tokens[row])
                token_logprobs[sample].append(float(logprobs[row]))
                starts[sample].append(len(texts[sample]))
                if token in self.eos:  # scored (an empty step still gets a log-probability), never shown
                    continue
                tokens[sample].append(token)
                texts[sample] = self.tokenizer.decode(tokens[sample], skip_special_tokens=True)
                if stop_index(texts[sample], options.stop) < 0:
                    still.append(row)
            if not still:
                break
            if len(still) < len(alive):
                cache.batch_select_indices(torch.tensor(still, device=self.device))
                next_tokens = next_tokens[still]
            alive = [alive[row] for row in still]
            with torch.inference_mode():
                out = self._body(input_ids=next_tokens[:, None], use_cache=True, **{self._cache_arg: cache})
                cache, logits = returned_cache(out), self._logits(out.last_hidden_state[:, -1])
        return [cut_at_stop(texts[i], starts[i], token_logprobs[i], options.stop) for i in range(n)]


def length_groups(lengths: list[int], overhead: int = 8) -> list[list[int]]:
    """Indices of ``lengths`` in one or two batches, split where padding to each batch's longest row costs
    least (``overhead``: a batch's own cost, in tokens)."""
    order = sorted(range(len(lengths)), key=lambda i: lengths[i])
    sizes = [lengths[i] for i in order]
    best, cut = len(sizes) * sizes[-1], len(sizes)
    for at in range(1, len(sizes)):
        cost = at * sizes[at - 1] + (len(sizes) - at) * sizes[-1] + overhead
        if cost < best:
            best, cut = cost, at
    return [order[:cut], order[cut:]] if cut < len(sizes) else [order]


def cache_argument(model) -> str:
    # transformers 5.x names the key/value cache ``cache``; 4.x called it ``past_key_values``.
    return "cache" if "cache" in inspect.signature(model.forward).parameters else "past_key_values"


def returned_cache(output):
    return output["cache"] if "cache" in output else output["past_key_values"]


def choose(logits, options: GenerationOptions, generator):
    """The next token of each row: the most likely one when greedy, else a sample (temperature, top-p)."""
    import torch

    if options.temperature <= 0:
        return logits.argmax(dim=-1)
    probs = torch.softmax(logits / options.temperature, dim=-1)
    if options.top_p < 1.0:
        sorted_probs, order = probs.sort(dim=-1, descending=True)
        # Keep the smallest set of tokens whose probability reaches top_p (always the most likely one).
        drop = sorted_probs.cumsum(dim=-1) - sorted_probs > options.top_p
        sorted_probs[drop] = 0.0
        probs = torch.zeros_like(probs).scatter(-1, order, sorted_probs)
    return torch.multinomial(probs, 1, generator=generator)[:, 0]
