"""The Xsens MTi in the handle: Xbus on a serial line (docs/protocols/)."""

from __future__ import annotations

from typing import Any

import numpy as np

from core.config import Section
from core.rotations import matrix_to_quat
from firmware_emulators.imu_model import ImuTruth as MtiTruth
from firmware_emulators.mti import MODELS, MtiEmulator
from hil.devices.base import Build, Device, DeviceSpec, serial_path
from hil.faults.fault import Fault
from hil.faults.kind import FaultKind, Param
from hil.faults.sensor import SensorFaults
from pybullet_world import truth

NAME = "mti"
DEFAULT_MODEL = "mti-1g"


def imu_truth(t: truth.ImuTruth) -> MtiTruth:
    """Decision: the MTi's global frame G is the world's (z up, gravity along -z), so its orientation is
    the IMU -> world rotation."""
    f, w = t.specific_force, t.angular_rate
    q = matrix_to_quat([float(v) for v in np.asarray(t.rotation).ravel()])
    return MtiTruth((float(f[0]), float(f[1]), float(f[2])), (float(w[0]), float(w[1]), float(w[2])),
                    (float(q[0]), float(q[1]), float(q[2]), float(q[3])))


AXES = ("x", "y", "z")
FAULT_KINDS = (
    FaultKind("mti.bias", "a step in the gyroscope's (and accelerometer's) bias on one axis", (NAME,),
              (Param("axis", "z", choices=AXES), Param("gyr", 0.05, -5.0, 5.0, help="rad/s"),
               Param("acc", 0.0, -50.0, 50.0, help="m/s^2")), needs_duration=True),
    FaultKind("mti.saturate", "a shock beyond the sensors' range on one axis (the model clips it)", (NAME,),
              (Param("axis", "x", choices=AXES), Param("acc", 200.0, -2000.0, 2000.0, help="m/s^2"),
               Param("gyr", 0.0, -100.0, 100.0, help="rad/s")), needs_duration=True),
    FaultKind("mti.reset", "the MTi reboots in measurement (WakeUp, then its stored configuration)", (NAME,)),
)


def _add(v: tuple[float, float, float], axis: str, amount: float) -> tuple[float, float, float]:
    out = list(v)
    out[AXES.index(axis)] += amount
    return (out[0], out[1], out[2])


def faulty(t: MtiTruth, f: Fault) -> MtiTruth:
    """What the housing's sensors read under a bias step or a shock (both add to one axis)."""
    axis = str(f.params["axis"])
    return MtiTruth(_add(t.specific_force, axis, float(f.params["acc"])),
                    _add(t.angular_rate, axis, float(f.params["gyr"])), t.orientation)


class Mti(Device):
    name = NAME
    stream = "imu"
    seed_offset = 0
    fault_kinds = FAULT_KINDS

    def options(self, sec: Section) -> dict[str, Any]:
        return {"model": sec.text("model", DEFAULT_MODEL, choices=tuple(MODELS))}

    def build(self, b: Build, spec: DeviceSpec) -> None:
        w, tr = b.world, b.truth
        emulator = MtiEmulator(spec.options["model"], seed=b.seed + self.seed_offset)
        faults = SensorFaults(faulty, lambda f: emulator.reset(b.now()))
        b.actors[NAME, NAME] = faults
        b.serial(NAME, emulator, faults.wrap(lambda: imu_truth(tr.get("imu", w.imu))))

    def core_section(self, spec: DeviceSpec, where: Any, lockstep: bool) -> tuple[str, dict[str, Any]]:
        model = spec.options.get("model", DEFAULT_MODEL) if spec.emulated else DEFAULT_MODEL
        return "imu", {"model": model, "port": serial_path(NAME, where)}


DEVICE = Mti()
