"""The core's drive client against the emulated drives in another process: over the hub and over slcan."""

from __future__ import annotations

import math
import re
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import can
import canopen
import pytest
from can_rig import emulated_drives, hub_with_drives
from hypothesis import given
from hypothesis import strategies as st

from conftest import lead_hil, project_env
from core import description
from core.config import ConfigError, Section
from core.drivers.cia402 import SHUTDOWN, DriveError
from core.drives import DifferentialDrives, DriveStatus, WheelGeometry
from firmware_emulators.cia402 import EDS_PATH
from hil.canbus.hub import CanHub, Corrupt, Drop, NodeState, bus_config

GEOMETRY = WheelGeometry.from_description(description.load())
CYCLE = 0.02  # the core's control period (50 Hz, robot.toml)


def test_geometry_comes_from_the_robot_description() -> None:
    d = description.load()
    expected = WheelGeometry(d.base.wheel_radius, d.base.track_width, d.base.gear_ratio,
                             d.motor.encoder_counts)
    assert expected == GEOMETRY


@given(st.floats(-1.5, 1.5), st.floats(-2.0, 2.0))
def test_wheel_speeds_invert_to_v_and_omega(v: float, omega: float) -> None:
    left, right = GEOMETRY.wheel_speeds(v, omega)
    r, b = GEOMETRY.wheel_radius, GEOMETRY.track_width
    assert r * (left + right) / 2 == pytest.approx(v, abs=1e-9)
    assert r * (right - left) / b == pytest.approx(omega, abs=1e-9)
    counts = GEOMETRY.counts_per_s(left)
    assert abs(GEOMETRY.wheel_rad_s(counts) - left) <= GEOMETRY.wheel_rad_s(1)  # one increment/s


def test_one_metre_per_second_in_increments() -> None:
    # 1 m/s on a 13-inch wheel: 1/0.1651 rad/s, x10 at the motor, x262144/(2 pi) increments
    assert GEOMETRY.counts_per_s(1 / 0.1651) == round(10 * 262144 / (2 * math.pi * 0.1651))


class Core:
    """Runs control cycles on the core's own clock (k x 20 ms), paced for the emulator's real time."""

    def __init__(self, drives: DifferentialDrives) -> None:
        self.drives = drives
        self.t = 0.0

    def run(self, seconds: float, v: float = 0.0, omega: float = 0.0) -> DriveStatus:
        status = self.drives.status()
        for _ in range(round(seconds / CYCLE)):
            self.t += CYCLE
            status = self.drives.cycle(self.t, v, omega)
            time.sleep(CYCLE)
        return status


def open_drives(options: dict[str, object], sync_period: float = 0.2) -> DifferentialDrives:
    """Looser than on the robot: the emulator is a Python process on a shared, loaded CI machine, and
    the tests pause between their cycles (the drives' SYNC watchdog: 5 x `sync_period`)."""
    network = canopen.Network(can.Bus(**options))
    network.connect()
    return DifferentialDrives(network, EDS_PATH, GEOMETRY, heartbeat_timeout=0.3, feedback_cycles=10,
                              sdo_timeout=5.0, cycle=sync_period)


@pytest.fixture
def rig() -> Iterator[tuple[CanHub, Core]]:
    with hub_with_drives("1,2") as hub:
        drives = open_drives(bus_config(hub.port))
        try:
            drives.start(0.0)
            yield hub, Core(drives)
        finally:
            drives.close()


def statusword(drives: DifferentialDrives, node: int) -> str:
    from core.drivers.cia402 import state_name

    client = drives.left if node == 1 else drives.right
    return state_name(client.statusword())


def wait_state(drives: DifferentialDrives, node: int, state: str, timeout: float = 2.0) -> str:
    end = time.monotonic() + timeout
    seen = statusword(drives, node)
    while seen != state and time.monotonic() < end:
        time.sleep(0.02)
        seen = statusword(drives, node)
    return seen


@pytest.mark.slow
def test_drives_follow_v_omega_and_stop_safely(rig: tuple[CanHub, Core]) -> None:
    _, core = rig
    status = core.run(0.6, v=0.5, omega=0.4)
    left, right = GEOMETRY.wheel_speeds(0.5, 0.4)
    assert status.ok and status.fault is None
    assert status.left_speed == pytest.approx(left, rel=0.02)
    assert status.right_speed == pytest.approx(right, rel=0.02)
    assert status.right.velocity < 0 < status.left.velocity  # the right motor is mirrored

    # TPDO2, sampled at the same SYNC on both drives: the wheels turn through angles in the ratio of
    # their speeds; at a steady speed the torque stays far below rated
    def settled() -> DriveStatus:
        time.sleep(0.05)  # no SYNC meanwhile: both drives' last TPDOs answer the same SYNC
        return core.drives.status()

    status = settled()
    core.run(0.2, v=0.5, omega=0.4)
    later = settled()
    turned_left = later.left.position - status.left.position
    turned_right = -(later.right.position - status.right.position)
    assert turned_left > 0 and turned_left / turned_right == pytest.approx(left / right, rel=0.03)
    assert abs(later.left.torque) < 100  # thousandths of rated
    core.drives.stop()
    for node in (1, 2):
        assert wait_state(core.drives, node, "SWITCH ON DISABLED") == "SWITCH ON DISABLED"


