"""The core's upper-body tracker on rendered depth (pybullet_world/person.py) through the emulated
Kinect's sensing model, and end to end through the real libOpenNI2."""

from __future__ import annotations

import itertools
import math
import statistics
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from core import description
from core.drivers.kinect import KinectConfig, KinectDriver
from core.upper_body import UpperBodyTracker
from firmware_emulators.kinect import HFOV, VFOV, DepthTruth, KinectEmulator, sense
from firmware_emulators.kinect_wire import Mode
from hil.kinect_feed import KinectFeed
from hil.openni2_folder import SOCKET_ENV, openni2_folder
from hil.ports.unix_socket import UnixSocketServer
from pybullet_world import person
from pybullet_world.raycast import Intrinsics, Scene

ROBOT = description.load()
R, T = ROBOT.kinect.rotation, ROBOT.kinect.translation
FLOOR = -float(ROBOT.linkage.mount[2])
K = Intrinsics.from_fov(320, 240, math.degrees(HFOV), math.degrees(VFOV))
JOINTS = ("torso", "left_shoulder", "right_shoulder")


@pytest.fixture(scope="module")
def tracker() -> UpperBodyTracker:
    return UpperBodyTracker(R, T, (HFOV, VFOV), FLOOR)


def scene_depth(pose: person.Pose, obstacles: tuple = (), seed: int = 0) -> np.ndarray:
    seq = person.Sequence("one", [pose], obstacles)
    (frame,) = person.render(seq, R, T, K)
    return sense(frame.depth, np.random.default_rng(seed))


def errors_mm(body, truth: person.Joints) -> dict[str, float]:
    return {n: float(np.linalg.norm(getattr(body, n) - getattr(truth, n))) * 1000 for n in JOINTS}


@pytest.mark.parametrize("index", [0, 2])  # walking (0.6-1.5 m), holding the lead
def test_accuracy_on_rendered_sequences(tracker: UpperBodyTracker, index: int) -> None:
    seq = person.sequences(FLOOR, seconds=2.0)[index]
    seq = person.Sequence(seq.name, seq.poses[::4], seq.obstacles)
    errs: dict[str, list[float]] = {n: [] for n in JOINTS}
    rng = np.random.default_rng(1)
    for i, frame in enumerate(person.render(seq, R, T, K)):
        body = tracker.track(sense(frame.depth, rng), i)
        assert body.tracked, body.reason
        for n, e in errors_mm(body, frame.truth).items():
            errs[n].append(e)
    assert statistics.median(errs["torso"]) <= 30.0
    assert statistics.median(errs["left_shoulder"]) <= 50.0
    assert statistics.median(errs["right_shoulder"]) <= 50.0


@settings(max_examples=30, deadline=None)
@given(st.floats(0.8, 1.5), st.floats(-1.0, 1.0), st.floats(-20.0, 20.0), st.integers(0, 99))
def test_invariant_to_where_the_user_is_in_the_image(distance: float, side: float, yaw_deg: float,
                                                     seed: int) -> None:
    """Anywhere in the picture with the shoulders in view (|y| up to 0.56 d - 0.3 m), facing the robot
    within ±20°: the same accuracy, the same shoulder width, left on the left."""
    tracker = UpperBodyTracker(R, T, (HFOV, VFOV), FLOOR)
    pose = person.Pose(-distance, side * (0.56 * distance - 0.3), math.radians(yaw_deg), FLOOR)
    body = tracker.track(scene_depth(pose, seed=seed), 0)
    assert body.tracked, body.reason
    assert max(errors_mm(body, person.joints(pose)).values()) < 40.0
    width = float(np.linalg.norm(body.left_shoulder - body.right_shoulder))
    assert width == pytest.approx(2 * person.SHOULDER_Y, abs=0.03)
    assert body.left_shoulder[1] > body.right_shoulder[1]  # the user's left is the robot's left
    assert body.distance == pytest.approx(math.hypot(pose.x, pose.y), abs=0.04)


def test_the_shoulder_height_seen_farther_away_serves_when_the_user_comes_close() -> None:
    tracker = UpperBodyTracker(R, T, (HFOV, VFOV), FLOOR)
    near = person.Pose(-0.6, 0.0, 0.0, FLOOR)  # the shoulders reach the picture's top edge
    alone = tracker.track(scene_depth(near), 0)
    assert alone.tracked and errors_mm(alone, person.joints(near))["torso"] > 35.0
    assert alone.confidence <= 0.5  # their height is a guess
    tracker.track(scene_depth(person.Pose(-1.2, 0.0, 0.0, FLOOR)), 0)
    after = tracker.track(scene_depth(near), 1)
    assert max(errors_mm(after, person.joints(near)).values()) < 30.0 and after.confidence > 0.9
    tracker.track(np.zeros((240, 320), np.uint16), 2)  # lost: forgotten
    assert tracker.shoulder_height is None


