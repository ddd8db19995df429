"""Hagisonic StarGazer firmware (1-ID, "Alone" mode): ceiling landmarks seen from below, 10 Hz poses.

Truth is the robot's pose in the world and the sensor's height; the emulator finds the landmark in
view from the map it was built with (the landmarks as they really hang, which may differ from the map
the robot is configured with), and reports the sensor's pose against it with noise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from core.protocols import stargazer as sg
from core.protocols.stargazer import Message, Pose
from core.protocols.stream import DecodeStats
from firmware_emulators.rx_timeout import TimedReceiver
from firmware_emulators.serial_device import Emission


class CeilingLandmark(Protocol):
    """A landmark as it hangs: id, centre (m, world frame) and yaw (rad)."""

    @property
    def id(self) -> int: ...
    @property
    def x(self) -> float: ...
    @property
    def y(self) -> float: ...
    @property
    def z(self) -> float: ...
    @property
    def yaw(self) -> float: ...


@dataclass(frozen=True)
class StarGazerTruth:
    x: float  # robot position (m, world frame)
    y: float
    heading: float  # rad, counter-clockwise from the world's x axis
    sensor_height: float  # m above the floor


PARAMETERS = {"Version": "SG-1.0-lead-hil", "IDNum": "4", "RefID": "2", "HeightFix": "No",
              "MarkHeight": "2400", "MarkType": "HLD1L", "MarkMode": "Alone", "BaudRate": "115200"}
COMMANDS = ("CalcStart", "CalcStop", "HeightCalc", "MapMode", "SetEnd", "Reset")


class StarGazer:
    """Stepped StarGazer. While calculating it sends one result (a pose or DeadZone) every 100 ms."""

    baudrate = 115200
    period = 0.1

    def __init__(self, landmarks: Sequence[CeilingLandmark], *, mount_xy: tuple[float, float] = (0.0, 0.0),
                 fov_half_angle: float = math.radians(30.0), position_sigma_cm: float = 1.0,
                 angle_sigma_deg: float = 0.5, update_delay: float = 2.5, missed_calc_stops: int = 1,
                 seed: int = 0) -> None:
        """`fov_half_angle`: a landmark is in view within this angle of the vertical (unverified figure).
        `update_delay`: SetEnd's `~!ParameterUpdate`` comes this long after (2-3 s per the guide).
        `missed_calc_stops`: CalcStops ignored while calculating (the guide: repeat until acknowledged)."""
        self.landmarks = list(landmarks)
        self.mount_xy = mount_xy
        self.fov_half_angle = fov_half_angle
        self.position_sigma_cm = position_sigma_cm
        self.angle_sigma_deg = angle_sigma_deg
        self.update_delay = update_delay
        self.missed_calc_stops = missed_calc_stops
        self._rng = np.random.default_rng(seed)
        # Hosts write to a StarGazer a byte at a time, up to 1 s apart (the driver's byte_gap): its
        # half frame waits longer than the others'.
        self._decoder = TimedReceiver(sg.StarGazerDecoder(), timeout=2.0)
        self.params = dict(PARAMETERS)
        self._staged: dict[str, str] = {}
        self._truth = StarGazerTruth(0.0, 0.0, 0.0, 0.0)
        self._calculating = False
        self._height_calc = 0  # results of a height calculation still to send
        self._next_result: float | None = None
        self._update_at: float | None = None
        self._stops_to_miss = 0
        self.ignored = 0  # commands or parameters the firmware does not know
        self.blinded = False  # the camera sees no landmark (a covered lens, glare): DeadZone
        self.misread_id: int | None = None  # every landmark read as this id (a damaged or wrong mark)

    @property
    def command_stats(self) -> DecodeStats:
        return self._decoder.stats

    def set_truth(self, truth: StarGazerTruth) -> None:
        self._truth = truth

    def next_event(self) -> float | None:
        return min((t for t in (self._next_result, self._update_at) if t is not None), default=None)

    # ------------------------------------------------------------ what the camera sees

    def _in_view(self) -> tuple[CeilingLandmark, float, float, float] | None:
        """The landmark nearest the optical axis, and the sensor's position (m) and heading against it."""
        tr = self._truth
        c, s = math.cos(tr.heading), math.sin(tr.heading)
        sx = tr.x + c * self.mount_xy[0] - s * self.mount_xy[1]
        sy = tr.y + s * self.mount_xy[0] + c * self.mount_xy[1]
        best = None
        for lm in self.landmarks:
            up = lm.z - tr.sensor_height
            off = math.hypot(lm.x - sx, lm.y - sy)
            if up > 0 and math.atan2(off, up) <= self.fov_half_angle and (best is None or off < best[0]):
                best = (off, lm)
        if best is None:
            return None
        lm = best[1]
        cl, sl = math.cos(lm.yaw), math.sin(lm.yaw)
        dx, dy = sx - lm.x, sy - lm.y
        return lm, cl * dx + sl * dy, -sl * dx + cl * dy, tr.heading - lm.yaw

    def _result(self, mode: str) -> bytes:
        seen = None if self.blinded else self._in_view()
        if seen is None:
            return sg.DEAD_ZONE.encode()
        lm, x, y, heading = seen
        n = self._rng.normal(0.0, 1.0, 3)
        angle = -math.degrees(heading) + n[2] * self.angle_sigma_deg  # the firmware's sign: see the codec
        angle = (angle + 180.0) % 360.0 - 180.0
        z = (lm.z - self._truth.sensor_height) * 100.0
        mark = lm.id if self.misread_id is None else self.misread_id
        return Pose(mark, angle, x * 100.0 + n[0] * self.position_sigma_cm,
                    y * 100.0 + n[1] * self.position_sigma_cm, z, mode).encode()

    # ------------------------------------------------------------ the device

    def step(self, t: float, rx: bytes) -> list[Emission]:
        out: list[Emission] = []
        if self._update_at is not None and self._update_at <= t:
            out.append(Emission(self._update_at, sg.PARAMETER_UPDATE.encode()))
            self._update_at = None
        while self._next_result is not None and self._next_result <= t:
            out.append(self._emit_result())
        for frame in self._decoder.feed(t, rx):
            if isinstance(frame, Message) and frame.kind in "@#":
                out += [Emission(t, b) for b in self._answer(frame, t)]
            else:
                self.ignored += 1
        return out

    def _emit_result(self) -> Emission:
        assert self._next_result is not None
        t = self._next_result
        if self._height_calc:
            self._height_calc -= 1
            data = self._result("Z")
            if not self._height_calc:  # done: the measured height (mm) becomes MarkHeight
                seen = self._in_view()
                if seen is not None:
                    self.params["MarkHeight"] = str(round((seen[0].z - self._truth.sensor_height) * 1000))
                self._update_at = t
                self._next_result = None
                return Emission(t, data)
        else:
            data = self._result("I")
        self._next_result = t + self.period
        return Emission(t, data)

    def _answer(self, msg: Message, t: float) -> list[bytes]:
        if msg.kind == "@":
            if msg.name not in self.params or msg.fields:
                self.ignored += 1
                return []
            return [msg.ack().encode(), Message("$", msg.name, (self.params[msg.name],)).encode()]
        if msg.name in self.params:
            if len(msg.fields) != 1:
                self.ignored += 1
                return []
            self._staged[msg.name] = msg.fields[0]
            return [msg.ack().encode()]
        if msg.name not in COMMANDS:
            self.ignored += 1
            return []
        if msg.name == "CalcStop":
            if self._calculating and self._stops_to_miss > 0:
                self._stops_to_miss -= 1
                return []
            self._calculating = False
            self._height_calc = 0
            self._next_result = None
        elif msg.name == "CalcStart":
            if not self._calculating:
                self._next_result = t + self.period
            self._calculating = True
            self._stops_to_miss = self.missed_calc_stops
        elif msg.name == "HeightCalc":
            self._calculating = True
            self._height_calc = 10
            self._next_result = t + self.period
        elif msg.name == "SetEnd":
            self.params.update(self._staged)
            self._staged.clear()
            self._update_at = t + self.update_delay
        elif msg.name == "Reset":
            self.params = dict(PARAMETERS)
            self._staged.clear()
            self._calculating = False
            self._next_result = None
        return [msg.ack().encode()]