# drive settings that make the next speed step a fault, and the EMCY it gives
FAULTS = {
    "following error": ({0x2001: 100, 0x2002: 1}, "drive 1: EMCY 0x8611 (following error)"),
    "over-current": ({0x2001: 0xFFFFFFFF, 0x6073: 5, 0x2003: 5},
                     "drive 1: EMCY 0x2310 (continuous over-current)"),
}


@pytest.mark.slow
@pytest.mark.parametrize("fault", FAULTS)
def test_emcy_quick_stops_both_and_recovers(rig: tuple[CanHub, Core], fault: str) -> None:
    _, core = rig
    core.run(0.2, v=0.3)
    settings, report = FAULTS[fault]
    for index, value in settings.items():
        core.drives.left.node.sdo[index].raw = value
    status = core.run(0.3, v=1.0)
    assert not status.ok
    assert status.fault is not None and report in status.fault
    assert wait_state(core.drives, 1, "FAULT") == "FAULT"
    assert wait_state(core.drives, 2, "SWITCH ON DISABLED") == "SWITCH ON DISABLED"  # quick-stopped
    # a drive that refuses a transition: the error names the state it is in
    with pytest.raises(DriveError, match="drive 1: 'shutdown' refused: expected READY TO SWITCH ON, "
                                         "drive is in FAULT"):
        core.drives.left.command(SHUTDOWN, "READY TO SWITCH ON")
    with pytest.raises(DriveError,
                       match=r"drive 1: in FAULT \(0x603F = 0x(8611|2310)\); fault reset not allowed"):
        core.drives.left.enable(reset_fault=False)
    core.drives.left.node.sdo[0x2001].raw = 2_000_000
    core.drives.left.node.sdo[0x6073].raw = 3460
    core.drives.recover(core.t)
    status = core.run(0.3, v=0.3)
    assert status.ok and status.fault is None


@pytest.mark.slow
def test_silent_drive_quick_stops_both(rig: tuple[CanHub, Core]) -> None:
    hub, core = rig
    core.run(0.2, v=0.3)
    hub.add_fault(Drop(), match=lambda _s, can_id, _d: can_id == 0x702, count=None)  # its heartbeat
    status = core.run(0.5, v=0.3)
    assert status.fault is not None and re.match(r"drive 2: no heartbeat for 0\.3\d\d s", status.fault)
    assert wait_state(core.drives, 1, "SWITCH ON DISABLED") == "SWITCH ON DISABLED"
    assert wait_state(core.drives, 2, "SWITCH ON DISABLED") == "SWITCH ON DISABLED"
    hub.clear_faults()
    core.drives.recover(core.t)
    assert core.run(0.2, v=0.3).ok


@pytest.mark.slow
def test_corrupted_feedback_quick_stops_both(rig: tuple[CanHub, Core]) -> None:
    hub, core = rig
    core.run(0.2, v=0.3)
    hub.add_fault(Corrupt(), match=lambda _s, can_id, _d: can_id == 0x181, count=None)  # TPDO1 of drive 1
    status = core.run(0.4, v=0.3)
    assert status.fault == "drive 1: no TPDO feedback for 11 cycles"
    assert wait_state(core.drives, 2, "SWITCH ON DISABLED") == "SWITCH ON DISABLED"
    assert wait_state(core.drives, 1, "SWITCH ON DISABLED") == "SWITCH ON DISABLED"
    hub.clear_faults()
    core.drives.recover(core.t)
    assert core.run(0.2, v=0.3).ok


@pytest.mark.slow
def test_bus_off_of_the_drives_node_is_a_safe_stop(rig: tuple[CanHub, Core]) -> None:
    hub, core = rig
    core.run(0.2, v=0.3)
    node = hub.client_sending(0x701)
    assert node is not None
    hub.set_node_state(node, NodeState.BUS_OFF)
    status = core.run(0.5, v=0.3)
    assert status.fault is not None and not status.ok
    assert re.match(r"drive [12]: no (heartbeat|TPDO feedback)", status.fault)
    hub.set_node_state(node, NodeState.ERROR_ACTIVE)
    core.run(0.1)  # the drives, back on the bus, receive the quick stop
    assert wait_state(core.drives, 1, "SWITCH ON DISABLED") == "SWITCH ON DISABLED"
    core.drives.recover(core.t)
    assert core.run(0.2, v=0.3).ok


