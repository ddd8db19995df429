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


def is_cycle(m: dict[str, Any]) -> bool:
    return bool(m["topic"] == "/core/cycle")


def event(name: str, **match: Any) -> Any:
    return lambda m: m.get("event") == name and all(m.get(k) == v for k, v in match.items())


def enabled(c: dict[str, Any]) -> bool:
    d = c["drives"]
    return bool(d["ok"] and d["left"]["state"] == d["right"]["state"] == ENABLED)


def check_grid(cycles: list[dict[str, Any]]) -> None:
    """Cycle k runs at T_k = T_0 + k / rate: none skipped, none repeated."""
    ks = [c["k"] for c in cycles]
    assert ks == list(range(ks[0], ks[0] + len(ks)))
    for a, b in itertools.pairwise(cycles):
        assert b["t"] - a["t"] == pytest.approx(1.0 / CONTROL.rate_hz, abs=1e-9)


def check_limits(cycles: list[dict[str, Any]]) -> None:
    for c in cycles:
        assert 0.0 <= c["command"]["v"] <= CONTROL.max_speed
        assert abs(c["command"]["omega"]) <= CONTROL.max_turn_rate + 1e-12


@pytest.mark.slow
def test_the_core_runs_on_every_device_and_stops_safely(tmp_path: Path) -> None:
    with bench(tmp_path) as b:
        path = tmp_path / "core.toml"
        path.write_text(toml(b.config))
        mon = Monitor(b.config["telemetry"]["socket"])
        proc = core(path, b.kinect_socket)
        try:
            ready = mon.until(event("drives_ready"), 90)
            assert ready["drives"]["left"]["state"] == ready["drives"]["right"]["state"] == ENABLED
            devices = {m["stream"]: m["device"] for m in mon.messages if m.get("event") == "device_ready"}
            assert set(devices) == {"imu", "encoders", "laser", "stargazer", "kinect"}
            assert devices["imu"]["product"].startswith("MTi-28A") and devices["imu"]["rate_hz"] == 100.0
            assert devices["encoders"]["rate_hz"] == 250 and devices["kinect"]["mode"] == "320x240"
            assert devices["laser"]["steps"] == [180, 900] and devices["stargazer"]["landmarks"] == 16

            first = mon.until(lambda m: is_cycle(m) and enabled(m), 10)
            wall0 = time.monotonic()  # the test's own measurement of the core's pace
            mon.until(lambda m: is_cycle(m) and m["t"] >= first["t"] + 3.0, 10)
            wall = time.monotonic() - wall0
            run = [c for c in mon.cycles() if first["t"] < c["t"] <= first["t"] + 3.0]
            check_grid(run)
            check_limits(run)
            assert 3.0 / wall == pytest.approx(1.0, abs=0.25)  # 50 Hz of core time is 50 Hz of wall time
            assert all(enabled(c) for c in run)
            assert not any(s["lost"] for c in run for s in c["streams"].values())
            last = run[-1]
            assert last["hand"] is not None and last["ekf"]["health"]["mode"] == "fused"
            assert len(last["ekf"]["P_diag"]) == 10
            assert sum(c["skeleton"]["tracked"] for c in run) > 0.8 * len(run)  # the emulated user walks
            assert last["pose"] is not None and last["laser"]["nearest"] > 0.0
            assert last["streams"]["encoders"]["counters"]["bad_checksum"] == 0
            for c in run:  # hold reasons come from the output rules while every stream is there
                assert c["controller"]["hold"] == c["outputs"]["reason"]

            b.runners["imu"].stop()
            lost = mon.until(event("stream_lost", stream="imu"), 5)
            settled = CONTROL.max_speed / CONTROL.max_accel + 0.1  # s to decelerate from full speed
            mon.until(lambda m: is_cycle(m) and m["t"] >= lost["t"] + settled, 10)
            after = [c for c in mon.cycles() if c["t"] > lost["t"]]
            check_grid(after)
            check_limits(after)
            assert all(c["streams"]["imu"]["lost"] and c["controller"]["hold"] == "stream_lost:imu"
                       for c in after)
            assert all(b2["command"]["v"] <= a["command"]["v"] for a, b2 in itertools.pairwise(after))
            settled_cycles = [c for c in after if c["t"] >= lost["t"] + settled]
            assert settled_cycles and all(c["command"]["v"] == c["command"]["omega"] == 0.0
                                          for c in settled_cycles)
            # standing, drives still enabled: a safe state
            assert all(enabled(c) for c in after), [c["drives"] for c in after if not enabled(c)][:2]
            assert after[-1]["hand"] is not None and after[-1]["ekf"]["health"]["mode"] == "update_only"

            b.runners["drives"].stop()  # both drives fall silent: no TPDOs, no heartbeats
            fault = mon.until(lambda m: is_cycle(m) and m["drives"]["fault"] is not None, 5)
            silent = ("drive 1: no TPDO feedback for 11 cycles", "drive 1: no heartbeat for")
            assert fault["drives"]["fault"].startswith(silent), fault["drives"]
            assert fault["command"]["v"] == fault["command"]["omega"] == 0.0
            mon.until(lambda m: is_cycle(m) and m["t"] >= fault["t"] + 0.2, 5)  # cycles go on
        finally:
            proc.send_signal(signal.SIGTERM)
            _, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, err
        assert "Traceback" not in err
        mon.receive(0.5)
        stopped = next(m for m in mon.messages if m.get("event") == "stopped")
        assert stopped["drives"]["fault"] == fault["drives"]["fault"]  # latched: no automatic recovery
        print(f"\ncore: {stopped['cycles']} cycles, {stopped['rate_hz']:.1f} Hz over the run, "
              f"main-thread CPU per cycle median {stopped['cpu_ms_median']:.2f} ms, "
              f"p99 {stopped['cpu_ms_p99']:.2f} ms; whole process {100 * stopped['process_cpu_share']:.0f} % "
              f"of a core; 3 s window: {len(run) / wall:.1f} cycles/s wall")
        mon.close()

    with open(tmp_path / "core.mcap", "rb") as fh:  # the core's own log, read back with the mcap library
        logged = [(ch.topic, json.loads(msg.data)) for _, ch, msg in make_reader(fh).iter_messages()]
    cycles = [m for topic, m in logged if topic == "/core/cycle"]
    assert len(cycles) >= len(mon.cycles()) and cycles[-1]["k"] == len(cycles) - 1
    assert [m["event"] for topic, m in logged if topic == "/core/event"][-1] == "stopped"
    other = independent_summary(tmp_path / "core.mcap")  # and with the TypeScript implementation
    assert other["topics"]["/core/cycle"] == {"count": len(cycles), "encoding": "json",
                                              "schema": "lead_core.Telemetry"}


@pytest.mark.slow
def test_drives_that_never_boot_end_the_start_up_with_their_name(tmp_path: Path) -> None:
    """The hub and the encoder board, but no drive on the bus: exit 1, one line, no traceback."""
    with runner(["can-hub"], lines=2) as hub, runner(["emulate", "encoders"]) as encoders:
        options = json.loads(hub.banner[1].split(":", 1)[1])
        proc = core(minimal(tmp_path, pts(encoders.banner[0]), options), "")
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1
    assert err.strip() == "lead-core: drive 1: no boot-up message within 2.0 s of a reset"
