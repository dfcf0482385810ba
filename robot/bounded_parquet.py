"""Read a Parquet file from anywhere (a page's upload, a command line, a sweep's own store)
without letting it decide how much memory it takes.

Parquet compresses twice: a codec (zstd) and encodings (a dictionary, run lengths), so a file
of 100 kB can decode to gigabytes, and the footer's sizes say only what the pages hold before
decoding. :func:`read_table` therefore bounds what the file *becomes*, from the only numbers
the decoder itself obeys, before anything is decoded:

* rows, from the footer;
* every page header of every column it reads (parsed here, Thrift compact protocol): each
  page's uncompressed size (what the codec allocates) and its count of values (what the
  decoder produces, 8 bytes each at most for numbers); the values of a column chunk must add
  up to its rows times its values per row (``leaves``: a list column of k floats a row has k),
  so a page that claims fewer bytes or values than it decodes to cannot pass;
* text columns are read as dictionaries (what the file holds), and their decoded size (every
  row's string) is counted before they are expanded.

A file whose sum passes ``max_bytes`` is refused with one sentence (ValueError), as is a file
whose headers cannot be parsed.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

_MAX_HEADER_BYTES = 16 * 1024 * 1024  # the largest page header Arrow reads (its own limit)
_MAX_DEPTH = 16  # nested structs in a page header (statistics: 2)
# Page types of the Parquet format (parquet.thrift PageType).
_DATA_PAGE, _INDEX_PAGE, _DICTIONARY_PAGE, _DATA_PAGE_V2 = 0, 1, 2, 3


class _Damaged(Exception):
    """A page header that cannot be parsed."""


class _Compact:
    """Just enough of Thrift's compact protocol to read a Parquet page header: every field is
    parsed (skipped if not needed), bounded by the buffer."""

    def __init__(self, buf: bytes) -> None:
        self.buf, self.pos = buf, 0

    def byte(self) -> int:
        if self.pos >= len(self.buf):
            raise IndexError
        b = self.buf[self.pos]
        self.pos += 1
        return b

    def varint(self) -> int:
        out = shift = 0
        while True:
            b = self.byte()
            out |= (b & 0x7F) << shift
            if not b & 0x80:
                return out
            shift += 7
            if shift > 63:
                raise _Damaged("varint too long")

    def zigzag(self) -> int:
        v = self.varint()
        return (v >> 1) ^ -(v & 1)

    def skip(self, n: int) -> None:
        if n < 0 or self.pos + n > len(self.buf):
            raise IndexError
        self.pos += n

    def struct(self, depth: int = 0) -> dict[int, Any]:
        if depth > _MAX_DEPTH:
            raise _Damaged("nested too deep")
        fields: dict[int, Any] = {}
        last = 0
        while True:
            head = self.byte()
            if head == 0:
                return fields
            kind, delta = head & 0x0F, head >> 4
            last = last + delta if delta else self.zigzag()
            if kind in (1, 2):  # a boolean field carries its value in its type
                fields[last] = kind == 1
            else:
                fields[last] = self.value(kind, depth)

    def value(self, kind: int, depth: int) -> Any:
        if kind in (1, 2):  # a boolean in a list or map: one byte
            return self.byte() == 1
        if kind == 3:
            return self.byte()
        if kind in (4, 5, 6):
            return self.zigzag()
        if kind == 7:
            return self.skip(8)
        if kind == 8:
            return self.skip(self.varint())
        if kind in (9, 10):  # list, set
            head = self.byte()
            n, element = head >> 4, head & 0x0F
            if n == 15:
                n = self.varint()
            if n > len(self.buf) - self.pos:
                raise IndexError
            for _ in range(n):
                self.value(element, depth + 1)
            return None
        if kind == 11:  # map
            n = self.varint()
            if n:
                if n > len(self.buf) - self.pos:
                    raise IndexError
                types = self.byte()
                for _ in range(n):
                    self.value(types >> 4, depth + 1)
                    self.value(types & 0x0F, depth + 1)
            return None
        if kind == 12:
            return self.struct(depth + 1)
        raise _Damaged(f"unknown field type {kind}")


def _page_header(f: Any, at: int, end: int) -> tuple[dict[int, Any], int]:
    """(the page header at byte ``at`` as {field id: value}, its length in bytes)."""
    window = 64 * 1024
    while True:
        f.seek(at)
        buf = f.read(min(window, end - at))
        try:
            reader = _Compact(buf)
            return reader.struct(), reader.pos
        except IndexError:
            if len(buf) < window or window >= _MAX_HEADER_BYTES:
                raise _Damaged("a page header runs past its column chunk") from None
            window *= 4


def _chunk_cost(f: Any, chunk: Any, values: int, limit: int) -> int:
    """Bytes a column chunk decodes to at most, from its page headers: what the codec
    allocates for each page and 8 bytes for each value. Its data pages must hold ``values``
    values in all; stops (returns more than ``limit``) once the chunk passes ``limit``."""
    start = chunk.data_page_offset
    if chunk.has_dictionary_page and 0 < chunk.dictionary_page_offset < start:
        start = chunk.dictionary_page_offset
    end = start + chunk.total_compressed_size
    if start < 4 or chunk.total_compressed_size < 0:
        raise _Damaged("a column chunk outside the file")
    cost, seen, at = 0, 0, start
    while seen < values:
        if at >= end:
            raise _Damaged(f"a column chunk holds {seen} of its {values} values")
        header, length = _page_header(f, at, end)
        sizes = [v for v in (header.get(1), header.get(2), header.get(3)) if isinstance(v, int)]
        if len(sizes) != 3 or min(sizes) < 0:
            raise _Damaged("a page header without its sizes")
        kind, plain, packed = sizes  # page type, uncompressed and compressed bytes
        if kind in (_DATA_PAGE, _DATA_PAGE_V2):
            n = (header.get(5 if kind == _DATA_PAGE else 8) or {}).get(1)
            if not isinstance(n, int) or n < 0:
                raise _Damaged("a data page without its count of values")
            seen += n
            cost += 8 * n
        elif kind not in (_INDEX_PAGE, _DICTIONARY_PAGE):
            raise _Damaged(f"a page of unknown type {kind}")
        cost += plain
        if cost > limit:
            return cost
        at += length + packed
    if seen != values:
        raise _Damaged(f"a column chunk holds {seen} values, its rows {values}")
    return cost


def read_table(
    path: str | os.PathLike[str],
    columns: Sequence[str],
    *,
    max_rows: int,
    max_bytes: int,
    leaves: Mapping[str, int] | None = None,
    dictionaries: bool = False,
) -> Any:
    """The ``columns`` of a Parquet file as a ``pyarrow.Table``, decoded only once what they
    decode to is known to be at most ``max_bytes`` (see the module docstring).

    Args:
        leaves: values per row of a list column (default 1: a flat column); a nested column
            not named here is refused.
        dictionaries: text columns stay dictionaries (each distinct string once) instead of
            being expanded to one string a row.

    Raises:
        ValueError: one sentence starting with ``path``: not readable, more than ``max_rows``
            rows, more than ``max_bytes`` decoded, or page headers that do not add up.
    """
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    path = os.fspath(path)
    leaves = dict(leaves or {})
    try:
        file = pq.ParquetFile(path)
        footer, schema = file.metadata, file.schema_arrow
    except (pa.ArrowException, OSError) as exc:
        raise ValueError(f"{path}: not a readable Parquet file ({_one_line(exc)})") from None
    if footer.num_rows > max_rows:
        raise ValueError(f"{path}: {footer.num_rows} rows; at most {max_rows} are read")
    missing = [c for c in columns if c not in schema.names]
    if missing:
        raise ValueError(f"{path}: no column {missing[0]!r}")
    wanted = set(columns)
    cost = 0
    try:
        with open(path, "rb") as f:
            for g in range(footer.num_row_groups):
                group = footer.row_group(g)
                for c in range(group.num_columns):
                    chunk = group.column(c)
                    top = chunk.path_in_schema.split(".")[0]
                    if top not in wanted:
                        continue
                    if "." in chunk.path_in_schema and top not in leaves:
                        raise _Damaged(f"column {top} is nested")
                    values = group.num_rows * leaves.get(top, 1)
                    if chunk.num_values != values:
                        raise _Damaged(
                            f"column {top} has {chunk.num_values} values for {group.num_rows} rows"
                        )
                    cost += _chunk_cost(f, chunk, values, max_bytes - cost)
                    if cost > max_bytes:
                        raise ValueError(_too_big(path, cost, max_bytes))
    except _Damaged as exc:
        raise ValueError(f"{path}: the file is damaged ({exc})") from None
    except OSError as exc:
        raise ValueError(f"{path}: not a readable Parquet file ({_one_line(exc)})") from None
    texts = [
        c
        for c in columns
        if pa.types.is_string(schema.field(c).type)
        or pa.types.is_large_string(schema.field(c).type)
        or pa.types.is_binary(schema.field(c).type)
        or pa.types.is_large_binary(schema.field(c).type)
    ]
    try:
        table = pq.ParquetFile(path, read_dictionary=texts).read(columns=list(columns))
    except (pa.ArrowException, OSError) as exc:
        raise ValueError(f"{path}: not a readable Parquet file ({_one_line(exc)})") from None
    if table.num_rows != footer.num_rows:
        raise ValueError(f"{path}: the rows do not match the file's footer")
    for name in texts:  # what each row's string makes once expanded
        for part in table.column(name).chunks:
            if isinstance(part, pa.DictionaryArray) and len(part):
                lengths = pc.binary_length(part.dictionary)
                cost += 8 * len(part) + int(pc.sum(pc.take(lengths, part.indices)).as_py() or 0)
        if cost > max_bytes:
            raise ValueError(_too_big(path, cost, max_bytes))
    for name in [] if dictionaries else texts:
        i = table.column_names.index(name)
        table = table.set_column(i, name, table.column(name).cast(schema.field(name).type))
    return table


def _too_big(path: str, cost: int, limit: int) -> str:
    return (
        f"{path}: more than {cost / 1e6:.0f} MB decoded; at most {limit // 1_000_000} MB are read"
    )


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:200]
