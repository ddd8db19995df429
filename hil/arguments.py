"""argparse types for the `lead-hil` command line: each checks its argument whole, so that a bad one is
argparse's one line on stderr (exit 2), never a traceback or a run that does nothing.

The ranges shared with the rig file (a seed, a run's duration) are defined here."""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from core.config import ConfigError, read_text

SEEDS = (0, 2**32 - 1)  # a 32-bit seed: what every emulator's and the world's generator is given
DURATIONS = (0.001, 86_400.0)  # s of world time: a run ends, within a day
PORTS = (0, 65_535)  # TCP; 0 = any free one


def integer(low: int, high: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{value} is outside {low}..{high}")
        return value
    return parse


def number(low: float, high: float) -> Callable[[str], float]:
    """A finite number in [low, high] (NaN and infinities refused)."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not math.isfinite(value) or not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{text} is outside {low:g}..{high:g}")
        return value
    return parse


seed = integer(*SEEDS)
duration = number(*DURATIONS)
port = integer(*PORTS)
pose = number(-1000.0, 1000.0)  # m or deg: a place in a building, a heading


def config_file(text: str) -> Path:
    """A configuration file: regular, readable, UTF-8 (its content is checked by its reader)."""
    try:
        read_text(text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(f"{text}: {exc.problem}") from None
    return Path(text)


def directory_problem(path: Path) -> str | None:
    """Why `path` cannot be an output directory (it, or its nearest existing parent, must take a new
    entry: checked by making one, since permissions alone say nothing for root or /proc), else None."""
    existing = path
    while not os.path.lexists(existing) and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        return f"{existing} is not a directory"
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".lead-hil-probe-", dir=existing))
    except OSError as exc:
        return f"cannot write in {existing}: {exc.strerror or exc}"
    return None


def out_dir(text: str) -> Path:
    path = Path(text)
    if (problem := directory_problem(path)) is not None:
        raise argparse.ArgumentTypeError(problem)
    return path


def out_file(text: str) -> Path:
    """A file to write: not a directory, in a directory that can be written."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a directory")
    if (problem := directory_problem(path.parent)) is not None:
        raise argparse.ArgumentTypeError(problem)
    return path


def link_path(text: str) -> Path:
    """Where to make a symlink to a pty: in an existing directory, and nothing there but an old symlink
    (which is replaced; a file is never deleted)."""
    path = Path(text)
    if os.path.lexists(path) and not path.is_symlink():
        raise argparse.ArgumentTypeError(f"{text} exists and is not a symlink: it is left alone")
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"{path.parent} is not a directory")
    return path


def socket_path(text: str) -> Path:
    """Where to listen on a Unix socket: in an existing directory, and nothing there but an old socket."""
    path = Path(text)
    if os.path.lexists(path) and not path.is_socket():
        raise argparse.ArgumentTypeError(f"{text} exists and is not a socket: it is left alone")
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"{path.parent} is not a directory")
    return path


def json_object(text: str) -> dict[str, Any]:
    try:
        value = json.loads(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"not JSON: {exc}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError("expected a JSON object")
    return value


def node_ids(text: str) -> list[int]:
    """CANopen node IDs, comma-separated, each 1..127 and each once."""
    node = integer(1, 127)
    ids = [node(part.strip()) for part in text.split(",")]
    if len(set(ids)) != len(ids):
        raise argparse.ArgumentTypeError(f"{text}: a node ID is listed twice")
    return ids


def tcp_address(text: str) -> tuple[str, int]:
    host, sep, number_text = text.rpartition(":")
    if not sep:
        raise argparse.ArgumentTypeError(f"{text!r} is not HOST:PORT")
    return host or "127.0.0.1", port(number_text)
