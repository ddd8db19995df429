"""Section 4.2's first test as a script: the robot stands still, a right-handed user moves the handle.

Ticks are output cycles at the control rate (50 Hz, 400 ticks = 8 s). The hand starts below the torso
(outputs gated), rises, then commands speed up (ticks 50-100), slow down (100-150), left turn (150-195);
the user bends down at the waist with the hand on the handle (ticks 200-250: theta_V passes 45 deg
while the hand stays above the torso); right turn (260-305); the hand goes down below the torso again
(340-370). Over all of it the hand shakes a little, as in Figure 11.

`PaperTest1.truth(t)` gives the exact hand pose and skeleton; `replay()` samples them with the sensor
models of hil.scenarios.sensors and runs the samples through the core.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from core.description import RobotDescription
from core.ekf import Mode
from core.fusion import HandFusion, Health
from core.kinematics import Chain, Pose, fk, fk_batch
from core.outputs import OutputRules, Skeleton
from core.rotations import Mat3, euler_zyx_matrix
from hil.scenarios import sensors
from hil.scenarios.paper_test1_files import TICK_HZ

FloatArray = NDArray[np.float64]

TICKS = 400
DURATION = TICKS / TICK_HZ
START_TICK = 10  # the start button
BEND = (200, 250)

# The user, upright, facing the robot (+x of the base frame), z up, base frame metres.
USER_X, USER_Y = -0.60, 0.12
SHOULDER_Z, HALF_WIDTH, TORSO_Z = 0.35, 0.18, 0.10
HIP_Z = -0.15
BEND_DEG, HIP_BACK, HIP_DROP = 40.0, 0.10, 0.15
# A comfortable linkage posture (all joints within +-63 deg) with the hand at its neutral position (t = 1 s):
# the IK's first seed, and its FK rotation is the handle's neutral orientation.
LINKAGE_REST_DEG = (21.5, 19.3, 62.1, 50.3, 61.4, 46.6, 39.2, -63.0)


def smooth(t_ticks: float, knots: tuple[tuple[float, float], ...]) -> float:
    """Piecewise quintic smoothstep through (tick, value) knots; constant outside."""
    if t_ticks <= knots[0][0]:
        return knots[0][1]
    for (ta, va), (tb, vb) in itertools.pairwise(knots):
        if t_ticks <= tb:
            u = (t_ticks - ta) / (tb - ta)
            return va + (vb - va) * u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
    return knots[-1][1]


@dataclass(frozen=True)
class Truth:
    hand: Pose
    skeleton: Skeleton


class PaperTest1:
    """The scripted hand and skeleton; `trim_speed` is the neutral shoulder-hand distance (eq. 18)."""

    def __init__(self, trim_speed: float) -> None:
        self.trim = trim_speed
        self.distance = (
            (0, trim_speed),
            (50, trim_speed),
            (70, trim_speed + 0.10),
            (90, trim_speed + 0.10),
            (100, trim_speed),
            (120, trim_speed - 0.10),
            (140, trim_speed - 0.10),
            (150, trim_speed),
        )
        self.azimuth = (
            (150, 0.0),
            (165, 25.0),
            (185, 25.0),
            (195, 0.0),
            (260, 0.0),
            (275, -25.0),
            (295, -25.0),
            (305, 0.0),
        )
        self.elevation = ((0, -55.0), (30, -55.0), (50, -10.0), (340, -10.0), (370, -55.0))
        self.bend = ((BEND[0] - 5, 0.0), (BEND[0] + 8, BEND_DEG), (BEND[1] - 8, BEND_DEG), (BEND[1] + 5, 0.0))

    def skeleton(self, t: float) -> Skeleton:
        """Shoulders and torso: bending down, the trunk pitches forward about the hip while the hip sinks
        and moves back (knees bend too), so the held hand ends up above the shoulders' line of sight."""
        b = smooth(t * TICK_HZ, self.bend)
        cb, sb = math.cos(math.radians(b)), math.sin(math.radians(b))
        hip_x, hip_z = USER_X - HIP_BACK * b / BEND_DEG, HIP_Z - HIP_DROP * b / BEND_DEG

        def trunk(y: float, z: float) -> tuple[float, float, float]:
            h = z - HIP_Z
            return (hip_x + h * sb, USER_Y + y, hip_z + h * cb)

        return Skeleton(trunk(HALF_WIDTH, SHOULDER_Z), trunk(-HALF_WIDTH, SHOULDER_Z), trunk(0.0, TORSO_Z))

    def hand_position(self, t: float) -> tuple[float, float, float]:
        k = t * TICK_HZ
        d = smooth(k, self.distance)
        az = math.radians(smooth(k, self.azimuth))
        el = math.radians(smooth(k, self.elevation))
        shake = 0.008 * math.sin(2 * math.pi * 1.3 * t), 0.006 * math.sin(2 * math.pi * 0.9 * t + 1.0)
        return (
            USER_X + d * math.cos(el) * math.cos(az) + shake[0],
            USER_Y - HALF_WIDTH + d * math.cos(el) * math.sin(az),
            SHOULDER_Z + d * math.sin(el) + shake[1],
        )

    def hand_rotation(self, t: float, base: Mat3) -> Mat3:
        """The grip turns against the hand's azimuth, tilts with its elevation and rocks as it shakes
        (chosen so that the IK stays away from the linkage's singular postures)."""
        k = t * TICK_HZ
        yaw = -math.radians(smooth(k, self.azimuth))
        pitch = -0.5 * math.radians(smooth(k, self.elevation) + 10.0)
        roll = 0.05 * math.sin(2 * math.pi * 0.7 * t)
        m = np.array(euler_zyx_matrix(roll, pitch, yaw)).reshape(3, 3) @ np.array(base).reshape(3, 3)
        return tuple(m.ravel().tolist())

    def truth(self, t: float, base: Mat3) -> Truth:
        return Truth(Pose(self.hand_position(t), self.hand_rotation(t, base)), self.skeleton(t))


