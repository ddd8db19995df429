"""The core as its own process: `python -m core --config FILE`, the production entry point, unchanged.

The rig writes the configuration (hil.core_config), starts the process with the environment the
emulated Kinect's plugin needs, keeps its output in a log next to the recording, and stops it with
SIGTERM as an operator would (the core then quick-stops the drives and finishes its own files), and
has the kernel send it that SIGTERM if the rig dies first (hil.coreside.orphan_guard).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import IO


class CoreProcess:
    def __init__(self, config: Path, log: Path, env: dict[str, str] | None = None) -> None:
        self.config, self.log = config, log
        self._log: IO[bytes] = open(log, "wb")  # noqa: SIM115  (closed in stop())
        # hil.coreside.orphan_guard: a rig killed outright takes its core with it (SIGTERM), not left orphaned
        self.proc = subprocess.Popen([sys.executable, "-m", "hil.coreside.orphan_guard", str(os.getpid()),
                                      "core", "--config", str(config)],
                                     # a crash leaves the Python stack of every thread in the log
                                     env={**os.environ, "PYTHONFAULTHANDLER": "1", **(env or {})},
                                     stdout=self._log,
                                     stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)

    def running(self) -> bool:
        return self.proc.poll() is None

    def tail(self, lines: int = 5) -> str:
        """The last lines of its output (what it said before it ended)."""
        self._log.flush()
        text = self.log.read_text(errors="replace").strip().splitlines()
        return "\n".join(text[-lines:])

    def stop(self, timeout: float = 10.0) -> int:
        """SIGTERM, then SIGKILL after `timeout` s; the exit status (0: a clean stop). A stopped core
        (SIGSTOP, a debugger's) is continued, so that it can act on the SIGTERM."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            self.proc.send_signal(signal.SIGCONT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._log.close()
        return self.proc.returncode
