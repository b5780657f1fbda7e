"""BART (the paper's second generation model) and any AutoModelForSeq2SeqLM, by mask infilling.

The encoder reads the prompt followed by the mask token; the decoder is handed the prompt itself as its
first tokens, so what it writes next is the text it would put in place of the mask: the next step. Forcing
the prefix, rather than letting BART rewrite the whole prompt and cutting the prompt off its output again,
keeps the continuation exact even when BART would have paraphrased the prompt.
"""

import logging
from collections.abc import Sequence

from plan_kg.backends import cut_at_stop
from plan_kg.generation import Candidate, GenerationOptions
from plan_kg.loading import load_pretrained, set_threads

log = logging.getLogger("plan_kg")

DEFAULT_MODEL = "facebook/bart-large"


class Seq2SeqLM:
    name = "bart"
    default_model = DEFAULT_MODEL

    def __init__(self, model: str | None = None, threads: int | None = None, device: str = "cpu"):
        from transformers import AutoModelForSeq2SeqLM

        set_threads(threads)
        self.model_name = model or DEFAULT_MODEL
        self.tokenizer, self.model = load_pretrained(AutoModelForSeq2SeqLM, self.model_name, device)
        self.device = device
        self.context = getattr(self.model.config, "max_position_embeddings", 1024)

    def generate(self, prompts: Sequence[str], options: GenerationOptions) -> list[list[Candidate]]:
        return [self._generate_one(prompt, options) for prompt in prompts]

    def _generate_one(self, prompt: str, options: GenerationOptions) -> list[Candidate]:
        import torch

        tokenizer, config = self.tokenizer, self.model.config
        mask = tokenizer.mask_token or ""
        room = self.context - options.max_new_tokens - 2
        encoder_ids = tokenizer(prompt + mask)["input_ids"]
        # The decoder starts as in training: the start token, then the prompt's tokens without the final </s>.
        prefix = tokenizer(prompt)["input_ids"]
        if prefix and prefix[-1] == tokenizer.eos_token_id:
            prefix = prefix[:-1]
        if len(encoder_ids) > room or len(prefix) > room:
            log.debug("prompt of %d tokens cut to the last %d", len(encoder_ids), room)
            # Keep the first (start) token and the end of the prompt, which the next step follows.
            encoder_ids = encoder_ids[:1] + encoder_ids[len(encoder_ids) - room + 1 :]
            prefix = prefix[:1] + prefix[max(1, len(prefix) - room + 1) :]
        decoder_ids = [config.decoder_start_token_id, *prefix]
        n = max(1, options.n)
        sample = options.temperature > 0
        if options.seed is not None:
            torch.manual_seed(options.seed)  # generate() draws from torch's global generator
        with torch.inference_mode():
            out = self.model.generate(
                input_ids=torch.tensor([encoder_ids], device=self.device),
                decoder_input_ids=torch.tensor([decoder_ids], device=self.device),
                max_new_tokens=options.max_new_tokens,
                do_sample=sample,
                # bart-large's own settings are for summarising (beams, no repeated trigram, a minimum length):
                # a plan step repeats the prompt's phrases and may be two words long.
                num_beams=1,
                no_repeat_ngram_size=0,
                min_length=0,
                repetition_penalty=1.0,
                num_return_sequences=n,
                forced_eos_token_id=None,  # a </s> forced at max_new_tokens would take the place of a step's last token
                output_logits=True,
                return_dict_in_generate=True,
                **({"temperature": options.temperature, "top_p": options.top_p, "top_k": 0} if sample else {}),
                **({"stop_strings": list(options.stop), "tokenizer": tokenizer} if options.stop else {}),
            )
        new = out.sequences[:, len(decoder_ids) :]
        # The model's own probability of each chosen token, before temperature or top-p reshaped it.
        logprobs = torch.stack(out.logits, dim=1).float().log_softmax(-1).gather(2, new[:, :, None])[:, :, 0]
        stopping = {tokenizer.eos_token_id, tokenizer.pad_token_id}
        candidates = []
        for row in range(n):
            tokens, starts, scores, text = [], [], [], ""
            for token, logprob in zip(new[row].tolist(), logprobs[row].tolist(), strict=True):
                starts.append(len(text))
                scores.append(logprob)
                if token in stopping:
                    break
                tokens.append(token)
                text = tokenizer.decode(tokens, skip_special_tokens=True)
            candidates.append(cut_at_stop(text, starts, scores, options.stop))
        return candidates
