"""The bulk GGUF reader gives transformers the same metadata as gguf's own reader, on a file gguf writes."""

import numpy as np
from gguf import GGUFReader, GGUFWriter
from transformers.integrations.ggml import _gguf_parse_value

from plan_kg.backends.gguf_reader import FastGGUFReader, fast_gguf_reading


def parsed(reader):
    # What transformers' load_gguf_checkpoint reads of every field.
    return {key: [_gguf_parse_value(f.parts[i], f.types) for i in f.data] for key, f in reader.fields.items()}


def test_fields_parse_to_the_same_values(tmp_path):
    path = tmp_path / "tiny.gguf"
    writer = GGUFWriter(str(path), "llama")
    writer.add_uint32("llama.context_length", 64)
    writer.add_float32("llama.rope.freq_base", 10000.5)
    writer.add_string("tokenizer.ggml.model", "gpt2")
    writer.add_array("tokenizer.ggml.tokens", ["<s>", "hello", "wörld", "", "📺 tv"])
    writer.add_array("tokenizer.ggml.scores", [0.0, -1.5, 2.25, -3.0, 0.125])
    writer.add_array("tokenizer.ggml.token_type", [3, 1, 1, 1, 1])
    writer.add_array("tokenizer.ggml.merges", [])
    writer.add_tensor("token_embd.weight", np.arange(12, dtype=np.float32).reshape(3, 4))
    writer.write_header_to_file()
    writer.write_kv_data_to_file()
    writer.write_tensors_to_file()
    writer.close()

    slow, fast = GGUFReader(str(path)), FastGGUFReader(str(path))
    assert [(f.name, f.offset, f.types, f.data) for f in fast.fields.values()] == [
        (f.name, f.offset, f.types, f.data) for f in slow.fields.values()
    ]
    expected = parsed(slow)
    assert expected["tokenizer.ggml.tokens"] == ["<s>", "hello", "wörld", "", "📺 tv"]
    assert parsed(fast) == expected
    assert [np.array_equal(a.data, b.data) for a, b in zip(fast.tensors, slow.tensors, strict=True)] == [True]


def test_the_fast_reader_is_lent_to_transformers_only_meanwhile():
    import gguf

    with fast_gguf_reading():
        assert gguf.GGUFReader is FastGGUFReader
    assert gguf.GGUFReader is GGUFReader