@pytest.mark.slow
def test_drives_that_lose_the_sync_stop_by_themselves_and_latch_it() -> None:
    """The core gone (crashed, its bus cut): no command will come; each drive's watchdog on the SYNC
    (5 x 0x1006) trips its own fault, EMCY 0x8100, and it stops without one."""
    with hub_with_drives("1,2") as hub:
        drives = open_drives(bus_config(hub.port), sync_period=CYCLE)
        try:
            drives.start(0.0)
            core = Core(drives)
            assert core.run(0.3, v=0.3).ok
            time.sleep(0.5)  # the core stops cycling: no SYNC for 25 periods
            for node in (1, 2):
                assert wait_state(drives, node, "FAULT") == "FAULT"
            client = drives.left
            assert int(client.node.sdo[0x603F].raw) == 0x8100
            drives.recover(core.t)
            assert core.run(0.2, v=0.3).ok
        finally:
            drives.close()


def test_bus_and_settings_come_from_configuration(tmp_path: Path) -> None:
    with CanHub() as hub:
        cfg = tmp_path / "drives.toml"
        cfg.write_text(f'[drives]\neds = "{EDS_PATH}"\nheartbeat_ms = 40\nsdo_timeout = 2.5\n'
                       f'[drives.can]\ninterface = "socketcand"\nhost = "127.0.0.1"\nport = {hub.port}\n'
                       'channel = "can0"\n')
        drives = DifferentialDrives.from_config(Section.load(cfg).table("drives"), description.load())
        try:
            assert drives.heartbeat_ms == 40 and drives.geometry == GEOMETRY
            assert drives.left.node.sdo.RESPONSE_TIMEOUT == drives.right.node.sdo.RESPONSE_TIMEOUT == 2.5
            assert drives.network.bus.channel_info.startswith("socketcand on can0@127.0.0.1")
        finally:
            drives.close()
        cfg.write_text(f'[drives]\neds = "{EDS_PATH}"\nleft_nod = 3\n[drives.can]\ninterface = "virtual"\n')
        with pytest.raises(ConfigError, match=r"drives\.left_nod: unknown key"):
            DifferentialDrives.from_config(Section.load(cfg).table("drives"), description.load()).close()
        cfg.write_text(f'[drives]\neds = "{EDS_PATH}"\n[drives.can]\ninterface = "nosuchbus"\n')
        with pytest.raises(ConfigError, match=r"drives\.can: cannot open the CAN bus"):
            DifferentialDrives.from_config(Section.load(cfg).table("drives"), description.load())


@pytest.mark.slow
def test_through_a_usb_can_adapter_on_a_pty(tmp_path: Path) -> None:
    """All separate processes: `lead-hil can-hub --slcan`, the drives, and the core on python-can slcan."""
    link = tmp_path / "ttyCAN"
    hub = subprocess.Popen(lead_hil("can-hub", "--slcan", str(link)), env=project_env(),
                           stdout=subprocess.PIPE, text=True)
    try:
        assert hub.stdout is not None
        port = int(re.findall(r":(\d+)$", hub.stdout.readline().strip())[0])
        hub.stdout.readline()  # python-can options
        assert "slcan adapter on" in hub.stdout.readline()
        with emulated_drives(bus_config(port)):
            time.sleep(0.2)  # the drives' power-on boot (the hub's recorder is in another process)
            drives = open_drives({"interface": "slcan", "channel": str(link), "bitrate": 1_000_000,
                                  "sleep_after_open": 0})
            try:
                drives.start(0.0)
                core = Core(drives)
                status = core.run(0.4, v=-0.4, omega=0.0)
                assert status.ok
                assert status.left_speed == pytest.approx(-0.4 / GEOMETRY.wheel_radius, rel=0.02)
                assert status.right_speed == pytest.approx(-0.4 / GEOMETRY.wheel_radius, rel=0.02)
                drives.stop()
                assert wait_state(drives, 2, "SWITCH ON DISABLED") == "SWITCH ON DISABLED"
            finally:
                drives.close()
    finally:
        hub.terminate()
        assert hub.wait(10) == 0


@pytest.mark.parametrize(("options", "says"), [("{bad", "Expecting property name"),
                                               ('{"interface": "nosuch"}', "cannot open the bus")])
def test_emulator_cli_rejects_bad_bus_options(options: str, says: str) -> None:
    done = subprocess.run(lead_hil("emulate", "drives", "--can", options), env=project_env(),
                          capture_output=True, text=True, timeout=30)
    assert done.returncode == 2 and says in done.stderr and "Traceback" not in done.stderr
