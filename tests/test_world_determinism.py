"""Seeded runs are reproducible bit for bit: every truth the emulators get, twice."""

from __future__ import annotations

import dataclasses

import numpy as np
from world_helpers import drive, world

from pybullet_world.policy import GoalSeekingPolicy
from pybullet_world.world import World


def record(seed: int) -> list[bytes]:
    out: list[bytes] = []

    def flat(obj: object) -> bytes:
        parts = []
        for f in dataclasses.fields(obj):  # type: ignore[arg-type]
            v = getattr(obj, f.name)
            parts.append(flat(v) if dataclasses.is_dataclass(v) else np.asarray(v, dtype=float).tobytes())
        return b"".join(parts)

    def sample(w: World) -> None:
        if round(w.t / w.dt) % 12 == 0:
            out.extend(flat(x) for x in (w.joints(), w.imu(), w.wheels(), w.pose(), w.skeleton()))
        if round(w.t / w.dt) % 60 == 0:
            out.append(w.laser().ranges.tobytes())
            out.append(w.depth(160, 120).depth.tobytes())

    policy = GoalSeekingPolicy([(2.5, 1.5)], pace=0.6)
    with world(policy, floor="rough", seed=seed, start=(1.5, 1.0, 0.0)) as w:
        servo = drive(w, 0.6, 0.0, 1.0, each=sample)
        drive(w, 0.6, 0.3, 1.0, servo, sample)
    return out


def test_a_seeded_run_repeats_bit_for_bit() -> None:
    first, second = record(7), record(7)
    assert len(first) == len(second) > 100
    assert first == second


def test_the_seed_chooses_the_rough_floor() -> None:
    def bumps(seed: int) -> list[object]:
        with world(floor="rough", seed=seed) as w:
            return list(w.lab.bumps)

    assert bumps(1) == bumps(1)
    assert bumps(1) != bumps(2)
