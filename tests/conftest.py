"""Shared test fixtures. Tests that start project processes use `lead_hil()` and `project_env()` so they
run the code of this checkout, installed or not."""

from __future__ import annotations

import contextlib
import os
import socket
import sys
import threading
from collections.abc import Callable, Iterator
from importlib.metadata import entry_points
from pathlib import Path
from typing import TypeVar

import pytest
from hypothesis import settings

from hil.child_env import checkout_env
from hil.delivery.fair_slice import set_slice

ROOT = Path(__file__).resolve().parents[1]

# The project's own scenario tests use its pytest plugin as a user's would (hil_run); installed, pytest
# has loaded it by its entry point, and a second load would be refused. In a checkout not (re)installed:
PLUGIN = "hil.pytest_plugin"
pytest_plugins = [] if any(ep.value == PLUGIN for ep in entry_points(group="pytest11")) else [PLUGIN]

T = TypeVar("T")

# Speed is for the benchmarks: on a loaded 2-core machine hypothesis's per-example deadline is a flake,
# never a finding, so no property test has one.
settings.register_profile("lead-hil", deadline=None)
settings.load_profile("lead-hil")

# As python-can skips its timing tests on CI servers (its test/config.py IS_CI): a CI machine here is
# the same shared 2-core kind, where a check on elapsed wall time is a flake unless its margin is huge.
# Pace is measured by bench/; a `pace` test still runs anywhere CI is not set.
ON_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")


def project_env(**extra: str) -> dict[str, str]:
    return {**checkout_env(), **extra}


def lead_hil(*args: str) -> list[str]:
    """The argv of `lead-hil ARGS...` for subprocess."""
    return [sys.executable, "-m", "hil.cli", *args]


@contextlib.contextmanager
def laser_port_taken(folder: Path) -> Iterator[tuple[Path, int]]:
    """A rig file (in `folder`) whose emulated laser listens on a fixed TCP port, and that port held by
    another listener meanwhile (as a second rig's would be): (the file, the port)."""
    from hil import rigfile  # here: it imports every device, which most tests never need

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        env = folder / "rig.toml"
        env.write_text(rigfile.DEFAULT_PATH.read_text().replace(
            'transport = "usb"', f'transport = "ethernet"\ntcp_port = {port}'))
        yield env, port


def on_own_thread(fn: Callable[[], T]) -> T:
    """fn() on a fresh thread: what it does to its thread (its scheduling) stays there."""
    out: list[T] = []
    thread = threading.Thread(target=lambda: out.append(fn()))
    thread.start()
    thread.join()
    return out[0]


def kernel_sets_slices() -> str | None:
    """None when this kernel sets a thread's fair slice (hil.delivery.fair_slice), else why not."""
    return on_own_thread(lambda: set_slice(0.004))


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if ON_CI:
        skip = pytest.mark.skip(reason="a wall-clock pace check: not on a shared CI machine (CI is set)")
        for item in items:
            if "pace" in item.keywords:
                item.add_marker(skip)
