"""Reading ConceptNet: the official 5.7 assertions dump and triples TSV files, streamed row by row.

Two formats, told apart by the first non-empty line:

- the dump, ``conceptnet-assertions-5.7.0.csv[.gz]``: ``edge URI<TAB>/r/Rel<TAB>/c/lang/start[/pos/...]<TAB>
  /c/lang/end<TAB>{json with "weight", ...}``;
- triples, ``Relation<TAB>head<TAB>tail[<TAB>weight]`` (e.g. ConceptNet-100K), weight 1.0 where absent.

Gzip is recognised by its magic bytes, whatever the file is called. A row that cannot be read is counted as
malformed and skipped; input that cannot be read at all (missing, not UTF-8, a truncated gzip, not ConceptNet)
raises PlanKGError so the import that reads it rolls back.
"""

import gzip
import json
import math
import re
import shutil
import time
import urllib.error
import urllib.parse
import urllib.request
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from plan_kg.errors import PlanKGError

# Relations about words rather than things, dropped by default (DESIGN's list, plus the other lexical ones).
LINGUISTIC_RELATIONS = frozenset(
    {
        "DistinctFrom",
        "DerivedFrom",
        "SymbolOf",
        "EtymologicallyRelatedTo",
        "EtymologicallyDerivedFrom",
        "ExternalURL",
        "FormOf",
        "Antonym",
        "HasContext",
    }
)
MALFORMED_LINES_KEPT = 10
BLOCK_BYTES = 1 << 20
WEIGHTS_CACHED = 4096  # weight spellings remembered; ConceptNet repeats a few ("1.0", "2.0") millions of times
_UNSEEN = object()
_RELATION_NAME = re.compile(r"^(/r/)?[A-Za-z][A-Za-z_/]*$")


def keep_relation(relation: str, relations: frozenset[str] | None) -> bool:
    """The default filter: a chosen set when given ("*" in it: every relation), else everything but the
    linguistic relations."""
    if relations is not None:
        return relation in relations or "*" in relations
    return relation not in LINGUISTIC_RELATIONS and not relation.startswith("dbpedia/")


@dataclass
class ReadCounts:
    rows_read: int = 0
    language: int = 0
    relation: int = 0
    malformed: int = 0
    malformed_lines: list[int] = field(default_factory=list)

    def bad(self, line_number: int) -> None:
        self.malformed += 1
        if len(self.malformed_lines) < MALFORMED_LINES_KEPT:
            self.malformed_lines.append(line_number)


