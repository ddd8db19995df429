"""The two CiA 402 servo drives on CAN (docs/can.md): emulated as in-process nodes of the rig's hub (the rig
decides every frame's bus time), or a real bus that the rig may join as a listener and record.

Decision: the right drive is mounted mirrored, so its motor's positive direction drives the right wheel
backwards.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from core.config import Section
from core.eds_file import CAN_BITRATES
from firmware_emulators.can_device import CanFrame
from firmware_emulators.cia402 import EDS_PATH, Cia402Drive, MotorParams
from hil.canbus.hub import BusFrame, CanHub, Fate, LocalNode, bus_config
from hil.canbus.listener import SHARED, BusListener
from hil.canbus.scripted_master import ScriptedMaster
from hil.devices.base import Build, Device, DeviceSpec
from hil.faults.can import SIDES, CanFaults, DriveOnBus
from hil.recording.reader import Frame, Recording
from hil.recording.replay_device import NS
from hil.recording.writer import Records
from hil.truth_cache import TruthCache
from pybullet_world import truth

NAME = "drives"
NODES = (1, 2)  # left, right (docs/can.md)
LOCKSTEP_SDO_TIMEOUT = 10.0  # s of wall clock: the core's wait for an SDO reply in a lockstep rig
LOCKSTEP_FEEDBACK_WAIT = 1.0  # s of wall clock: a cycle's wait for the answers to the last SYNC


def drive_loads(t: truth.WheelsTruth) -> tuple[float, float]:
    """Torque the world applies to each drive's wheel, along the drive's positive direction (N m): the
    world's `load` is what the ground opposes to the wheel's forward torque."""
    return -t.left.load, t.right.load


def wheel_torques(left_drive: float, right_drive: float) -> tuple[float, float]:
    """Each drive's wheel torque (its own sign) -> the world's forward torque per wheel."""
    return left_drive, -right_drive


def drive_inputs(wheels: Any) -> tuple[tuple[float, float], tuple[float, float]]:
    """(speed, load) for the left and the right drive, each in its own motor's sign."""
    left_load, right_load = drive_loads(wheels)
    return (wheels.left.speed, left_load), (-wheels.right.speed, right_load)


class CanRecording:
    """Hub observer -> the recorder: every frame on the wire at its bus time (the end of its frame, as a
    controller stamps it), with its wire time; a corrupted frame is recorded as the error frame it was."""

    def __init__(self, recorder: Records) -> None:
        self.recorder = recorder

    def record(self, f: BusFrame) -> None:
        if f.fate in (Fate.RELAYED, Fate.CORRUPTED):
            self.recorder.can(f.end, f.can_id, b"" if f.error else f.data, is_extended_id=f.extended,
                              is_error_frame=f.error, wire_time=f.end - f.start)


@dataclass
class DriveNode:
    """One CiA 402 drive on the hub (an in-process node: the rig decides every frame's bus time)."""

    drive: Cia402Drive
    node: LocalNode

    def step(self, t: float, wheel_speed: float, load: float) -> None:
        """Frames delivered by t in, the world's wheel state in, its frames out onto the bus.

        The world is the physics: the motor model's speed is set to the wheel's (times the gear ratio)
        before each step, so drive and world never drift apart; the world's load acts between steps."""
        rx = [CanFrame(f.end, f.can_id, f.data) for f in self.node.receive(t) if not f.error]
        self.drive.set_truth(load)
        self.drive.motor.omega = wheel_speed * self.drive.params.gear_ratio
        for f in self.drive.step(t, rx):
            self.node.send(f.t, f.can_id, f.data)

    def wheel_torque(self) -> float:
        return self.drive.truth().torque


class DriveBus:
    """The hub with both drives (and, with no core, the scripted master), stepped with the world."""

    nodes = NODES

    def __init__(self, hub: CanHub, drives: list[DriveNode], master: ScriptedMaster | None, world: Any,
                 cache: TruthCache) -> None:
        self.hub, self.drives, self.master, self.world, self.cache = hub, drives, master, world, cache

    def step(self, t: float) -> None:
        """The scripted master's frames, the bus, both drives with the world's wheel state, the bus again;
        the drives' torques go to the world's wheels."""
        if self.master is not None:
            self.master.step(t)
        self.hub.run_bus()
        inputs = drive_inputs(self.cache.get("wheels", self.world.wheels))
        for dn, (speed, load) in zip(self.drives, inputs, strict=True):
            dn.step(t, speed, load)
        self.hub.run_bus()
        self.world.robot.set_wheel_torques(*wheel_torques(*(dn.wheel_torque() for dn in self.drives)))
        self.world.robot.set_wheel_brakes(*(dn.drive.truth().brake for dn in self.drives))


