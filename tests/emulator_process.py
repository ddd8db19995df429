"""Emulators as separate processes, the way a bench runs them: `lead-hil emulate DEVICE ...`."""

from __future__ import annotations

import subprocess
from collections.abc import Iterator
from contextlib import contextmanager

from conftest import lead_hil, project_env


@contextmanager
def emulator(*args: str) -> Iterator[str]:
    """Start `lead-hil emulate ARGS`, wait for its banner; yields the banner."""
    proc = subprocess.Popen(lead_hil("emulate", *args), env=project_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        banner = proc.stdout.readline()
        assert "emulator on /dev/pts/" in banner, proc.stderr.read() if proc.stderr else ""
        yield banner
    finally:
        proc.terminate()
        assert proc.wait(timeout=10) == 0
