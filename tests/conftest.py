"""Shared test fixtures. Tests that start project processes use `lead_hil()` and `project_env()` so they
run the code of this checkout, installed or not."""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def project_env(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    env.update(extra)
    return env


def lead_hil(*args: str) -> list[str]:
    """The argv of `lead-hil ARGS...` for subprocess."""
    return [sys.executable, "-m", "hil.cli", *args]


def kernel_sets_slices() -> str | None:
    """None when this kernel sets a thread's fair slice (hil.fair_slice), else why not; probed on a
    thread of its own, so the caller's slice stays as it was."""
    import threading

    from hil.fair_slice import set_slice

    out: list[str | None] = []
    probe = threading.Thread(target=lambda: out.append(set_slice(0.004)))
    probe.start()
    probe.join()
    return out[0]
