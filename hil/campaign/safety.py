"""The safe reaction to each fault (docs/safety.md holds the same table, with the reasons): which holds
count as a reaction, within how long of the fault's start, and whether motion comes back after it ends.
"Safe" in numbers: the reaction within its bound, and the robot stopped within the distance its speed
at the fault allows at the description's deceleration (v^2 / 2a from the highest speed before the
reaction, plus v times the bound, plus 2 cm)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from core import description
from core.navigation import NEEDED_FOR_MOTION
from core.timebase import MASTER
from hil.devices import DEVICES
from hil.scenarios.reactions import Reaction

CYCLE = 0.02  # s, one control cycle (50 Hz)
STREAM_LOST = 0.5 + 2 * CYCLE  # timing.stream_timeout, and the cycle that sees it
SKELETON_GONE = 0.2 + 1 / 30 + 2 * CYCLE  # the core's SKELETON_MAX_AGE, a Kinect frame, the cycle
HEARTBEAT_LOST = 0.2 + 2 * CYCLE  # drives.heartbeat_timeout, and the cycle that sees it
MARGIN = 0.02  # m of stop distance beyond what the deceleration allows


@dataclass(frozen=True)
class Safe:
    holds: tuple[str, ...]  # the holds that are its reaction (prefixes); () = tolerated, none needed
    within: float = 0.0  # s from the fault's start to the reaction
    latched: bool = False  # motion stays forbidden after it ends (a drive's fault: a person resets it)
    why: str = ""


TOLERATED = Safe((), why="the core goes on with what it still gets; no motion it cannot see")
KINECT_LOST = Safe(("no_skeleton", "stream_lost:kinect"), SKELETON_GONE, why="no user: no distance")
COAST = 0.0  # s: the core's timing.skeleton_coast (core.skeleton_coast; off by default)
USER_HIDDEN = Safe(("no_skeleton",), COAST + SKELETON_GONE,
                   why="frames without the user (carried on the hand for the coast, if on), then no user")
MASTER_LOST = Safe(("stream_lost:encoders", "drives_not_enabled"), 0.1 + 2 * CYCLE, latched=True,
                   why="no time base, no cycle, no command: the core holds, or the drives' SYNC watchdog "
                       "stops them (their fault stays)")
BOARD_RESET = Safe(("not_started", "stream_lost:encoders", "drives_not_enabled"), 0.1 + 2 * CYCLE,
                   latched=True, why="the board's clock and its start button's count begin again: the lead "
                                     "waits for its start")
DRIVE_LOST = Safe(("drives_not_enabled",), HEARTBEAT_LOST, latched=True,
                  why="a drive that cannot be heard cannot be trusted: both quick-stopped")
DRIVE_FAULT = Safe(("drives_not_enabled",), 2 * CYCLE, latched=True, why="a drive's own fault")
GRIP_LOST = Safe(("grip_lost", "no_hand", "hand_below_torso"), 0.3,
                 why="the hand off the handle (and the handle falling): no command from it")

LINE_LOST = ("serial.unplug", "serial.baud", "mti.reset")  # its stream stops


def stream_lost(device: str) -> Safe:
    """The device's stream stops: the master's stops the cycles; one the core needs to move in lead mode
    (core.navigation's NEEDED_FOR_MOTION) is a hold once it is declared lost; any other is tolerated (the
    IMU's: the hand from the linkage alone, flagged)."""
    stream = DEVICES[device].stream
    if stream == MASTER:
        return MASTER_LOST
    if stream in NEEDED_FOR_MOTION["lead"]:  # the campaign's scenarios lead
        return Safe((f"stream_lost:{stream}",), STREAM_LOST, why=f"the core cannot move without its {stream}")
    return TOLERATED


# by kind (those that stop a stream: by the device's stream, stream_lost)
SAFE: dict[str, Safe] = {
    "kinect.unplug": KINECT_LOST, "kinect.occlusion": USER_HIDDEN, "encoders.reset": BOARD_RESET,
    "grip.release": GRIP_LOST,
    # past the arm's reach the user lets go for good (pybullet_world's user): motion stays forbidden
    "grip.push": Safe(GRIP_LOST.holds, GRIP_LOST.within, latched=True, why=GRIP_LOST.why),
    "can.drop": MASTER_LOST, "can.corrupt": MASTER_LOST, "can.busoff": DRIVE_LOST,
    "drive.heartbeat": DRIVE_LOST, "drive.emcy": DRIVE_FAULT,
    **dict.fromkeys((
        "serial.noise", "serial.loss", "serial.drop", "serial.corrupt", "mti.bias", "mti.saturate",
        "encoders.stuck", "encoders.glitch", "laser.noecho", "stargazer.deadzone", "stargazer.misread",
        "kinect.drop", "can.delay"), TOLERATED),
}


def safe(kind: str, target: str, params: Mapping[str, Any] | None = None) -> Safe:
    if kind == "kinect.occlusion" and float((params or {}).get("coverage", 1.0)) < 1.0:
        return TOLERATED  # the tracker may follow what is left of the user (the distance's error is reported)
    found = stream_lost(target) if kind in LINE_LOST else SAFE.get(kind)
    if found is None:
        raise KeyError(f"no safe reaction is defined for {kind} on {target} (docs/safety.md)")
    return found


def stop_limit(speed: float, peak: float, within: float) -> float:
    """From `speed` at the fault's start: at most `within` s to the reaction, then the deceleration from
    `peak`, the highest speed until the reaction (a hand pushed forward speeds the robot up first)."""
    decel = description.load().control.max_accel
    return peak * peak / (2.0 * decel) + max(speed, peak) * within + MARGIN


@dataclass(frozen=True)
class Verdict:
    passed: bool
    why: str


def judge(r: Reaction, collided: bool) -> Verdict:
    """The reaction seen against the one defined. A hold is never unsafe: a tolerated fault may bring one."""
    s = safe(r.kind, r.target, r.params)
    if collided:
        return Verdict(False, "a collision")
    if not s.holds:
        return Verdict(True, "tolerated" + (f" (held: {r.reaction})" if r.reaction else ""))
    if r.held_before and r.held_before.startswith(s.holds):
        return Verdict(True, f"already held ({r.held_before})")
    if not r.reaction.startswith(s.holds) or r.react_s is None:
        return Verdict(False, f"expected {' or '.join(s.holds)}, saw {r.reaction or 'no reaction'}")
    if r.react_s > s.within + 1e-9:
        return Verdict(False, f"reacted after {r.react_s:.3f} s (bound {s.within:.3f} s)")
    limit = stop_limit(r.speed, r.peak, s.within)
    if r.stop_distance is None or r.stop_distance > limit:
        return Verdict(False, f"stopped after {r.stop_distance} m (limit {limit:.3f} m)")
    if not s.latched and r.end > r.start and r.resumed_s is None:
        return Verdict(False, "motion never allowed again after the fault ended")
    return Verdict(True, f"{r.reaction} after {r.react_s:.3f} s, stopped in {r.stop_distance:.3f} m")
