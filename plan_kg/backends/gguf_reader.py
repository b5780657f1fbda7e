"""A GGUF reader for transformers' GGUF loading: the fields of ``gguf.GGUFReader``, arrays read in bulk.

``GGUFReader`` walks an array element by element through its generic field parser, and transformers then
parses each element again; Gemma 3's vocabulary is three arrays of 262,144 entries, and transformers opens the
file three times to convert it (tokenizer, config, weights): over a minute of the first run here. This
subclass gives every array the same parts and indices (``fields[key].parts[i]`` for ``i in .data``), with
values in a form that is cheap to parse.
"""

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
from gguf import GGUFReader, GGUFValueType


class FastGGUFReader(GGUFReader):
    def _get_field_parts(self, orig_offs: int, raw_type: int):
        if raw_type != GGUFValueType.ARRAY:
            return super()._get_field_parts(orig_offs, raw_type)
        raw_itype = self._get(orig_offs, np.uint32)
        alen = self._get(orig_offs + raw_itype.nbytes, np.uint64)
        offs = orig_offs + raw_itype.nbytes + alen.nbytes
        item_type, count = GGUFValueType(int(raw_itype[0])), int(alen[0])
        parts: list = [raw_itype, alen]
        types = [GGUFValueType.ARRAY] + ([item_type] if count else [])
        # An item's value part is a 1-tuple of a Python number or the string's bytes, where the walk gives a
        # numpy view: transformers reads them as ``int(part[0])``, ``float(part[0])`` and ``bytes(list(part))``,
        # which give the same values from either, a hundred times faster from these.
        scalar = self.gguf_scalar_to_np.get(item_type)
        if scalar is not None:
            values = self._get(offs, scalar, count)
            parts += [(value,) for value in values.tolist()]
            return offs + values.nbytes - orig_offs, parts, list(range(2, 2 + count)), types
        if item_type == GGUFValueType.STRING:
            data = memoryview(self.data)
            length_type = np.dtype(np.uint64).newbyteorder(self.byte_order)
            for _ in range(count):
                length = np.frombuffer(data[offs : offs + 8], dtype=length_type)
                start = offs + 8
                offs = start + int(length[0])
                parts += [length, bytes(data[start:offs])]
            return offs - orig_offs, parts, list(range(3, 2 + 2 * count, 2)), types
        return super()._get_field_parts(orig_offs, raw_type)  # nested arrays: rare, and small


@contextmanager
def fast_gguf_reading() -> Iterator[None]:
    """transformers imports ``gguf.GGUFReader`` when it opens a file: hand it this reader meanwhile."""
    import gguf

    original = gguf.GGUFReader
    gguf.GGUFReader = FastGGUFReader
    try:
        yield
    finally:
        gguf.GGUFReader = original
