"""The emulated Kinect without the library: its socket messages and its sensing model."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from firmware_emulators.kinect import (
    BASELINE,
    DISPARITY_SIGMA,
    DISPARITY_STEP,
    EDGE_JUMP,
    MAX_RANGE,
    MAX_VALUE_MM,
    MIN_RANGE,
    RIGHT_BAND,
    DepthTruth,
    KinectEmulator,
    disparity_noise,
    focal_px,
    noise_draws,
    sense,
    sense_with,
)
from firmware_emulators.kinect_wire import Mode, ModeDecoder, decode_frame, encode_frame, encode_mode

# Golden vectors, written out by hand from the layout in emu_kinect.cpp (little-endian).
MODE_320 = b"EMUM" + bytes.fromhex("40010000 f0000000 1e000000")
FRAME_2x1 = b"EMUF" + bytes.fromhex("02000000 01000000 07000000 40420f0000000000 e803 0000")


def test_golden_messages() -> None:
    assert encode_mode(Mode(320, 240, 30)) == MODE_320
    assert encode_frame(7, 1_000_000, np.array([[1000, 0]], dtype=np.uint16)) == FRAME_2x1
    frame = decode_frame(FRAME_2x1)
    assert (frame.index, frame.timestamp_us, frame.depth_mm.tolist()) == (7, 1_000_000, [[1000, 0]])


@given(st.integers(0, 2**32 - 1), st.integers(0, 2**64 - 1),
       arrays(np.uint16, st.tuples(st.integers(1, 24), st.integers(1, 24))))
def test_frame_round_trip(index: int, ts: int, depth: np.ndarray) -> None:
    frame = decode_frame(encode_frame(index, ts, depth))
    assert (frame.index, frame.timestamp_us) == (index, ts)
    assert np.array_equal(frame.depth_mm, depth)


@given(st.binary(max_size=64), st.binary(max_size=64), st.integers(1, 15))
def test_mode_decoder_resynchronises_after_garbage(before: bytes, after: bytes, chunk: int) -> None:
    stream = before.replace(b"EMUM", b"") + MODE_320 + after.replace(b"EMUM", b"")
    dec = ModeDecoder()
    got = []
    for i in range(0, len(stream), chunk):
        got += dec.feed(stream[i:i + chunk])
    assert Mode(320, 240, 30) in got
    assert dec.stats.dropped_bytes >= len(before.replace(b"EMUM", b""))


def test_a_bad_mode_is_counted_not_raised() -> None:
    dec = ModeDecoder()
    assert dec.feed(encode_mode(Mode(0, 240, 30)) + MODE_320) == [Mode(320, 240, 30)]
    assert dec.stats.malformed == 1


def test_oversized_frames_are_refused() -> None:
    with pytest.raises(ValueError, match="outside the driver"):
        encode_frame(1, 0, np.zeros((481, 640), dtype=np.uint16))


@settings(deadline=None)  # the first example loads (or compiles) the model's kernel
@given(arrays(np.float64, (12, 16), elements=st.floats(0.0, 12.0) | st.just(np.inf)), st.integers(0, 9))
def test_sensed_depth_is_a_valid_depth_1_mm_image(depth: np.ndarray, seed: int) -> None:
    mm = sense(depth, np.random.default_rng(seed))
    assert mm.dtype == np.uint16 and mm.shape == depth.shape
    assert (mm < MAX_VALUE_MM).all()  # 16zT corrupts values at or above MAX_VALUE
    near = (depth < MIN_RANGE) | ~np.isfinite(depth)
    assert (mm[near] == 0).all()


def reference_sense(depth: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """The sensing model written independently in whole-array numpy (the emulator's compiled kernel
    goes pixel by pixel)."""
    z = depth.astype(np.float32)
    z[~np.isfinite(z) | (z <= 0.0)] = 1e3
    valid = (z >= MIN_RANGE) & (z <= MAX_RANGE)
    for axis in (0, 1):
        a, v = np.moveaxis(z, axis, 0), np.moveaxis(valid, axis, 0)
        jump = np.abs(a[1:] - a[:-1]) > np.float32(EDGE_JUMP) * np.minimum(a[1:], a[:-1])
        farther = a[1:] > a[:-1]
        v[1:] &= ~(jump & farther)
        v[:-1] &= ~(jump & ~farther)
    valid[:, z.shape[1] - round(RIGHT_BAND * z.shape[1]):] = False
    z[~valid] = 1e3
    fb = np.float32(focal_px(640) * BASELINE)
    disparity = fb / z + np.float32(DISPARITY_SIGMA) * noise
    steps = np.maximum(np.rint(disparity * np.float32(1.0 / DISPARITY_STEP)), np.float32(1.0))
    mm = np.rint((fb * np.float32(1000.0 / DISPARITY_STEP)) / steps)
    valid &= mm < MAX_VALUE_MM
    return np.where(valid, mm, np.float32(0.0)).astype(np.uint16)


@settings(deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 12), st.integers(1, 16)),
              elements=st.floats(-1.0, 12.0) | st.sampled_from([0.0, np.inf, np.nan, 0.5, 8.0])),
       st.integers(0, 9))
def test_the_compiled_model_is_the_whole_array_model(depth: np.ndarray, seed: int) -> None:
    draws = noise_draws(depth.shape, np.random.default_rng(seed))
    assert np.array_equal(sense_with(depth, draws), reference_sense(depth, disparity_noise(draws)))


@pytest.mark.parametrize("width, height", [(320, 240), (640, 480)])
def test_the_compiled_model_is_the_whole_array_model_at_full_size(width: int, height: int) -> None:
    """Whole rows as the rig sends them (the kernel's SIMD loop and its remainder): a ramp from 0.3 m to
    9 m with steps (depth edges) and holes (0, inf, nan), the same millimetres bit for bit."""
    rng = np.random.default_rng(width)
    y, x = np.mgrid[0:height, 0:width]
    depth = 0.3 + 8.7 * x / width + np.where((y // 7) % 2 == 0, 0.0, 0.3 * y / height)
    holes = rng.random(depth.shape)
    depth[holes < 0.02], depth[(holes >= 0.02) & (holes < 0.03)] = 0.0, np.inf
    depth[holes > 0.99] = np.nan
    draws = noise_draws(depth.shape, rng)
    mm = sense_with(depth, draws)
    assert np.array_equal(mm, reference_sense(depth, disparity_noise(draws)))
    assert 0.5 < np.mean(mm > 0) < 0.95


def test_the_disparity_noise_is_standard_normal() -> None:
    noise = disparity_noise(noise_draws((480, 640), np.random.default_rng(1))).astype(float).ravel()
    assert abs(noise.mean()) < 0.01 and abs(noise.std() - 1.0) < 0.01
    # quantiles against N(0, 1)'s: 2.5 %, 16 %, 50 %, 84 %, 97.5 %, 99.9 %
    got = np.quantile(noise, [0.025, 0.16, 0.5, 0.84, 0.975, 0.999])
    assert np.allclose(got, [-1.960, -0.994, 0.0, 0.994, 1.960, 3.090], atol=0.02)


@pytest.mark.parametrize("z", [0.6, 1.0, 2.0, 4.0])
def test_depth_error_grows_with_distance_squared(z: float) -> None:
    mm = sense(np.full((60, 80), z), np.random.default_rng(0)).astype(float)[:, :-1]  # less the right band
    assert (mm > 0).all()
    step_at_z = z * z / (focal_px(640) * 0.075) / 8.0 * 1000.0  # mm per 1/8 pixel of disparity
    assert np.abs(mm.mean() - z * 1000.0) < 0.5 * step_at_z + 1.0
    assert 0.1 * step_at_z < mm.std() < 1.5 * step_at_z + 1.0
    assert len(np.unique(mm)) <= 12  # quantised


def test_the_right_edge_band_has_no_reading() -> None:
    mm = sense(np.full((480, 640), 1.0), np.random.default_rng(0))
    assert (mm[:, -8:] == 0).all() and (mm[:, :-8] > 0).all()


def test_the_far_side_of_a_depth_edge_has_no_reading() -> None:
    depth = np.full((20, 20), 2.0)
    depth[:, :10] = 1.0  # a near surface on the left
    mm = sense(depth, np.random.default_rng(0))
    assert (mm[:, 10] == 0).all() and (mm[:, 9] > 0).all() and (mm[:, 12:] > 0).all()


def test_frames_come_at_30_fps_on_the_harness_clock_once_a_mode_is_asked() -> None:
    emu = KinectEmulator()
    emu.set_truth(DepthTruth(np.full((480, 640), 1.5)))
    assert emu.step(1.0) == [] and emu.next_event() is None  # no stream, no frames
    assert emu.step(1.01, encode_mode(Mode(320, 240, 30))) == []
    out = emu.step(1.2)
    frames = [decode_frame(e.data) for e in out]
    assert [f.index for f in frames] == [1, 2, 3, 4, 5, 6]
    assert [f.timestamp_us for f in frames] == [round(k * 1e6 / 30) for k in range(31, 37)]
    assert [e.t for e in out] == [k / 30 for k in range(31, 37)]
    assert all(f.depth_mm.shape == (240, 320) for f in frames)
    assert emu.next_event() == pytest.approx(37 / 30)


def test_skipped_frames_keep_their_indices() -> None:
    emu = KinectEmulator()
    emu.set_truth(DepthTruth(np.full((240, 320), 1.5)))
    emu.step(0.0, encode_mode(Mode(320, 240, 30)))
    assert emu.skip(0.2) == 6  # ticks 1..6 pass unsent
    frames = [decode_frame(e.data) for e in emu.step(0.25)]
    assert [(f.index, f.timestamp_us) for f in frames] == [(7, 233333)]


def test_unsupported_modes_are_counted_and_ignored() -> None:
    emu = KinectEmulator()
    emu.step(0.0, encode_mode(Mode(80, 60, 30)))
    assert emu.mode is None and emu.rx_stats.other == {"unsupported_mode": 1}


def test_truth_of_the_wrong_size_is_a_clear_error() -> None:
    emu = KinectEmulator()
    emu.set_truth(DepthTruth(np.ones((100, 100))))
    emu.step(0.0, encode_mode(Mode(320, 240, 30)))
    with pytest.raises(ValueError, match="truth is 100x100; the mode is 320x240"):
        emu.step(0.1)


def test_a_half_mode_message_times_out_on_the_cameras_clock() -> None:
    emu = KinectEmulator()
    wire = encode_mode(Mode(320, 240, 30))
    emu.step(0.0, wire[:10])
    emu.step(1.0, wire[10:] + wire)  # the rest a second late, then a whole message
    assert emu.mode == Mode(320, 240, 30) and emu.rx_stats.other == {"timed_out": 1}
    assert emu.rx_stats.dropped_bytes == 16  # the half message, and the late rest
