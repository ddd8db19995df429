"""The Xsens MTi in the handle: Xbus on a serial line (docs/protocols/)."""

from __future__ import annotations

from typing import Any

import numpy as np

from core.config import Section
from core.rotations import matrix_to_quat
from firmware_emulators.imu_model import ImuTruth as MtiTruth
from firmware_emulators.mti import MODELS, MtiEmulator
from hil.devices.base import Build, Device, DeviceSpec, serial_path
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


class Mti(Device):
    name = NAME
    seed_offset = 0

    def options(self, sec: Section) -> dict[str, Any]:
        return {"model": sec.text("model", DEFAULT_MODEL, choices=tuple(MODELS))}

    def build(self, b: Build, spec: DeviceSpec) -> None:
        w, tr = b.world, b.truth
        b.serial(NAME, MtiEmulator(spec.options["model"], seed=b.seed + self.seed_offset),
                 lambda: imu_truth(tr.get("imu", w.imu)))

    def core_section(self, spec: DeviceSpec, where: Any, lockstep: bool) -> tuple[str, dict[str, Any]]:
        model = spec.options.get("model", DEFAULT_MODEL) if spec.emulated else DEFAULT_MODEL
        return "imu", {"model": model, "port": serial_path(NAME, where)}


DEVICE = Mti()
