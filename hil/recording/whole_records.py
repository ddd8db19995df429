"""An MCAP file's records in the order written, up to its last whole one: a recording cut short (its run
killed before the summary was written) reads as far as it goes, without an error at the cut."""

from __future__ import annotations

from collections.abc import Iterator
from typing import BinaryIO

from mcap.exceptions import McapError
from mcap.records import McapRecord
from mcap.stream_reader import StreamReader


def whole_records(src: BinaryIO) -> Iterator[McapRecord]:
    """Schemas, channels, messages, metadata, ... (chunks opened); stops quietly at a cut."""
    try:
        yield from StreamReader(src, emit_chunks=False).records
    except (McapError, EOFError, ValueError):
        return  # the cut: everything before it was whole
