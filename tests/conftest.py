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
