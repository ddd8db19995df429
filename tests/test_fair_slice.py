"""hil.delivery.fair_slice on this machine's kernel: a thread's slice is set and read back, threads and
processes started afterwards inherit it, kernel_default keeps it from a child, and a real-time rig runs its
own processes (not the core's) with the long slice."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from conftest import kernel_sets_slices, on_own_thread
from hil import rigfile
from hil.delivery.fair_slice import LONG_SLICE, get_slice, kernel_default, set_slice
from hil.rig import Rig
from hil.scenarios.walk import SCENARIO

_why = kernel_sets_slices()
pytestmark = pytest.mark.skipif(_why is not None, reason=f"this kernel sets no fair slice: {_why}")


def _sleeper() -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])


def test_a_slice_is_set_read_back_and_inherited() -> None:
    def body() -> tuple[object, ...]:
        default = get_slice()
        assert set_slice(0.004) is None
        inner = on_own_thread(get_slice)
        child = _sleeper()
        try:
            child_slice = get_slice(child.pid)
        finally:
            child.kill()
            child.wait()
        assert set_slice(0.0) is None
        return default, get_slice(), inner, child_slice

    default, restored, inner, child_slice = on_own_thread(body)
    assert default is not None and 0 < default < 0.004
    assert restored == default
    assert inner == child_slice == 0.004


def test_kernel_default_keeps_the_slice_from_a_child() -> None:
    def body() -> tuple[object, ...]:
        default = get_slice()
        set_slice(LONG_SLICE)
        with kernel_default():
            child = _sleeper()
        try:
            return default, get_slice(), get_slice(child.pid)
        finally:
            child.kill()
            child.wait()

    default, after, child_slice = on_own_thread(body)
    assert after == LONG_SLICE and child_slice == default


def test_a_realtime_rig_gives_its_processes_the_long_slice(tmp_path: Path) -> None:
    def body() -> tuple[object, ...]:
        default = get_slice()
        spec = rigfile.load(duration=0.1, realtime=True, core=False)
        rig = Rig(spec, SCENARIO, tmp_path, tmp_path / "r.mcap")
        try:
            during = get_slice(), get_slice(rig.recorder.pid), rig.slice_refused
        finally:
            rig.close()
        return default, during, get_slice()

    default, (loop, recorder, refused), after = on_own_thread(body)
    assert refused is None and loop == recorder == LONG_SLICE
    assert after == default


def test_a_lockstep_rig_leaves_the_slice_alone(tmp_path: Path) -> None:
    def body() -> tuple[object, ...]:
        default = get_slice()
        rig = Rig(rigfile.load(duration=0.1, core=False), SCENARIO, tmp_path, tmp_path / "r.mcap")
        try:
            return default, get_slice(rig.recorder.pid), rig.slice_refused
        finally:
            rig.close()

    default, recorder, refused = on_own_thread(body)
    assert recorder == default and refused == "lockstep"