def test_a_kept_shoulder_height_above_the_user_is_forgotten_not_raised() -> None:
    """It raised (no point in the shoulder band) frame after frame, since the height was never cleared."""
    tracker = UpperBodyTracker(R, T, (HFOV, VFOV), FLOOR)
    near = scene_depth(person.Pose(-0.6, 0.0, 0.0, FLOOR))  # the shoulders reach the picture's top edge
    tracker.shoulder_height = 1.6  # kept from frames of someone taller: above what is seen of this one
    lost = tracker.track(near, 0)
    assert not lost.tracked and "height kept" in lost.reason and tracker.shoulder_height is None
    assert tracker.track(near, 1).tracked  # the next frame starts afresh


def test_confidence_falls_monotonically_as_a_board_rises_in_front(tracker: UpperBodyTracker) -> None:
    pose = person.Pose(-1.2, 0.0, 0.0, FLOOR)
    confidences = []
    for top in (0.0, 0.15, 0.25, 0.32, 0.38, 0.45):  # board top, base frame (1.05 m above the floor + top)
        height = top - FLOOR
        board = ("box", ([-0.7, 0.0, FLOOR + height / 2], [0.02, 0.8, height / 2]))  # 1.6 m wide
        body = tracker.track(scene_depth(pose, (board,)), 0)
        confidences.append(body.confidence)
    assert all(b <= a + 0.02 for a, b in itertools.pairwise(confidences)), confidences
    assert confidences[0] > 0.8 and confidences[-1] < 0.35
    assert not body.tracked and body.reason


def test_lost_states_say_why_and_recovery_is_immediate(tracker: UpperBodyTracker) -> None:
    scene = Scene()
    person.room(scene, FLOOR)
    empty = sense(scene.depth_image(R, T, K), np.random.default_rng(0))
    assert tracker.track(empty, 0).reason == "nobody behind the robot"
    wall = Scene()
    wall.add_plane([-1.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    body = tracker.track(sense(wall.depth_image(R, T, K), np.random.default_rng(0)), 0)
    assert (body.tracked, body.reason) == (False, "no person-sized shape behind the robot")
    aside = tracker.track(scene_depth(person.Pose(-0.8, 0.45, 0.0, FLOOR)), 0)  # half out of the picture
    assert (aside.tracked, aside.reason) == (False, "the user's shoulders leave the field of view")
    back = tracker.track(scene_depth(person.Pose(-0.8, 0.0, 0.0, FLOOR)), 0)
    assert back.tracked and back.reason == ""


def test_a_cropped_frame_gives_the_same_joints(tracker: UpperBodyTracker) -> None:
    depth = scene_depth(person.Pose(-1.1, 0.05, 0.0, FLOOR))
    full = tracker.track(depth, 0)
    cropped = tracker.track(depth[:230, 40:300], 0, full=(320, 240), origin=(40, 0))
    for n in JOINTS:
        assert np.allclose(getattr(full, n), getattr(cropped, n), atol=1e-4)


@settings(max_examples=30, deadline=None)
@given(arrays(np.uint16, (24, 32)))
def test_garbage_depth_never_raises(depth: np.ndarray) -> None:
    body = UpperBodyTracker(R, T, (HFOV, VFOV), FLOOR).track(depth, 0)
    assert body.tracked == (body.reason == "")
    assert 0.0 <= body.confidence <= 1.0


def test_end_to_end_through_openni2(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                    tracker: UpperBodyTracker) -> None:
    """The emulator renders the user, libOpenNI2 carries the frames, the core tracks them."""
    pose = person.Pose(-1.0, 0.1, math.radians(20.0), FLOOR)
    scene = Scene()
    person.room(scene, FLOOR)
    person.Body.add_to(scene, pose)

    def truth(t: float, mode: Mode) -> DepthTruth:
        k = Intrinsics.from_fov(mode.width, mode.height, math.degrees(HFOV), math.degrees(VFOV))
        return DepthTruth(scene.depth_image(R, T, k))

    monkeypatch.setenv(SOCKET_ENV, str(tmp_path / "k.sock"))
    with UnixSocketServer(tmp_path / "k.sock") as server, KinectFeed(KinectEmulator(seed=5), server, truth), \
            KinectDriver.open(KinectConfig("emu://kinect", str(openni2_folder()), 320, 240)) as driver:
        fov = driver.fov
        bodies = []
        for _ in range(5):
            frame = driver.read(timeout=5.0)
            assert frame is not None
            bodies.append(UpperBodyTracker(R, T, fov, FLOOR).track(frame.depth, frame.timestamp_us))
    want = person.joints(pose)
    for body in bodies:
        assert body.tracked, body.reason
        assert max(errors_mm(body, want).values()) < 50.0
    assert [b.timestamp_us for b in bodies] == sorted({b.timestamp_us for b in bodies})
