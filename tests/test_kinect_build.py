"""ci/setup.d/60-kinect.sh run twice at once (two xdist workers that both find the emulated Kinect's
OpenNI2 plugin out of date, hil/openni2_folder.py): both builds succeed and leave a whole plugin. With one
temporary name for both, the first build's `mv` took the second's half-written file and the second's
`mv` failed."""

from __future__ import annotations

import subprocess

import pytest

from conftest import ROOT
from hil.openni2_folder import FOLDER

SCRIPT = ROOT / "ci" / "setup.d" / "60-kinect.sh"
ROUNDS = 3  # the old script failed in 1 of 3 rounds here: a race, so more than one


@pytest.mark.slow
def test_two_builds_at_once_both_succeed_and_leave_a_loadable_plugin() -> None:
    for _ in range(ROUNDS):
        builds = [subprocess.Popen(["bash", str(SCRIPT)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                   text=True) for _ in range(2)]
        for b in builds:
            _, err = b.communicate(timeout=300)
            assert b.returncode == 0, err
    plugin = FOLDER / "OpenNI2" / "Drivers" / "libEmuKinect.so.0"
    assert not list(plugin.parent.glob("*.tmp*"))
    # whole: the dynamic linker loads it (a half-written ELF file is refused)
    done = subprocess.run(["python3", "-c", f"import ctypes; ctypes.CDLL({str(plugin)!r})"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