@dataclass
class Replay:
    """One row per output tick (hil.scenarios.paper_test1_files.COLUMNS), plus the truth and the
    linkage-only hand for comparison."""

    rows: list[tuple[float | str, ...]]
    true_hand: FloatArray
    linkage_hand: FloatArray
    health: Health


def replay(desc: RobotDescription, mode: Mode = "discrete", seed: int = 1) -> Replay:
    """Sensors -> HandFusion (FK, EKF) -> OutputRules, in timestamp order, as the core runs on the robot."""
    rng = np.random.default_rng(seed)
    chain = Chain.from_linkage(desc.linkage)
    rest = np.radians(LINKAGE_REST_DEG)
    scenario = PaperTest1(desc.outputs.trim_speed)
    base = fk(chain, rest).R

    def hand(t: float) -> Pose:
        return scenario.truth(t, base).hand

    t_enc = np.arange(0.0, DURATION, 1.0 / desc.encoder_rate_hz)
    t_imu = np.arange(0.003, DURATION, 1.0 / desc.imu_rate_hz)  # the IMU's clock is not in phase
    t_kin = np.arange(0.011, DURATION, 1.0 / desc.kinect.rate_hz)
    _, joints = sensors.encoder_samples(desc, hand, t_enc, rest)
    force, rate = sensors.imu_samples(hand, t_imu, rng)
    skeletons = sensors.skeleton_samples(scenario.skeleton, t_kin, rng)
    ticks = np.arange(TICKS) / TICK_HZ

    # samples reach the core up to 8 ms after their timestamps (USB/serial latency): out of order across
    # the two streams, which the fusion front end puts back in timestamp order
    lag_imu, lag_enc = rng.uniform(0, 0.008, len(t_imu)), rng.uniform(0, 0.008, len(t_enc))
    events: list[tuple[float, int, int]] = [(float(t + lag_imu[i]), 0, i) for i, t in enumerate(t_imu)]
    events += [(float(t + lag_enc[i]), 1, i) for i, t in enumerate(t_enc)]
    events += [(float(t), 2, i) for i, t in enumerate(t_kin)]
    events += [(float(t), 3, i) for i, t in enumerate(ticks)]
    events.sort()

    fusion = HandFusion(desc, mode)
    rules = OutputRules(desc.user, desc.outputs)
    skel: Skeleton | None = None
    rows: list[tuple[float | str, ...]] = []
    est_t: list[float] = []  # the filter time of each tick's estimate, to compare with the truth then
    for t, kind, i in events:
        if kind == 0:
            fusion.add_imu(float(t_imu[i]), force[i], rate[i])
        elif kind == 1:
            fusion.add_joints(float(t_enc[i]), joints[i])
        elif kind == 2:
            skel = skeletons[i]
        else:
            if i == START_TICK:
                rules.press_start()
            est = fusion.estimate()
            p = None if est is None else est.position
            est_t.append(t - fusion.reorder_window if est is None else est.t)
            out = rules.compute(p, skel)
            g = out.geometry
            nan = math.nan
            rows.append(
                (
                    t,
                    *(p or (nan, nan, nan)),
                    *(skel.left_shoulder if skel else (nan,) * 3),
                    *(skel.right_shoulder if skel else (nan,) * 3),
                    *(skel.torso if skel else (nan,) * 3),
                    *((g.d_sh, g.theta_e, g.theta_h, g.theta_v) if g else (nan,) * 4),
                    out.o_s,
                    out.o_t,
                    out.o_d,
                    out.reason.value,
                )
            )
    true_hand = np.array([hand(t).p for t in est_t])
    linkage = fk_batch(chain, joints)[0]  # the newest linkage sample at each estimate's time
    linkage_hand = linkage[np.clip(np.searchsorted(t_enc, est_t, "right") - 1, 0, None)]
    return Replay(rows, true_hand, linkage_hand, fusion.health)
