"""The intelligent lead's outputs (eq. 13-21, sec. 3.2): O_S, O_T, O_D from the hand and the skeleton.

All points in the base frame (z up). Decisions on the paper's gaps:
- Body-plane normal (eq. 14 is a garbled determinant): n = (P_SR - P_SL) x (P_T - P_SL). For a user facing
  the robot, upright, it points from the user towards the robot (tested).
- theta_E (eq. 15, "pi +- arccos"): pi - arccos(...), the elbow's flexion, 0 with the arm straight.
- theta_H (eq. 16): angle between the user's leftward shoulder axis P_SL - P_SR and the shoulder-to-hand
  vector, from the holding hand's shoulder. Right-handed this is eq. 16 exactly; left-handed it is its
  mirror image, so a hand moved to the user's left lowers theta_H (O_T < 0) for both hands.
- theta_V (eq. 17) uses the same shoulder; O_S, O_T are live only if theta_V < limit (45 deg) and
  P_H(z) > P_T(z) (eq. 19-20), the grip is held (D_SH <= L_UA + L_LA) and the start button was pressed.
- O_D (eq. 21) is always produced when there is a skeleton (the paper: "always generated"); NaN without one.
- The trim button saves the current D_SH and theta_H as TRIM_SPEED and TRIM_TURN (so the outputs at
  that pose become zero); defaults are eq. 18's, from the robot description.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from core.description import Outputs as OutputSettings
from core.description import User

Vec3 = tuple[float, float, float]


class Reason(enum.Enum):
    """Why O_S and O_T are forced to zero; LIVE when they are not. Checked in this order."""

    LIVE = ""
    NOT_STARTED = "not_started"
    NO_SKELETON = "no_skeleton"
    NO_HAND = "no_hand"
    GRIP_LOST = "grip_lost"
    HAND_BELOW_TORSO = "hand_below_torso"
    BENT_WAIST = "bent_waist"


@dataclass(frozen=True, slots=True)
class Skeleton:
    """Three skeleton joints in the base frame (m)."""

    left_shoulder: Vec3
    right_shoulder: Vec3
    torso: Vec3


@dataclass(frozen=True, slots=True)
class Geometry:
    """Eq. 13-17 for one hand position and skeleton."""

    d_sh: float
    normal: Vec3  # unit
    theta_e: float
    theta_h: float
    theta_v: float


@dataclass(frozen=True, slots=True)
class Output:
    o_s: float
    o_t: float
    o_d: float  # NaN without a skeleton
    reason: Reason
    geometry: Geometry | None


def _sub(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _angle(u: Vec3, v: Vec3, nu: float, nv: float) -> float:
    c = (u[0] * v[0] + u[1] * v[1] + u[2] * v[2]) / (nu * nv)
    return math.acos(max(-1.0, min(1.0, c)))


def body_normal(skel: Skeleton) -> Vec3:
    """Eq. 14 as decided: (P_SR - P_SL) x (P_T - P_SL), not normalised."""
    a = _sub(skel.right_shoulder, skel.left_shoulder)
    b = _sub(skel.torso, skel.left_shoulder)
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def user_distance(skel: Skeleton) -> float:
    """O_D (eq. 21): distance from the base origin to the mean of the shoulders and the torso."""
    sl, sr, t = skel.left_shoulder, skel.right_shoulder, skel.torso
    return math.sqrt((sl[0] + sr[0] + t[0]) ** 2 + (sl[1] + sr[1] + t[1]) ** 2
                     + (sl[2] + sr[2] + t[2]) ** 2) / 3.0


def geometry(hand: Vec3, skel: Skeleton, user: User) -> Geometry | None:
    """Eq. 13-17; None if the skeleton is degenerate (coincident shoulders, collinear joints, hand at the
    shoulder)."""
    shoulder = skel.right_shoulder if user.handedness == "right" else skel.left_shoulder
    h = _sub(hand, shoulder)
    d_sh = math.sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2])  # eq. 13
    left = _sub(skel.left_shoulder, skel.right_shoulder)
    n_left = math.sqrt(left[0] ** 2 + left[1] ** 2 + left[2] ** 2)
    n = body_normal(skel)
    n_n = math.sqrt(n[0] ** 2 + n[1] ** 2 + n[2] ** 2)
    if d_sh < 1e-9 or n_left < 1e-9 or n_n < 1e-12:
        return None
    lu, ll = user.upper_arm, user.lower_arm
    c = (lu * lu + ll * ll - d_sh * d_sh) / (2.0 * lu * ll)
    theta_e = math.pi - math.acos(max(-1.0, min(1.0, c)))  # eq. 15
    return Geometry(d_sh, (n[0] / n_n, n[1] / n_n, n[2] / n_n), theta_e,
                    _angle(left, h, n_left, d_sh), _angle(n, h, n_n, d_sh))


class OutputRules:
    """The output generator of sec. 3.2 with its two buttons (start, trim)."""

    def __init__(self, user: User, settings: OutputSettings) -> None:
        self.user = user
        self.theta_v_limit = settings.theta_v_limit
        self.reach = user.upper_arm + user.lower_arm
        self.trim_speed = settings.trim_speed
        self.trim_turn = settings.trim_turn
        self.started = False

    def press_start(self) -> None:
        """The start button toggles between started (outputs live) and stopped."""
        self.started = not self.started

    def press_trim(self, hand: Vec3 | None, skel: Skeleton | None) -> bool:
        """Save the current D_SH and theta_H as trims; refused (False) without hand, skeleton or grip."""
        if hand is None or skel is None:
            return False
        g = geometry(hand, skel, self.user)
        if g is None or g.d_sh > self.reach:
            return False
        self.trim_speed, self.trim_turn = g.d_sh, g.theta_h
        return True

    def compute(self, hand: Vec3 | None, skel: Skeleton | None) -> Output:
        """O_S (eq. 19), O_T (eq. 20), O_D (eq. 21) with the reason when O_S, O_T are forced to zero."""
        if skel is None:
            return Output(0.0, 0.0, math.nan, Reason.NO_SKELETON if self.started else Reason.NOT_STARTED,
                          None)
        o_d = user_distance(skel)
        g = None if hand is None else geometry(hand, skel, self.user)
        if not self.started:
            reason = Reason.NOT_STARTED
        elif hand is None:
            reason = Reason.NO_HAND
        elif g is None:
            reason = Reason.NO_SKELETON
        elif g.d_sh > self.reach:
            reason = Reason.GRIP_LOST
        elif not hand[2] > skel.torso[2]:
            reason = Reason.HAND_BELOW_TORSO
        elif not g.theta_v < self.theta_v_limit:
            reason = Reason.BENT_WAIST
        else:
            return Output(g.d_sh - self.trim_speed, g.theta_h - self.trim_turn, o_d, Reason.LIVE, g)
        return Output(0.0, 0.0, o_d, reason, g)