class ConceptNetReader:
    """Iterate over a ConceptNet file as ``(head, relation, tail, weight)`` tuples, counting what it skips.

    Texts come out as the file spells them (``living_room``); stores normalize them. Tuples, not Edge objects:
    a dataclass per row would cost about a third of an import's time.
    """

    def __init__(self, path: str | Path, lang: str | None = "en", relations=None):
        self.path = Path(path)
        self.lang = None if lang in (None, "", "all", "*") else lang
        self.relations = None if relations is None else frozenset(relations)
        self.counts = ReadCounts()
        self._raw: BinaryIO | None = None
        self._kept: dict = {}  # relation as spelt -> the filter's answer; a dict lookup is cheaper per row
        self._weights: dict[str, float | None] = {}
        self._line = 0
        if not self.path.is_file():
            raise PlanKGError(f"no such file: {self.path}")
        self.size = self.path.stat().st_size

    def position(self) -> int:
        """Bytes of the file (compressed, for gzip) read so far, for a progress bar."""
        try:
            return self._raw.tell() if self._raw else 0
        except (ValueError, OSError):  # closed
            return self.size

    def __iter__(self) -> Iterator[tuple[str, str, str, float]]:
        with open(self.path, "rb") as raw:
            self._raw = raw
            stream = gzip.GzipFile(fileobj=raw) if raw.read(2) == b"\x1f\x8b" else raw
            raw.seek(0)
            parse = None
            self._line = 0
            try:
                for first, lines in self._blocks(stream):
                    if parse is None:
                        blank = 0
                        while blank < len(lines) and not lines[blank].strip():
                            self.counts.bad(first + blank)
                            blank += 1
                        if blank == len(lines):
                            continue
                        parse = self._parser(lines[blank])
                        first, lines = first + blank, lines[blank:]
                    yield from parse(lines, first)
            except (EOFError, gzip.BadGzipFile, zlib.error) as error:
                raise PlanKGError(f"{self.path}: truncated or corrupt gzip after line {self._line} ({error})") from None
            if parse is None:
                raise PlanKGError(f"{self.path}: the file is empty")

    def _blocks(self, stream) -> Iterator[tuple[int, list[str]]]:
        """``(number of the first line, lines)`` a block at a time, line ends stripped: one decode and one
        split per megabyte cost far less than one per line (the reader's hot loop)."""
        while block := stream.read(BLOCK_BYTES):
            if not block.endswith(b"\n"):
                block += stream.readline()  # "\n" never occurs inside a UTF-8 sequence: a safe place to cut
            try:
                text = block.decode("utf-8")
            except UnicodeDecodeError:
                for number, line in enumerate(block.split(b"\n"), self._line + 1):
                    try:
                        line.decode("utf-8")
                    except UnicodeDecodeError:
                        raise PlanKGError(f"{self.path}: line {number} is not UTF-8 text") from None
                raise  # not reached: some line failed above
            lines = text.split("\n")
            if text.endswith("\n"):
                lines.pop()
            if "\r" in text:
                lines = [line.rstrip("\r") for line in lines]
            first = self._line + 1
            self._line += len(lines)
            self.counts.rows_read += len(lines)
            yield first, lines

    def _parser(self, first: str):
        """The block parser for the file whose first non-blank line is ``first``."""
        columns = first.split("\t")
        if len(columns) == 5 and columns[1].startswith("/r/"):
            return self._assertions
        if len(columns) in (3, 4) and _RELATION_NAME.match(columns[0]):
            return self._triples
        raise PlanKGError(
            f"{self.path} is not a ConceptNet file: expected the 5.7 assertions dump "
            "(5 tab-separated columns) or Relation<TAB>head<TAB>tail triples"
        )

    def _assertions(self, lines: list[str], first: int):
        assertion = self._assertion
        for number, text in enumerate(lines, first):
            row = assertion(text, number)
            if row is not None:
                yield row

    def _assertion(self, text: str, number: int):
        columns = text.split("\t")
        if len(columns) != 5:
            return self.counts.bad(number)
        _, relation, start, end, info = columns
        start_parts = start.split("/", 4)
        if not relation.startswith("/r/") or not _is_concept(start_parts):
            return self.counts.bad(number)
        end_parts = end.split("/", 4)
        if not _is_concept(end_parts):
            if "://" in end:  # ExternalURL rows link out of ConceptNet: not an edge between concepts
                self.counts.relation += 1
                return None
            return self.counts.bad(number)
        if self.lang is not None and (start_parts[2] != self.lang or end_parts[2] != self.lang):
            self.counts.language += 1
            return None
        relation = relation[3:]
        keep = self._kept.get(relation)
        if keep is None:
            keep = self._kept[relation] = keep_relation(relation, self.relations)
        if not keep:
            self.counts.relation += 1
            return None
        # JSON last: most rows of the full dump are dropped by language before it is worth parsing.
        try:
            weight = json.loads(info).get("weight", 1.0)
        except (ValueError, AttributeError):
            return self.counts.bad(number)
        if isinstance(weight, bool) or not isinstance(weight, int | float) or not math.isfinite(weight):
            return self.counts.bad(number)
        return start_parts[3], relation, end_parts[3], float(weight)

    def _triples(self, lines: list[str], first: int):
        # One loop with everything in locals: this runs once per row of a triples file.
        counts = self.counts
        bad = counts.bad
        kept = self._kept
        weights = self._weights
        for number, text in enumerate(lines, first):
            columns = text.split("\t")
            if len(columns) == 4:
                relation, head, tail, spelt = columns
                weight = weights.get(spelt, _UNSEEN)
                if weight is _UNSEEN:
                    weight = _weight(spelt)
                    if len(weights) < WEIGHTS_CACHED:
                        weights[spelt] = weight
                if weight is None:
                    bad(number)
                    continue
            elif len(columns) == 3:
                relation, head, tail = columns
                weight = 1.0
            else:
                bad(number)
                continue
            if not head.strip() or not tail.strip():
                bad(number)
                continue
            keep = kept.get(relation)
            if keep is None:
                name = relation.removeprefix("/r/")
                keep = kept[relation] = (
                    (name, keep_relation(name, self.relations)) if _RELATION_NAME.match(name) else ()
                )
            if not keep:
                bad(number)
            elif keep[1]:
                yield head, keep[0], tail, weight
            else:
                counts.relation += 1


