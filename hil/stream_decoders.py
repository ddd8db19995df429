"""Every stream decoder of the project, found rather than listed, so that the shared property tests
and the fuzz bench cannot forget a new one: each StreamDecoder subclass in core.protocols and
firmware_emulators."""

from __future__ import annotations

import importlib
import pkgutil
from typing import Any

import core.protocols
import firmware_emulators
from core.protocols.stream import StreamDecoder


def every_stream_decoder() -> list[type[StreamDecoder[Any]]]:
    """The concrete StreamDecoder subclasses, by name."""
    for package in (core.protocols, firmware_emulators):
        for mod in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
            importlib.import_module(mod.name)
    found, todo = [], list(StreamDecoder.__subclasses__())
    while todo:
        cls = todo.pop()
        found.append(cls)
        todo += cls.__subclasses__()
    return sorted(found, key=lambda c: c.__qualname__)
