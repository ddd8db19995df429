"""Validated access to TOML configuration: every error names the file and the dotted key."""

from __future__ import annotations

import tomllib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any


class ConfigError(ValueError):
    """A configuration value is missing, of the wrong type or out of range."""

    def __init__(self, file: str, key: str, problem: str) -> None:
        super().__init__(f"{file}: {key}: {problem}")
        self.file = file
        self.key = key
        self.problem = problem


class Section:
    """One TOML table. Reading a key marks it used; `finish()` rejects keys nobody read (typos)."""

    def __init__(self, data: Mapping[str, Any], file: str, path: str = "") -> None:
        self._data = data
        self.file = file
        self.path = path
        self._used: set[str] = set()

    @classmethod
    def load(cls, path: str | Path) -> Section:
        p = Path(path)
        try:
            with p.open("rb") as fh:
                data = tomllib.load(fh)
        except FileNotFoundError:
            raise ConfigError(str(p), "<file>", "no such file") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(str(p), "<file>", f"not valid TOML: {exc}") from None
        return cls(data, str(p))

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

    def tables(self, name: str) -> list[Section]:
        """An array of tables ([[name]])."""
        value = self.raw(name)
        if not isinstance(value, list) or not all(isinstance(v, Mapping) for v in value):
            raise self.error(name, "expected an array of tables")
        return [Section(v, self.file, f"{self.key(name)}[{i}]") for i, v in enumerate(value)]

    def number(self, name: str, default: float | None = None, *, min: float | None = None,
              max: float | None = None) -> float:
        value = self.raw(name, ... if default is None else default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(name, f"expected a number, got {value!r}")
        v = float(value)
        if v != v:
            raise self.error(name, "is NaN")
        if min is not None and v < min:
            raise self.error(name, f"{v} is below the minimum {min}")
        if max is not None and v > max:
            raise self.error(name, f"{v} is above the maximum {max}")
        return v

    def integer(self, name: str, default: int | None = None, *, min: int | None = None,
            max: int | None = None) -> int:
        value = self.raw(name, ... if default is None else default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(name, f"expected an integer, got {value!r}")
        if min is not None and value < min:
            raise self.error(name, f"{value} is below the minimum {min}")
        if max is not None and value > max:
            raise self.error(name, f"{value} is above the maximum {max}")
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

    def numbers(self, name: str, length: int | None = None,
                default: list[float] | None = None) -> list[float]:
        value = self.raw(name, ... if default is None else default)
        if not isinstance(value, list) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in value
        ):
            raise self.error(name, f"expected a list of numbers, got {value!r}")
        if length is not None and len(value) != length:
            raise self.error(name, f"expected {length} numbers, got {len(value)}")
        return [float(v) for v in value]

    def finish(self) -> None:
        """Raise on the first key that was never read: a misspelt key must not be silently ignored."""
        for name in self._data:
            if name not in self._used:
                raise self.error(name, "unknown key")