def _weight(text: str) -> float | None:
    """A triple's weight column as a finite float, or None."""
    try:
        weight = float(text)
    except ValueError:
        return None
    return weight if math.isfinite(weight) else None


def _is_concept(parts: list[str]) -> bool:
    """Whether a URI split on "/" is ``/c/<lang>/<text>[/...]`` with some text."""
    return len(parts) >= 4 and not parts[0] and parts[1] == "c" and bool(parts[2]) and bool(parts[3].strip("_ "))


def import_file(store, path, lang="en", relations=None, batch_size=10000, progress=None) -> dict:
    """Import a ConceptNet file into ``store``; the summary that ``plan-kg import conceptnet --json`` prints.

    ``progress(bytes_read, bytes_total)`` is called after every batch (it may raise to abort: the store
    rolls the whole import back).
    """
    reader = ConceptNetReader(path, lang=lang, relations=relations)
    started = time.perf_counter()
    report = None if progress is None else (lambda _edges: progress(reader.position(), reader.size))
    counts = store.import_edges(reader, batch_size=batch_size, progress=report)
    seconds = time.perf_counter() - started
    read = reader.counts
    if read.rows_read and counts.received == 0 and read.malformed == read.rows_read:
        # Nothing at all could be read: the rows were imported into nothing, so this is an error, not a skip.
        raise PlanKGError(f"{path}: no row could be read as ConceptNet (first bad lines: {read.malformed_lines})")
    return {
        "rows_read": read.rows_read,
        "edges_imported": counts.imported,
        "skipped": {
            "language": read.language,
            "relation": read.relation,
            "malformed": read.malformed,
            "duplicate": counts.duplicates,
        },
        "malformed_lines": read.malformed_lines,
        "seconds": round(seconds, 3),
        # Rows read per second is the import's speed on the full dump, where most rows are rightly skipped;
        # edges per second counts the rows that reached the store (repeats included).
        "rows_per_second": round(read.rows_read / seconds) if seconds > 0 else 0,
        "edges_per_second": round(counts.received / seconds) if seconds > 0 else 0,
    }


def download(url: str, directory: Path, progress: Callable[[int, int | None], None] | None = None) -> Path:
    """Download ``url`` into ``directory``, resuming a partial download left by an earlier, interrupted one."""
    name = Path(urllib.parse.urlparse(url).path).name or "download"
    target = directory / name
    if target.exists():
        return target
    directory.mkdir(parents=True, exist_ok=True)
    partial = target.with_name(name + ".part")
    have = partial.stat().st_size if partial.exists() else 0
    request = urllib.request.Request(url, headers={"Range": f"bytes={have}-"} if have else {})
    try:
        response = urllib.request.urlopen(request, timeout=60)
    except urllib.error.HTTPError as error:
        if error.code == 416 and have:  # the partial file already holds everything
            partial.rename(target)
            return target
        raise PlanKGError(f"cannot download {url}: HTTP {error.code} {error.reason}") from None
    except (urllib.error.URLError, OSError) as error:
        raise PlanKGError(f"cannot download {url}: {getattr(error, 'reason', error)}") from None
    with response:
        if response.status != 206:  # the server ignored the range: start again
            have = 0
        length = response.headers.get("Content-Length")
        total = have + int(length) if length else None
        try:
            with open(partial, "ab" if have else "wb") as out:
                done = have
                while chunk := response.read(1 << 20):
                    out.write(chunk)
                    done += len(chunk)
                    if progress:
                        progress(done, total)
        except OSError as error:
            raise PlanKGError(f"download of {url} failed after {done} bytes (run again to resume): {error}") from None
    if total is not None and partial.stat().st_size < total:
        raise PlanKGError(f"download of {url} ended early (run again to resume)")
    shutil.move(partial, target)
    return target
