"""Validated access to TOML configuration: every error names the file and the dotted key."""

from __future__ import annotations

import errno
import math
import os
import stat
import tomllib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

FILE_KEY = "<file>"  # the key of an error about the file as a whole
MAX_FILE_BYTES = 16 << 20  # a configuration file is text; a bigger one is a mistaken path


class ConfigError(ValueError):
    """A configuration value is missing, of the wrong type or out of range."""

    def __init__(self, file: str, key: str, problem: str) -> None:
        super().__init__(f"{file}: {key}: {problem}")
        self.file = file
        self.key = key
        self.problem = problem


def read_text(path: str | Path, file: str | None = None, key: str = FILE_KEY) -> str:
    """The text of a configuration file, checked to be a regular, readable UTF-8 file; else a
    ConfigError naming `file` (default: the path) and `key`. Opened without blocking, so that a FIFO or
    a device node is refused instead of waited on."""
    p = str(path)
    where = p if file is None else file

    def fail(problem: str) -> ConfigError:
        return ConfigError(where, key, problem if file is None else f"{p}: {problem}")

    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY)
    except OSError as exc:
        raise fail("no such file" if exc.errno == errno.ENOENT else
                   f"cannot open: {exc.strerror or exc}") from None
    except ValueError:  # a NUL byte in the path
        raise fail("not a valid path") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        raise fail("a directory, not a file" if stat.S_ISDIR(mode) else "not a regular file")
    with os.fdopen(fd, "rb") as fh:
        try:
            data = fh.read(MAX_FILE_BYTES + 1)
        except OSError as exc:
            raise fail(f"cannot read: {exc.strerror or exc}") from None
    if len(data) > MAX_FILE_BYTES:
        raise fail(f"larger than {MAX_FILE_BYTES} bytes: not a configuration file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise fail(f"not UTF-8 text (byte 0x{data[exc.start]:02X} on line {line})") from None


class Section:
    """One TOML table. Reading a key marks it used; `finish()` rejects keys nobody read (typos).

    Every number is read with its range: NaN and infinities are refused, so are values outside
    [min, max]; a range's reason is stated where the key is read."""

    def __init__(self, data: Mapping[str, Any], file: str, path: str = "") -> None:
        self._data = data
        self.file = file
        self.path = path
        self._used: set[str] = set()

    @classmethod
    def load(cls, path: str | Path) -> Section:
        text = read_text(path)
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(str(path), FILE_KEY, f"not valid TOML: {exc}") from None
        return cls(data, str(path))

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def error(self, name: str, problem: str) -> ConfigError:
        return ConfigError(self.file, self.key(name), problem)

    def has(self, name: str) -> bool:
        return name in self._data

    def keys(self) -> Iterator[str]:
        return iter(self._data)

    def raw(self, name: str, default: Any = ...) -> Any:
        self._used.add(name)
        if name not in self._data:
            if default is ...:
                raise self.error(name, "missing")
            return default
        return self._data[name]

    def table(self, name: str) -> Section:
        value = self.raw(name)
        if not isinstance(value, Mapping):
            raise self.error(name, f"expected a table, got {type(value).__name__}")
        return Section(value, self.file, self.key(name))

    def optional_table(self, name: str) -> Section:
        """The table, or an empty one (every key at its default) when it is absent."""
        return self.table(name) if self.has(name) else Section({}, self.file, self.key(name))

    def tables(self, name: str) -> list[Section]:
        """An array of tables ([[name]])."""
        value = self.raw(name)
        if not isinstance(value, list) or not all(isinstance(v, Mapping) for v in value):
            raise self.error(name, "expected an array of tables")
        return [Section(v, self.file, f"{self.key(name)}[{i}]") for i, v in enumerate(value)]

    def _in_range(self, name: str, value: Any, min: float, max: float) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(name, f"expected a number, got {value!r}")
        if isinstance(value, float) and not math.isfinite(value):
            raise self.error(name, f"{value} is not a finite number")
        if not min <= value <= max:
            raise self.error(name, f"{value} is outside {min:g}..{max:g}")
        return float(value)

    def number(self, name: str, default: float | None = None, *, min: float, max: float) -> float:
        """A finite number in [min, max] (an integer in the file is read as a number too)."""
        return self._in_range(name, self.raw(name, ... if default is None else default), min, max)

    def integer(self, name: str, default: int | None = None, *, min: int, max: int) -> int:
        value = self.raw(name, ... if default is None else default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(name, f"expected an integer, got {value!r}")
        if not min <= value <= max:
            raise self.error(name, f"{value} is outside {min}..{max}")
        return value

    def flag(self, name: str, default: bool | None = None) -> bool:
        value = self.raw(name, ... if default is None else default)
        if not isinstance(value, bool):
            raise self.error(name, f"expected true or false, got {value!r}")
        return value

    def text(self, name: str, default: str | None = None, *, choices: tuple[str, ...] | None = None) -> str:
        value = self.raw(name, ... if default is None else default)
        if not isinstance(value, str):
            raise self.error(name, f"expected a string, got {value!r}")
        if choices is not None and value not in choices:
            raise self.error(name, f"{value!r} is not one of {', '.join(choices)}")
        return value

    def numbers(self, name: str, length: int | None = None, default: list[float] | None = None, *,
                min: float, max: float) -> list[float]:
        """A list of finite numbers, each in [min, max]."""
        value = self.raw(name, ... if default is None else default)
        if not isinstance(value, list):
            raise self.error(name, f"expected a list of numbers, got {value!r}")
        if length is not None and len(value) != length:
            raise self.error(name, f"expected {length} numbers, got {len(value)}")
        return [self._in_range(f"{name}[{i}]", v, min, max) for i, v in enumerate(value)]

    def finish(self) -> None:
        """Raise on the first key that was never read: a misspelt key must not be silently ignored."""
        for name in self._data:
            if name not in self._used:
                raise self.error(name, "unknown key")
