"""What a run shows while it runs (hil.run.progress): on a terminal one line redrawn with the world time,
the speed and the time left; in a log a line per tenth of the run; numba's compiling said when its cache
lacks a package's kernels (hil.run.numba_cache, checked against numba's own cache files)."""

from __future__ import annotations

import os
import pty
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import lead_hil, project_env
from hil.run.numba_cache import uncached

KERNEL = "import numba\n\n\n@numba.njit(cache=True)\ndef twice(x):\n    return 2 * x\n"


def test_a_module_s_kernels_are_uncached_until_numba_has_written_their_index(tmp_path: Path) -> None:
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "plain.py").write_text("def twice(x):\n    return 2 * x\n")
    (pkg / "kern.py").write_text(KERNEL)
    (pkg / "viajit.py").write_text("from core.jit import jit\n\n\n@jit\ndef one():\n    return 1\n")
    assert [p.name for p in uncached("pkg", tmp_path)] == ["kern.py", "viajit.py"]
    # numba compiles and caches it (its own files, in the module's __pycache__)
    done = subprocess.run([sys.executable, "-c", "from pkg.kern import twice; print(twice(21))"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(tmp_path)})
    assert done.stdout.strip() == "42", done.stderr
    assert [p.name for p in uncached("pkg", tmp_path)] == ["viajit.py"]
    src = pkg / "kern.py"
    src.write_text(KERNEL + "\n")  # edited after its index: numba recompiles it, so it is uncached again
    later = max(i.stat().st_mtime for i in (pkg / "__pycache__").glob("kern.*.nbi")) + 1.0
    os.utime(src, (later, later))
    assert [p.name for p in uncached("pkg", tmp_path)] == ["kern.py", "viajit.py"]


@pytest.mark.slow
def test_on_a_terminal_one_line_is_redrawn_with_the_world_time_speed_and_eta(tmp_path: Path) -> None:
    main, side = pty.openpty()
    argv = lead_hil("run", "walk", "--no-core", "--duration", "2", "--out", str(tmp_path))
    proc = subprocess.Popen(argv, stdout=side, stderr=subprocess.PIPE, env=project_env())
    os.close(side)
    out = b""
    while True:
        try:
            chunk = os.read(main, 65536)
        except OSError:  # EIO: the run has ended and closed its end
            break
        if not chunk:
            break
        out += chunk
    os.close(main)
    assert proc.wait(60) == 0, proc.stderr.read() if proc.stderr else ""
    text = out.decode()
    # the speed and the ETA once a first stretch has been timed (a fast run's first bar has none)
    bars = re.findall(r"\r\[(#*) *\] (\d+\.\d)/2 s of world time(?:, (\d+\.\d\d)x, ETA (\d+ s|\d+:\d\d))?",
                      text)
    assert len(bars) >= 2, text  # redrawn (every 0.25 s of wall time), not a line each
    assert [len(b[0]) for b in bars] == sorted(len(b[0]) for b in bars)  # it only grows
    assert bars[-1][:2] == ("#" * 24, "2.0")
    assert "\n" not in text[text.index("\r["):text.rindex("\r[")]  # drawn over itself, on one line
    assert f"wrote {tmp_path / 'walk-seed0.mcap'}" in text


@pytest.mark.slow
def test_in_a_log_a_line_per_tenth_of_the_run_counted_from_the_core_s_first_cycle(tmp_path: Path) -> None:
    argv = lead_hil("run", "walk", "--duration", "3", "--out", str(tmp_path))
    done = subprocess.run(argv, capture_output=True, text=True, timeout=300, env=project_env())
    assert done.returncode == 0, done.stderr
    out = done.stdout
    assert out.index("core: starting up") < out.index("core: cycling from T_0") < out.index("run: ")
    # from T_0, not from the core's start (the rig's origin moves there only after its start-up: the
    # first line said 88 % of 3 s done, and a negative speed followed)
    lines = re.findall(r"^run: +(\d+)% (\d+\.\d)/3 s of world time(?:, (-?\d+\.\d\d)x)?", out, re.M)
    shares = [int(share) for share, _, _ in lines]
    # a line before the end (how many depends on the machine's speed)
    # ...and the last where the run ended (its last cycle boundary: 94-100 % of 3 s measured)
    assert len(shares) >= 2 and shares[-1] >= 90 and shares == sorted(set(shares)), out
    assert all(abs(int(share) - 100 * float(t) / 3) < 5 for share, t, _ in lines), out  # counted from T_0
    assert all(float(speed) > 0 for _, _, speed in lines if speed), out
    assert "\r" not in out
