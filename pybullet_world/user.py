"""The user: an articulated person of capsules, boxes and spheres, posed kinematically.

A person is far stronger than the passive linkage, so the body is not simulated: a gait model places
the pelvis (with its bounce), legs and free arm; two-link inverse kinematics puts the gripping hand on
the target the policy chooses; the handle is tied to that hand by a constraint of bounded force.
The shapes are all capsules, boxes and spheres so the ray caster renders the same person the physics
holds. The body collides with nothing (it would only push the robot about unphysically).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pybullet as p
from numpy.typing import NDArray

from pybullet_world import urdf, walking
from pybullet_world.policy import UserCommand, UserObservation, UserPolicy
from pybullet_world.rotations import clamp, cross, matrix, norm, quat, ry, rz
from pybullet_world.traits import STANDARD_HEIGHT, Traits
from pybullet_world.truth import SkeletonTruth

Vec = NDArray[np.float64]


@dataclass(frozen=True)
class Dimensions:
    """An adult of about 1.75 m; the arms come from the description (L_UA, L_LA). `of` scales it."""

    upper_arm: float
    lower_arm: float
    thigh: float = 0.45
    shin: float = 0.45
    foot: float = 0.05  # ankle height
    hip_half_width: float = 0.09
    waist: float = 0.05  # waist pivot above the hip joints
    torso: float = 0.45  # waist pivot to the shoulder line
    shoulder_half_width: float = 0.18
    neck: float = 0.17  # shoulder line to the centre of the head
    head_radius: float = 0.11
    torso_joint: float = 0.22  # OpenNI's torso joint above the waist pivot (mid-chest)
    arm_radius: float = 0.045
    leg_radius: float = 0.065
    # The neutral grip, from the right shoulder in the heading frame: |offset| = TRIM_SPEED (eq. 18).
    grip_forward: float = 0.35
    grip_down: float = 0.2
    hip_shift: float = 0.2  # how far the hips go back per unit sin(waist bend)

    @property
    def leg(self) -> float:
        return self.thigh + self.shin

    @classmethod
    def of(cls, traits: Traits) -> Dimensions:
        """A user of `traits.height`: every length but the arms in proportion; the neutral grip in the
        same direction at eq. 18's distance for the user's own arms."""
        base = cls(traits.upper_arm, traits.lower_arm)
        k = traits.height / STANDARD_HEIGHT
        grip = traits.trim_speed / math.hypot(base.grip_forward, base.grip_down)
        scaled = ("thigh", "shin", "foot", "hip_half_width", "waist", "torso", "shoulder_half_width", "neck",
                  "head_radius", "torso_joint", "arm_radius", "leg_radius", "hip_shift")
        return dataclasses.replace(base, **{f: k * getattr(base, f) for f in scaled},
                                   grip_forward=grip * base.grip_forward, grip_down=grip * base.grip_down)


def arm_ik(shoulder: Vec, target: Vec, l1: float, l2: float, elbow_hint: Vec) -> tuple[Vec, Vec]:
    """Elbow and reached hand for a two-link arm; the elbow bends towards `elbow_hint`.

    A target out of reach is clamped onto the reachable shell along the shoulder-target line."""
    v = target - shoulder
    dist = norm(v)
    u = v / dist if dist > 1e-9 else np.array([1.0, 0.0, 0.0])
    d = min(max(dist, abs(l1 - l2) + 1e-6), l1 + l2 - 1e-6)
    a = (l1 * l1 - l2 * l2 + d * d) / (2 * d)
    h = math.sqrt(max(0.0, l1 * l1 - a * a))
    perp = elbow_hint - float(elbow_hint @ u) * u
    perp /= max(norm(perp), 1e-9)
    return shoulder + a * u + h * perp, shoulder + d * u


STANDING = 0.02  # m/s: a robot slower than this stands, as far as the user can tell

SEGMENTS = ("pelvis", "torso", "head", "right_upper_arm", "right_forearm", "right_hand", "left_upper_arm",
            "left_forearm", "left_hand", "right_thigh", "right_shin", "right_foot", "left_thigh", "left_shin",
            "left_foot")


def segment_shapes(dim: Dimensions) -> dict[str, urdf.Shape]:
    """Each segment's primitive in the segment's frame (origin at its proximal joint, limbs along -z)."""
    s = urdf.Shape
    return {
        "pelvis": s("box", (0.2, 2 * dim.hip_half_width + 0.12, 0.14), (0.0, 0.0, 0.02)),
        "torso": s("box", (0.22, 2 * dim.shoulder_half_width - 0.04, dim.torso), (0.0, 0.0, dim.torso / 2)),
        "head": s("sphere", (dim.head_radius,)),
        **{f"{side}_upper_arm": s("capsule", (dim.arm_radius, dim.upper_arm - 2 * dim.arm_radius),
                                  (0.0, 0.0, -dim.upper_arm / 2)) for side in ("left", "right")},
        **{f"{side}_forearm": s("capsule", (0.04, dim.lower_arm - 0.08), (0.0, 0.0, -dim.lower_arm / 2))
           for side in ("left", "right")},
        **{f"{side}_hand": s("sphere", (0.045,)) for side in ("left", "right")},
        **{f"{side}_thigh": s("capsule", (dim.leg_radius, dim.thigh - 2 * dim.leg_radius),
                              (0.0, 0.0, -dim.thigh / 2)) for side in ("left", "right")},
        **{f"{side}_shin": s("capsule", (0.05, dim.shin - 0.1), (0.0, 0.0, -dim.shin / 2))
           for side in ("left", "right")},
        **{f"{side}_foot": s("box", (0.25, 0.09, 0.06), (0.05, 0.0, -dim.foot + 0.03))
           for side in ("left", "right")},
    }


def _body(client: int, shape: urdf.Shape) -> int:
    kw: dict[str, object] = {"collisionFramePosition": shape.xyz}
    if shape.kind == "box":
        kw["halfExtents"] = [x / 2 for x in shape.size]
    elif shape.kind == "sphere":
        kw["radius"] = shape.size[0]
    else:
        kw["radius"], kw["height"] = shape.size
    kind = {"box": p.GEOM_BOX, "sphere": p.GEOM_SPHERE, "capsule": p.GEOM_CAPSULE}[shape.kind]
    col = p.createCollisionShape(kind, physicsClientId=client, **kw)
    return int(p.createMultiBody(0.0, col, -1, (0.0, 0.0, -10.0), physicsClientId=client))


@dataclass(frozen=True)
class Gait:
    """Walking: cadence (steps/s) grows with speed; hip swing from the step length; the pelvis drops
    by a share of the legs' geometric drop (knees absorb the rest): 3-4 cm at 1.2 m/s."""

    cadence0: float = 1.0
    cadence_per_speed: float = 0.7
    bounce_share: float = 0.6
    arm_swing_share: float = 0.8  # free arm's swing amplitude / hip swing amplitude
    knee_flex: float = 1.2  # swing-phase knee flexion / hip swing amplitude

    def cadence(self, speed: float) -> float:
        return self.cadence0 + self.cadence_per_speed * speed

    def hip_amplitude(self, speed: float, leg: float) -> float:
        step = speed / self.cadence(speed)
        return math.asin(min(0.9, step / (2 * leg)))


