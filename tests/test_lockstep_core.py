"""The lockstep rig with the production core as its own process (`lead-hil run walk`): two runs with one
seed put bit-identical frames on the bus (bus times included), another seed does not; the core's
telemetry is in the recording, and the core leads once the user has pressed start."""

from __future__ import annotations

import json
import subprocess
from collections.abc import Callable
from pathlib import Path

import pytest
from mcap.reader import make_reader
from test_core_app import check_grid

from conftest import kernel_sets_slices, lead_hil, project_env
from core.protocols import canopen as co
from hil.delivery.fair_slice import LONG_SLICE
from hil.run.scenario_run import RunResult

pytestmark = pytest.mark.slow  # each a run of the core's process: 12-37 s on an idle machine, 60-70 s loaded

COMMANDS = {co.RPDO_BASE[0] + 1, co.RPDO_BASE[0] + 2, co.SYNC_ID}  # what the core sends each cycle


def _run(hil_run: Callable[..., RunResult], seed: int) -> Path:
    """A run through the project's pytest plugin (hil.pytest_plugin), as a user's test makes one."""
    result = hil_run("walk", seed=seed, duration=1.5)
    assert result.passed, result  # every cycle answered, the core stopped cleanly (exit status 0)
    return result.mcap


def _topics(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    out: dict[str, list[tuple[int, bytes]]] = {}
    with path.open("rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=True):
            out.setdefault(channel.topic, []).append((message.log_time, bytes(message.data)))
    return out


def test_the_core_stops_cleanly_at_the_end_of_a_run(tmp_path: Path) -> None:
    """It used to end in SIGSEGV in some runs (libOpenNI2 probing the ended Kinect reader's thread when
    the main thread first called it to close the device; tests/test_openni2_threads.py)."""
    argv = lead_hil("run", "walk", "--duration", "0.5", "--out", str(tmp_path))
    # no stack cache: an ended thread's stack is unmapped at once, so a use of it crashes every time
    env = project_env(GLIBC_TUNABLES="glibc.pthread.stack_cache_size=0")
    done = subprocess.run(argv, capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == 0 and "core: exit status 0" in done.stdout, done.stdout


def test_two_runs_with_one_seed_put_the_same_frames_on_the_bus(hil_run: Callable[..., RunResult]) -> None:
    a, b, other = (_topics(_run(hil_run, s)) for s in (0, 0, 1))
    can_a, can_b = a["/can/can0"], b["/can/can0"]
    commands = [(t, f) for t, f in can_a if json.loads(f)["arbitration_id"] in COMMANDS]
    assert len(commands) >= 3 * 70  # 1.5 s of 50 Hz cycles, 3 frames each
    assert can_a == can_b  # every frame, its bytes and its bus time
    assert can_a != other["/can/can0"]
    # the core's telemetry: its events and one /core/cycle per cycle, at the core's own times
    events = [json.loads(d)["event"] for _, d in a["/core/event"]]
    assert events[:1] == ["device_ready"] and "cycling" in events and events[-1] == "stopped"
    cycles = [json.loads(d) for _, d in a["/core/cycle"]]
    assert [c["t"] for c in cycles] == [c["t"] for c in (json.loads(d) for _, d in b["/core/cycle"])]
    assert cycles[0]["outputs"]["reason"] == "not_started"
    assert max(c["command"]["v"] for c in cycles) > 0.02  # it leads once start has been pressed (0.5 s)
    sched = json.loads(a["/rig/scheduling"][0][1])  # lockstep: no one's slice is changed
    assert sched["rig_slice_ms"] == sched["core_slice_ms"]
    startup = json.loads(a["/rig/startup"][0][1])
    assert startup["first_cycle"] == cycles[0]["t"]
    # the Kinect's frame gate: every frame written while cycling reached the core, none replaced by the
    # next one in OpenNI2's one-frame holder, and none waited out the gate's timeout
    bodies = [json.loads(d)["frame_us"] for _, d in a["/core/body"]]
    frames = [t for t, _ in a["/kinect/depth"] if t * 1e-9 > cycles[0]["t"]]
    assert bodies == sorted(set(bodies)) and len(bodies) >= len(frames) - 1 >= 40
    assert json.loads(a["/rig/core_wait"][0][1])["frame_gate_timeouts"] == 0


def test_in_real_time_the_core_leads_without_a_fault(tmp_path: Path) -> None:
    # paced by the wall clock: no hold, no start-up rule; the core catches up on its slow start by
    # skipping cycles (event `behind`), not by a burst of SYNCs that the drives' feedback check would fail
    argv = lead_hil("run", "walk", "--realtime", "--duration", "3", "--out", str(tmp_path))
    done = subprocess.run(argv, capture_output=True, text=True, timeout=300, env=project_env())
    assert done.returncode == 0 and "core: exit status 0" in done.stdout, done.stdout + done.stderr
    rec = _topics(tmp_path / "walk-seed0.mcap")
    cycles = [json.loads(d) for _, d in rec["/core/cycle"]]
    # through the 3 s at 50 Hz, on the grid, with gaps where it fell behind: its slow start, or a loaded
    # host's stall (under load it once ran 97 cycles, and the queue dropped 2 datagrams; pace is bench/'s)
    check_grid(cycles, None)
    assert cycles[-1]["t"] - cycles[0]["t"] >= 2.5
    assert not [c["drives"]["fault"] for c in cycles if c["drives"]["fault"]]
    assert max(c["command"]["v"] for c in cycles) > 0.02
    # the rig's threads ran with the long slice (hil.delivery.fair_slice), the core's process with the default
    sched = json.loads(rec["/rig/scheduling"][0][1])
    if kernel_sets_slices() is None:
        assert sched["rig_slice_ms"] == LONG_SLICE * 1e3
        assert 0 < sched["core_slice_ms"] < LONG_SLICE * 1e3