class ReplayNode:
    """One drive's recorded frames, each handed to the bus at its recorded start once the master has put
    as many frames on the bus as before it in the recording. One per drive, as the recorded rig had:
    each receives the other's frames, so the bus delivers to in-process nodes at the same times."""

    def __init__(self, node: LocalNode, number: int, frames: list[Frame]) -> None:
        self.node = node
        self._out: list[tuple[int, Frame]] = []
        master = 0
        for f in frames:
            if not f.from_node:
                master += 1
            elif f.can_id & 0x7F == number:
                self._out.append((master, f))
        self.master_seen = 0
        self._i = 0

    def record(self, f: BusFrame) -> None:  # a hub recorder: counts the master's frames on the bus
        if f.fate == Fate.RELAYED and not Frame(f.end, 0.0, f.can_id, f.data).from_node:
            self.master_seen += 1

    def _next(self) -> float | None:
        if self._i < len(self._out) and self._out[self._i][0] <= self.master_seen:
            f = self._out[self._i][1]
            return f.end - f.wire_time
        return None

    def step(self, t: float) -> None:
        """The frames due by t (a world step or a delivery, when the recorded drives stepped), each
        handed in at its recorded start."""
        self.node.receive(t)  # what the master sent is only counted
        while (start := self._next()) is not None and start <= t + NS:
            f = self._out[self._i][1]
            self.node.send(t if abs(start - t) <= NS else start, f.can_id, f.data)
            self._i += 1


class ReplayBus:
    """The hub with the recorded drives' frames."""

    nodes = NODES

    def __init__(self, hub: CanHub, replayed: list[ReplayNode]) -> None:
        self.hub, self.replayed = hub, replayed

    def step(self, t: float) -> None:
        self.hub.run_bus()
        for node in self.replayed:
            node.step(t)
        self.hub.run_bus()


class Drives(Device):
    name = NAME
    serial_line = False  # a CAN bus (the can.* and drive.* faults)

    def real(self, sec: Section) -> DeviceSpec:
        can = sec.table("can")
        options = {k: can.raw(k) for k in list(can.keys())}
        interface = can.text("interface")  # python-can needs at least the interface
        record = sec.flag("record", False)
        if record and interface not in SHARED:
            raise sec.error("record", f"a {interface} bus is the core's alone; only "
                                      f"{', '.join(SHARED)} buses can be listened to")
        return DeviceSpec(NAME, False, options, {"record": record})

    def options(self, sec: Section) -> dict[str, Any]:
        return {"bitrate": sec.integer("bitrate", 1_000_000, min=CAN_BITRATES[0], max=CAN_BITRATES[1])}

    def _hub(self, b: Build, spec: DeviceSpec) -> CanHub:
        hub = CanHub(0, bitrate=int(spec.options["bitrate"]), clock=b.now, stepped=True)
        hub.add_recorder(CanRecording(b.recorder))
        b.where[NAME] = bus_config(hub.port)
        return hub

    def build(self, b: Build, spec: DeviceSpec) -> None:
        d = b.desc
        hub = self._hub(b, spec)
        params = MotorParams(rated_power=d.motor.rated_power, rated_torque=d.motor.rated_torque,
                             peak_torque=d.motor.peak_torque, max_speed_rpm=d.motor.max_speed_rpm,
                             encoder_counts=d.motor.encoder_counts, gear_ratio=d.base.gear_ratio)
        drives = [DriveNode(Cia402Drive(n, params), hub.attach()) for n in NODES]
        master = None
        if b.scripted:  # no core: a scripted master drives them
            master = ScriptedMaster(hub.attach(), b.drive_command, period=b.period, nodes=NODES,
                                    wheel_radius=d.base.wheel_radius, track_width=d.base.track_width,
                                    gear_ratio=d.base.gear_ratio, counts=d.motor.encoder_counts)
        b.bus = DriveBus(hub, drives, master, b.world, b.truth)
        on_bus = {side: DriveOnBus(n, dn.node.number, dn.drive) for side, n, dn in zip(SIDES, NODES, drives,
                                                                                        strict=True)}
        faults = CanFaults(hub, on_bus, np.random.default_rng((b.seed, 0xCA)))
        b.actors |= {("can", "bus"): faults} | {(family, side): faults for family in ("can", "drive")
                                                for side in SIDES}

    def build_real(self, b: Build, spec: DeviceSpec) -> None:
        if spec.options["record"]:
            assert isinstance(spec.where, dict)
            b.listener = BusListener(spec.where, b.recorder, b.now)

    def replay(self, b: Build, spec: DeviceSpec, rec: Recording) -> None:
        hub = self._hub(b, spec)
        replayed = []
        for number in NODES:
            node = ReplayNode(hub.attach(), number, rec.can)
            hub.add_recorder(node)
            replayed.append(node)
        b.bus = ReplayBus(hub, replayed)

    def core_section(self, spec: DeviceSpec, where: Any, lockstep: bool) -> tuple[str, dict[str, Any]]:
        table = {"eds": str(EDS_PATH), "left_node": NODES[0], "right_node": NODES[1], "can": where}
        if lockstep:
            # a drive's SDO reply comes when the rig has stepped to it: a loaded host held it past the
            # core's 0.5 s default, and canopen's second request changed the frames on the bus
            table["sdo_timeout"] = LOCKSTEP_SDO_TIMEOUT
            # the answers to a SYNC are on the core's socket before the next cycle's sensor bytes, taken
            # in whenever its CAN thread is scheduled: each cycle waits for them (docs/core-app.md)
            table["feedback_wait"] = LOCKSTEP_FEEDBACK_WAIT
        return NAME, table


DEVICE = Drives()