class Person:
    """The user: walks behind the lead at their own pace (pybullet_world.walking), steers with the right
    hand, holds the handle, and lets go when the handle is farther than the arm reaches."""

    def __init__(self, client: int, traits: Traits, policy: UserPolicy, x: float, y: float, heading: float,
                 reach: float, max_turn_rate: float = 2.0, gait: Gait | None = None,
                 hand_speed: float = 0.5, bend_rate: float = 1.0) -> None:
        """`reach`: how far from the lead base the handle can be (m, the linkage stretched)."""
        if traits.handedness != "right":
            raise ValueError("the user model grips with the right hand (the paper's right-hander)")
        self.client = client
        self.traits = traits
        self.dim = Dimensions.of(traits)
        self.walk = traits.walk()
        self.policy = policy
        self.gait = gait or Gait()
        self.reach, self.max_turn_rate = reach, max_turn_rate
        self.hand_speed, self.bend_rate = hand_speed, bend_rate
        self.position = np.array([x, y], dtype=float)
        self.velocity = np.zeros(2)
        self.heading = heading
        self.phase = 0.0
        self.steps = 0
        self.command = UserCommand()
        self.let_go = False  # the handle was out of the arm's reach: the user lost it (for good)
        self.waited = 0.0  # s the robot has stood still
        self._base: Vec | None = None  # the lead base (world), where the handle's reach is measured from
        self.shapes = segment_shapes(self.dim)
        # One static body per segment, placed by forward kinematics: no dynamics to integrate (a simulated
        # 15-link person doubled the physics step); the chain's joint frames live in `pose`.
        self.bodies = {name: _body(client, self.shapes[name]) for name in SEGMENTS}
        self.pose: dict[str, tuple[Vec, Vec]] = {}
        self._trunk()
        self.pose_body()

    def ignore_contacts(self, body: int) -> None:
        """No contact between the person and `body` (pybullet's group masks do not stop static bodies)."""
        for seg in self.bodies.values():
            for link in range(-1, p.getNumJoints(body, physicsClientId=self.client)):
                p.setCollisionFilterPair(seg, body, -1, link, 0, physicsClientId=self.client)

    # -- motion -----------------------------------------------------------------------------------------
    def update(self, t: float, dt: float, lead_base: Vec, robot_heading: float, robot_speed: float) -> None:
        """Advance the user to time t: policy, walking behind the lead base, gait, pose."""
        obs = UserObservation(t, self.position.copy(), self.heading, norm(self.velocity),
                              lead_base[:2].copy(), robot_heading, robot_speed)
        want = self.policy.command(obs)
        self.command = self._limit(want if not self.let_go else dataclasses.replace(want, grip=False), dt)
        self._base = np.asarray(lead_base, dtype=float)
        if self.let_go:  # nothing leads them now: they stop
            slow = min(1.0, self.walk.max_accel * dt / max(norm(self.velocity), 1e-9))
            self.velocity = self.velocity * (1.0 - slow)
            self.position = self.position + self.velocity * dt
        else:
            pace = max(0.0, robot_speed) if self.command.pace is None else self.command.pace
            self.waited = self.waited + dt if abs(robot_speed) < STANDING else 0.0
            self.position, self.velocity = walking.step(self.walk, self.position, self.velocity,
                                                        self._base[:2], robot_heading, pace, dt, self.waited)
        to_lead = lead_base[:2] - self.position
        turn = math.remainder(math.atan2(to_lead[1], to_lead[0]) - self.heading, 2 * math.pi)
        self.heading += clamp(turn, -self.max_turn_rate * dt, self.max_turn_rate * dt)
        speed = norm(self.velocity)
        before = self.phase
        self.phase += math.pi * self.gait.cadence(speed) * dt if speed > 0.05 else 0.0
        # A step lands each time the legs are spread widest (phase pi/2 + k pi).
        self.steps += int((self.phase - math.pi / 2) // math.pi - (before - math.pi / 2) // math.pi)
        self._trunk()

    def _limit(self, want: UserCommand, dt: float) -> UserCommand:
        """A hand moves at most `hand_speed`, the waist bends at most `bend_rate`: no jumps."""
        now, h, b = self.command, self.hand_speed * dt, self.bend_rate * dt
        return dataclasses.replace(
            want, hand_forward=now.hand_forward + clamp(want.hand_forward - now.hand_forward, -h, h),
            hand_left=now.hand_left + clamp(want.hand_left - now.hand_left, -h, h),
            hand_up=now.hand_up + clamp(want.hand_up - now.hand_up, -h, h),
            waist_bend=now.waist_bend + clamp(want.waist_bend - now.waist_bend, -b, b))

    def _trunk(self) -> None:
        """Every step: pelvis, torso, head and the gripping arm (its hand holds the handle)."""
        dim, g = self.dim, self.gait
        speed = norm(self.velocity)
        amp = g.hip_amplitude(speed, dim.leg) if speed > 0.05 else 0.0
        swing = amp * math.sin(self.phase)
        drop = g.bounce_share * dim.leg * (1.0 - math.cos(swing))
        heading = rz(self.heading)
        c = self.command
        # Bending forward, a person pushes the hips back to stay balanced over the feet.
        back = dim.hip_shift * math.sin(c.waist_bend)
        pelvis = np.array([self.position[0] - back * heading[0, 0], self.position[1] - back * heading[1, 0],
                           dim.foot + dim.leg - drop])
        self.pelvis_rot = heading
        torso_rot = heading @ ry(c.waist_bend)
        waist = pelvis + heading @ np.array([0.0, 0.0, dim.waist])
        pose = {"pelvis": (pelvis, heading), "torso": (waist, torso_rot),
                "head": (waist + torso_rot @ np.array([0.0, 0.0, dim.torso + dim.neck]), torso_rot)}
        shoulder = {side: waist + torso_rot @ np.array([0.0, y, dim.torso])
                    for side, y in (("right", -dim.shoulder_half_width), ("left", dim.shoulder_half_width))}
        # The grip target is in the heading frame, from where the shoulder is upright: bending does not move
        # the hand, so the shoulder-hand line turns against the chest's normal (theta_V, sec. 3.2).
        upright = (np.array([*self.position, pelvis[2]]) + heading @ np.array([0.0, 0.0, dim.waist])
                   + heading @ np.array([0.0, -dim.shoulder_half_width, dim.torso]))
        reach = np.array([dim.grip_forward + c.hand_forward, c.hand_left, c.hand_up - dim.grip_down])
        target = upright + heading @ reach
        if self._base is not None and not self.let_go:
            target = self._on_the_handle(target, shoulder["right"])
        elbow_hint = heading @ np.array([-0.3, -0.5, -1.0])  # elbow down, out and back
        elbow, hand = arm_ik(shoulder["right"], target, dim.upper_arm, dim.lower_arm, elbow_hint)
        self.hand = hand
        self.pose, self._swing, self._shoulders, self._elbow = pose, swing, shoulder, elbow
        self._posed = False

    def _on_the_handle(self, target: Vec, shoulder: Vec) -> Vec:
        """Where the hand is while it holds the handle: where the user means it, unless the linkage
        cannot stretch that far, then drawn towards the lead base onto the linkage's reach (the arm
        extends: the pull felt). Beyond the arm's own length the user lets go."""
        assert self._base is not None
        off = target - self._base
        n = norm(off)
        if n > self.reach:
            target = self._base + off * (self.reach / n)
        if norm(target - shoulder) > self.dim.upper_arm + self.dim.lower_arm:
            self.let_go = True
        return target

    def pose_body(self) -> None:
        """On demand (rendering, skeleton): the free arm and the legs, then every segment body is placed."""
        if self._posed:
            return
        dim, g, pose, swing = self.dim, self.gait, self.pose, self._swing
        pelvis, heading = pose["pelvis"]
        torso_rot = pose["torso"][1]
        shoulder = self._shoulders
        upper_rot, fore_rot = _arm_frames(shoulder["right"], self._elbow, self.hand, torso_rot[:, 1])
        pose["right_upper_arm"] = (shoulder["right"], upper_rot)
        pose["right_forearm"] = (self._elbow, fore_rot)
        pose["right_hand"] = (self.hand, fore_rot)
        # The free arm swings against the opposite leg; positive pitch about y swings a limb backwards.
        left_upper = torso_rot @ ry(g.arm_swing_share * swing)
        left_fore = left_upper @ ry(-0.3)
        left_elbow = shoulder["left"] + left_upper @ np.array([0.0, 0.0, -dim.upper_arm])
        pose["left_upper_arm"] = (shoulder["left"], left_upper)
        pose["left_forearm"] = (left_elbow, left_fore)
        pose["left_hand"] = (left_elbow + left_fore @ np.array([0.0, 0.0, -dim.lower_arm]), left_fore)
        for side, sign, y in (("left", -1.0, dim.hip_half_width), ("right", 1.0, -dim.hip_half_width)):
            hip = pelvis + heading @ np.array([0.0, y, 0.0])
            thigh = heading @ ry(sign * swing)
            knee_flex = g.knee_flex * max(0.0, -sign * swing)  # the leg swinging forward bends its knee
            shin = thigh @ ry(knee_flex)
            knee = hip + thigh @ np.array([0.0, 0.0, -dim.thigh])
            pose[f"{side}_thigh"] = (hip, thigh)
            pose[f"{side}_shin"] = (knee, shin)
            pose[f"{side}_foot"] = (knee + shin @ np.array([0.0, 0.0, -dim.shin]), heading)
        self._posed = True
        for name, body in self.bodies.items():
            pos, rot = pose[name]
            p.resetBasePositionAndOrientation(body, pos, quat(rot), physicsClientId=self.client)

    # -- truth ------------------------------------------------------------------------------------------
    def skeleton(self, t: float) -> SkeletonTruth:
        """OpenNI's joints in the world frame, read back from the posed bodies: head centre, shoulders,
        mid-chest, hands."""
        self.pose_body()
        frames = {n: p.getBasePositionAndOrientation(self.bodies[n], physicsClientId=self.client)
                  for n in ("head", "left_upper_arm", "right_upper_arm", "torso", "left_hand", "right_hand")}
        pos = {n: np.asarray(f[0], dtype=float) for n, f in frames.items()}
        torso = pos["torso"] + matrix(frames["torso"][1]) @ np.array([0.0, 0.0, self.dim.torso_joint])
        return SkeletonTruth(t, pos["head"], pos["left_upper_arm"], pos["right_upper_arm"], torso,
                             pos["left_hand"], pos["right_hand"])


def _arm_frames(shoulder: Vec, elbow: Vec, hand: Vec, fallback_axis: Vec) -> tuple[Vec, Vec]:
    """Upper-arm and forearm rotations: each hangs along its -z, the elbow hinge is their common y."""
    upper, fore = elbow - shoulder, hand - elbow
    z = -upper / norm(upper)
    n = cross(upper, fore)
    if norm(n) < 1e-9:
        n = fallback_axis
    y = n - float(n @ z) * z
    y /= norm(y)
    r_upper = np.column_stack([cross(y, z), y, z])
    f = r_upper.T @ (fore / norm(fore))
    # Turning by phi about y sends the forearm's -z to (-sin phi, 0, -cos phi).
    return r_upper, r_upper @ ry(math.atan2(-f[0], -f[2]))
