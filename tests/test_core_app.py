"""The core's production entry point on every emulated device, each a separate process: `lead-hil
emulate mti|encoders|laser|stargazer|kinect|drives` and `lead-hil can-hub`, then `python -m core
--config FILE`. Configuration, drives enabled, 50 Hz cycles, telemetry (datagrams and the MCAP log), a
lost stream, silent drives, SIGTERM; a drive that never boots."""

from __future__ import annotations

import itertools
import json
import signal
import time
from pathlib import Path
from typing import Any

import pytest
from core_rig import Monitor, bench, core, pts, runner, toml
from mcap.reader import make_reader
from test_core_config import minimal
from test_recorder import independent_summary

from core import description

CONTROL = description.load().control
ENABLED = "OPERATION ENABLED"
SETTLED = CONTROL.max_speed / CONTROL.max_accel + 0.1  # s to decelerate from full speed


def is_cycle(m: dict[str, Any]) -> bool:
    return bool(m["topic"] == "/core/cycle")


def event(name: str, **match: Any) -> Any:
    return lambda m: m.get("event") == name and all(m.get(k) == v for k, v in match.items())


def enabled(c: dict[str, Any]) -> bool:
    d = c["drives"]
    return bool(d["ok"] and d["left"]["state"] == d["right"]["state"] == ENABLED)


def check_grid(cycles: list[dict[str, Any]], events: list[dict[str, Any]] | None) -> None:
    """Cycle k runs at T_k = T_0 + n / rate, n whole: none repeated, none skipped but where the core fell
    behind (event `behind` at the cycle before the gap: in real time, a stall of a loaded host). Events
    None: the datagrams as a rig received them, which a loaded rig may have let the queue drop."""
    behind = None if events is None else {e["t"] for e in events if e["event"] == "behind"}
    ks = [c["k"] for c in cycles]
    assert ks == list(range(ks[0], ks[0] + len(ks)))
    for a, b in itertools.pairwise(cycles):
        n = (b["t"] - a["t"]) * CONTROL.rate_hz
        assert n == pytest.approx(round(n), abs=1e-6) and round(n) >= 1, (a["t"], b["t"])
        assert round(n) == 1 or behind is None or a["t"] in behind, (a["t"], b["t"])


def check_limits(cycles: list[dict[str, Any]]) -> None:
    for c in cycles:
        assert 0.0 <= c["command"]["v"] <= CONTROL.max_speed
        assert abs(c["command"]["omega"]) <= CONTROL.max_turn_rate + 1e-12


