"""The StarGazer (HLD1) on the robot's top, reading the ceiling's landmarks: a serial line
(docs/robot-sensors.md)."""

from __future__ import annotations

from typing import Any

from core.config import Section
from core.drivers.stargazer import LandmarkMap
from core.protocols import stargazer as sg
from firmware_emulators.stargazer import StarGazer, StarGazerTruth
from hil.devices.base import Build, Device, DeviceSpec
from hil.faults.fault import Fault
from hil.faults.kind import FaultKind, Param
from hil.stream_hosts import SocketHost, write_to_pty
from pybullet_world import truth

NAME = "stargazer"


def pose_truth(t: truth.PoseTruth) -> StarGazerTruth:
    """The robot's pose, at the height of the StarGazer's optical centre."""
    return StarGazerTruth(t.x, t.y, t.yaw, float(t.stargazer[2]))


class CameraFaults:
    """The StarGazer's own faults, acted on its emulator: a blinded camera, a landmark misread."""

    def __init__(self, device: StarGazer) -> None:
        self.device = device

    def start(self, f: Fault) -> None:
        if f.kind == "stargazer.deadzone":
            self.device.blinded = True
        else:
            self.device.misread_id = int(f.params["id"])

    def end(self, f: Fault) -> None:
        if f.kind == "stargazer.deadzone":
            self.device.blinded = False
        else:
            self.device.misread_id = None


class Stargazer(Device):
    name = NAME
    stream = NAME
    seed_offset = 3
    core_model = "hld1"
    fault_kinds = (
        FaultKind("stargazer.deadzone", "no landmark in view (a covered lens, glare): DeadZone", (NAME,),
                  needs_duration=True),
        FaultKind("stargazer.misread", "every landmark read as another one's id", (NAME,),
                  (Param("id", 1, 0, 0xFFFF, help="the id it reads"),), needs_duration=True),
    )

    def options(self, sec: Section) -> dict[str, Any]:
        # Decision: 0 by default. A missed CalcStop is answered by the driver's own wall-clock retry, and
        # while a host waits on the wall a lockstep rig cannot tell whether to run time: not reproducible.
        # The retry is tested in tests/test_stargazer.py (the driver against `lead-hil emulate stargazer`).
        return {"missed_calc_stops": sec.integer("missed_calc_stops", 0, min=0, max=10)}

    def build(self, b: Build, spec: DeviceSpec) -> None:
        marks = LandmarkMap.load()
        mount = b.desc.stargazer.xyz
        device = StarGazer(list(marks.landmarks.values()), mount_xy=(float(mount[0]), float(mount[1])),
                           seed=b.seed + self.seed_offset,
                           missed_calc_stops=spec.options["missed_calc_stops"])
        w, tr = b.world, b.truth
        b.actors[NAME, NAME] = CameraFaults(device)
        b.serial(NAME, device, lambda: pose_truth(tr.get("pose", w.pose)))

    def core_section(self, spec: DeviceSpec, where: Any, lockstep: bool) -> tuple[str, dict[str, Any]]:
        key, table = super().core_section(spec, where, lockstep)
        if spec.emulated and lockstep:
            # lockstep start-up runs device time slower than the wall (hil.coreside.startup): SetEnd's
            # 2.5 s of device time need more than the default 100 reads of 0.05 s
            table["reply_reads"] = 2000
            table["byte_gap"] = 0.0  # the emulator takes bytes at any rate (time stands still)
        return key, table

    def start_stream(self, where: str, mode: Any = None) -> SocketHost | None:
        write_to_pty(where, sg.command("CalcStart"))
        return None


DEVICE = Stargazer()