def read_log(path: Path) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """(cycles, events) of the core's own MCAP log, read back with the mcap library."""
    with open(path, "rb") as fh:
        logged = [(ch.topic, json.loads(msg.data)) for _, ch, msg in make_reader(fh).iter_messages()]
    return ([m for topic, m in logged if topic == "/core/cycle"],
            [m for topic, m in logged if topic == "/core/event"])


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The core on every device, watched live through its telemetry datagrams: it enables the drives,
    leads for 3 s of its time (and the wall time that took), then the IMU's stream is cut, then both
    drives fall silent; SIGTERM. Its exit, its stderr, what the monitor saw and the core's MCAP log.
    The waits are timeouts, generous for a loaded machine: the pace is a test of its own."""
    tmp_path = tmp_path_factory.mktemp("core_app")
    with bench(tmp_path) as b:
        path = tmp_path / "core.toml"
        path.write_text(toml(b.config))
        mon = Monitor(b.config["telemetry"]["socket"])
        proc = core(path, b.kinect_socket)
        try:
            first = mon.until(lambda m: is_cycle(m) and enabled(m), 90)
            wall0 = time.monotonic()  # the test's own measurement of the core's pace
            led = mon.until(lambda m: is_cycle(m) and m["t"] >= first["t"] + 3.0, 60)
            wall = time.monotonic() - wall0
            b.runners["imu"].stop()  # after `led` (an IMU a loaded host starved may have been lost before)
            lost = mon.until(lambda m: is_cycle(m) and m["t"] > led["t"] and m["streams"]["imu"]["lost"], 30)
            mon.until(lambda m: is_cycle(m) and m["t"] >= lost["t"] + SETTLED, 60)
            b.runners["drives"].stop()  # both drives fall silent: no TPDOs, no heartbeats
            fault = mon.until(lambda m: is_cycle(m) and m["drives"]["fault"] is not None, 30)
            mon.until(lambda m: is_cycle(m) and m["t"] >= fault["t"] + 0.2, 30)  # cycles go on
        finally:
            proc.send_signal(signal.SIGTERM)
            _, err = proc.communicate(timeout=30)
            mon.close()
    return {"returncode": proc.returncode, "err": err, "messages": mon.messages, "first": first,
            "led": led, "fault": fault, "wall": wall, "log": tmp_path / "core.mcap"}


@pytest.mark.slow
@pytest.mark.pace
def test_the_cores_50_hz_are_50_hz_of_wall_time(live: dict[str, Any]) -> None:
    assert 3.0 / live["wall"] == pytest.approx(1.0, abs=0.25)
    cycles, events = read_log(live["log"])
    t0 = live["first"]["t"]  # over those 3 s it kept up: no cycle skipped, no stream late by 0.5 s
    assert not [e for e in events if e["event"] == "behind" and t0 <= e["t"] <= t0 + 3.0]
    window = [c for c in cycles if t0 < c["t"] <= t0 + 3.0]
    lost = sorted({n for c in window for n, s in c["streams"].items() if s["lost"]})
    assert not lost, lost


@pytest.mark.slow
def test_the_core_runs_on_every_device_and_stops_safely(live: dict[str, Any]) -> None:
    """Live, the fixture waited on the telemetry datagrams; here every cycle in the MCAP log is checked."""
    first, fault = live["first"], live["fault"]
    assert live["returncode"] == 0, live["err"]
    assert "Traceback" not in live["err"]

    cycles, events = read_log(live["log"])
    assert [c["k"] for c in cycles] == list(range(len(cycles)))
    assert 0 < sum(is_cycle(m) for m in live["messages"]) <= len(cycles)  # the datagrams, some maybe lost
    other = independent_summary(live["log"])  # the log read by the TypeScript implementation
    assert other["topics"]["/core/cycle"] == {"count": len(cycles), "encoding": "json",
                                              "schema": "lead_core.Telemetry"}
    ready = next(e for e in events if e["event"] == "drives_ready")
    assert ready["drives"]["left"]["state"] == ready["drives"]["right"]["state"] == ENABLED
    devices = {e["stream"]: e["device"] for e in events if e["event"] == "device_ready"}
    assert set(devices) == {"imu", "encoders", "laser", "stargazer", "kinect"}
    assert devices["imu"]["product"].startswith("MTi-28A") and devices["imu"]["rate_hz"] == 100.0
    assert devices["encoders"]["rate_hz"] == 250 and devices["kinect"]["mode"] == "320x240"
    assert devices["laser"]["steps"] == [180, 900] and devices["stargazer"]["landmarks"] == 16
    check_limits(cycles)

    run = [c for c in cycles if first["k"] < c["k"] <= first["k"] + 150]  # the 3 s the test waited
    assert len(run) == 150
    check_grid(run, events)
    assert all(enabled(c) for c in run)
    # every stream there, but for one a loaded host starved for 0.5 s of the master's time (the pace test
    # checks that none was); the core says so, and the output rules hold it
    whole = [c for c in run if not any(s["lost"] for s in c["streams"].values())]
    assert len(whole) >= len(run) / 2
    assert all(c["controller"]["hold"].startswith("stream_lost:") for c in run if c not in whole)
    last = whole[-1]
    assert last["hand"] is not None and last["ekf"]["health"]["mode"] == "fused"
    assert len(last["ekf"]["P_diag"]) == 10
    assert sum(c["skeleton"]["tracked"] for c in run) > 0.8 * len(run)  # the emulated user walks
    assert last["pose"] is not None and last["laser"]["nearest"] > 0.0
    assert last["streams"]["encoders"]["counters"]["bad_checksum"] == 0
    for c in whole:  # hold reasons come from the output rules while every stream is there
        assert c["controller"]["hold"] == c["outputs"]["reason"]

    loss = next(e for e in events if e["event"] == "stream_lost" and e["stream"] == "imu"
                and e["t"] > live["led"]["t"])  # the IMU the test stopped
    after = [c for c in cycles if loss["t"] < c["t"] < fault["t"]]
    check_grid(after, events)
    # the hand from the linkage alone, flagged; the IMU holds nothing (core/navigation.py's decision)
    assert all(c["streams"]["imu"]["lost"] and c["ekf"]["health"]["mode"] == "update_only" for c in after)
    assert not any(c["controller"]["hold"].startswith("stream_lost") for c in after)
    # the dead pty is reported (not spun on): one error per read timeout (0.05 s), not thousands
    errors = after[-1]["streams"]["imu"]["errors"]
    assert 0 < errors <= 25 * (after[-1]["t"] - loss["t"] + 1.0), errors
    assert after[-1]["streams"]["imu"]["last_error"].startswith("OSError: the port failed")
    settled_cycles = [c for c in after if c["t"] >= loss["t"] + SETTLED]
    assert settled_cycles and all(c["command"]["v"] == c["command"]["omega"] == 0.0 for c in settled_cycles)
    # standing, drives still enabled: a safe state
    assert all(enabled(c) for c in after), [c["drives"] for c in after if not enabled(c)][:2]
    assert after[-1]["hand"] is not None and after[-1]["ekf"]["health"]["mode"] == "update_only"

    faulted = [c for c in cycles if c["t"] >= fault["t"]]
    silent = ("drive 1: no TPDO feedback for 11 cycles", "drive 1: no heartbeat for")
    assert faulted[0]["drives"]["fault"].startswith(silent), faulted[0]["drives"]
    assert all(c["drives"]["fault"] == faulted[0]["drives"]["fault"] for c in faulted)  # latched
    assert all(c["command"]["v"] == c["command"]["omega"] == 0.0 for c in faulted)

    stopped = events[-1]
    assert stopped["event"] == "stopped" and stopped["cycles"] == len(cycles)
    print(f"\ncore: {stopped['cycles']} cycles, {stopped['rate_hz']:.1f} Hz over the run, "
          f"main-thread CPU per cycle median {stopped['cpu_ms_median']:.2f} ms, "
          f"p99 {stopped['cpu_ms_p99']:.2f} ms; whole process {100 * stopped['process_cpu_share']:.0f} % "
          f"of a core; datagrams dropped {cycles[-1]['telemetry_dropped']}")


@pytest.mark.slow
def test_drives_that_never_boot_end_the_start_up_with_their_name(tmp_path: Path) -> None:
    """The hub and the encoder board, but no drive on the bus: exit 1, one line, no traceback."""
    with runner(["can-hub"], lines=2) as hub, runner(["emulate", "encoders"]) as encoders:
        options = json.loads(hub.banner[1].split(":", 1)[1])
        proc = core(minimal(tmp_path, pts(encoders.banner[0]), options), "")
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1
    assert err.strip() == "lead-core: drive 1: no boot-up message within 2.0 s of a reset"
