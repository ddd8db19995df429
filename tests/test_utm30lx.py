"""The UTM-30LX emulator, stepped in device time: SCIP behaviour, scan period, accuracy, error values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from core.protocols import scip2
from core.protocols.scip2 import Reply, Scan
from firmware_emulators.rx_timeout import HALF_FRAME_TIMEOUT
from firmware_emulators.utm30lx import NO_OBJECT, TOO_NEAR, UTM_30LX, Utm30lx
from hil.scene2d import paper_arena

ANGLES = (np.arange(1081) - 540) * (2 * math.pi / 1440)


def run(dev: Utm30lx, script: dict[float, bytes], until: float,
        dt: float = 0.001) -> list[tuple[float, Reply | Scan]]:
    """Step `dev` every dt up to `until`, sending script[t] at t; decode what it sends, with send times."""
    d = scip2.ReplyDecoder()
    out = []
    pending = sorted(script.items())
    for k in range(round(until / dt) + 1):
        t = k * dt
        rx = b""
        while pending and pending[0][0] <= t + 1e-12:
            rx += pending.pop(0)[1]
        for e in dev.step(t, rx):
            assert e.t <= t + 1e-9
            out += [(e.t, f) for f in d.feed(e.data)]
    assert d.stats.dropped_bytes == 0 and d.stats.bad_checksum == 0
    return out


def test_md_streams_every_25_ms_of_sensor_time_until_qt() -> None:
    dev = Utm30lx()
    dev.set_truth(paper_arena().ranges(1.0, 1.5, math.pi / 2, ANGLES))
    out = run(dev, {0.0101: b"MD0000108001000\n", 0.3: b"QT\n"}, 0.4)
    replies = [f for _, f in out if isinstance(f, Reply)]
    scans = [(t, f) for t, f in out if isinstance(f, Scan)]
    assert [(r.echo, r.status) for r in replies] == [("MD0000108001000", "00"), ("QT", "00")]
    stamps = [f.timestamp_ms for _, f in scans]
    assert stamps == list(range(25, 300, 25))  # the first scan starting after the command, then every 25 ms
    # sent when the last step (1080 of 1440 per turn) has been measured
    assert all(t == pytest.approx(f.timestamp_ms / 1000 + 0.025 * 1081 / 1440, abs=0.0011) for t, f in scans)
    assert all(f.echo == "MD0000108001000" and f.status == "99" and len(f.values) == 1081 for _, f in scans)


def test_finite_md_counts_down_and_skips_scans() -> None:
    dev = Utm30lx()
    out = run(dev, {0.0: b"MD0180090002203;x\n"}, 0.5)
    scans = [f for _, f in out if isinstance(f, Scan)]
    assert [f.echo for f in scans] == ["MD0180090002202;x", "MD0180090002201;x", "MD0180090002200;x"]
    assert [f.timestamp_ms for f in scans] == [0, 75, 150]  # skip 2: every third scan
    assert all(len(f.values) == 361 for f in scans)  # clusters of 2 over 721 steps
    assert dev.next_event() is None
    assert run(dev, {0.6: b"%ST\n"}, 0.61)[0][1].lines == (b"000",)  # and the laser went off


def test_accuracy_quantisation_and_error_values() -> None:
    dev = Utm30lx(seed=3)
    truth = np.linspace(0.5, 30.0, 1081)
    truth[:10] = np.inf
    truth[10:20] = 0.01  # nearer than DMIN
    truth[20:30] = 70.0  # beyond DMAX
    m = scip2.Measure("MD", 0, 1080)
    errs_near, errs_far = [], []
    for _ in range(40):
        dev.set_truth(truth)
        v = dev.measure(m)
        assert (v[:10] == NO_OBJECT).all() and (v[10:20] == TOO_NEAR).all() and (v[20:30] == NO_OBJECT).all()
        e = v[30:] / 1000.0 - truth[30:]
        errs_near += list(e[truth[30:] <= 10])
        errs_far += list(e[truth[30:] > 10])
    near, far = np.abs(errs_near), np.abs(errs_far)
    # the datasheet's +-30 / +-50 mm, plus 0.5 mm of rounding
    assert near.max() <= 0.0305 and far.max() <= 0.0505
    assert 0.008 < np.std(errs_near) < 0.012 and 0.013 < np.std(errs_far) < 0.020


def test_clusters_report_the_nearest_valid_step() -> None:
    dev = Utm30lx(noise=False)
    truth = np.full(1081, 5.0)
    truth[101] = 1.0
    truth[200:203] = np.inf
    dev.set_truth(truth)
    v = dev.measure(scip2.Measure("MD", 100, 203, 3))
    assert v[0] == 1000 and v[1] == 5000 and v[33] == 5000 and v[34] == 5000
    assert dev.measure(scip2.Measure("MD", 200, 202, 3))[0] == NO_OBJECT


def test_state_commands_and_their_statuses() -> None:
    dev = Utm30lx()
    script = [b"GD0000108001\n", b"BM\n", b"BM\n", b"TM0\n", b"TM0\n", b"TM1\n", b"TM2\n", b"TM2\n", b"TM1\n",
              b"%ST\n", b"XX\n", b"SCIP2.0\n", b"MD0000108101000\n", b"PP\n"]
    out = run(dev, {0.001 * i: c for i, c in enumerate(script)}, 0.02)
    got = [(f.echo, f.status) for _, f in out]
    assert got == [("GD0000108001", "10"), ("BM", "00"), ("BM", "02"), ("TM0", "00"), ("TM0", "02"),
                   ("TM1", "00"), ("TM2", "00"), ("TM2", "03"), ("TM1", "04"), ("%ST", "00"), ("XX", "0E"),
                   ("SCIP2.0", "0E"), ("MD0000108101000", "04"), ("PP", "00")]
    tm1 = out[5][1]
    assert isinstance(tm1, Reply) and scip2.decode_int(tm1.lines[0]) == 5  # its timer at 5 ms
    assert out[13][1].info()["AFRT"] == "540"


def test_garbage_from_the_host_is_answered_or_counted() -> None:
    dev = Utm30lx()
    out = run(dev, {0.0: b"\x00\xff" * 50 + b"\nBM\n\n\n"}, 0.002)
    assert [(f.echo, f.status) for _, f in out] == [("BM", "00")]
    assert dev.command_stats.malformed == 1 and dev.command_stats.dropped_bytes >= 100


def test_gd_answers_at_once_with_the_latest_scan() -> None:
    dev = Utm30lx()
    out = run(dev, {0.0: b"BM\n", 0.035: b"GS0540054000\n", 0.04: b"GD0000108000\n"}, 0.1)
    (t1, s1), (t2, s2) = [(t, f) for t, f in out if isinstance(f, Scan)]
    assert (t1, s1.timestamp_ms, len(s1.values)) == (0.035, 25, 1)  # scan 1 had measured step 540 at 34.4 ms
    assert (t2, s2.timestamp_ms, len(s2.values)) == (0.04, 0, 1081)  # but not yet step 1080 at 40 ms
    assert s1.status == s2.status == "00" and s1.echo == "GS0540054000"


def test_truth_must_have_one_range_per_step() -> None:
    with pytest.raises(ValueError, match="1081"):
        Utm30lx().set_truth(np.zeros(10))
    assert UTM_30LX.period == 0.025


@example(x=0.609375, y=0.609375, h=math.pi)  # a ray straight into a corner
@given(x=st.floats(0.5, 4.5), y=st.floats(0.5, 5.5), h=st.floats(-math.pi, math.pi))
def test_scene_ranges_end_on_a_surface(x: float, y: float, h: float) -> None:
    scene = paper_arena()
    inside = np.hypot(scene.cylinders[:, 0] - x, scene.cylinders[:, 1] - y) > scene.cylinders[:, 2]
    r = scene.ranges(x, y, h, ANGLES[::20])
    a = h + ANGLES[::20]
    px, py = x + r * np.cos(a), y + r * np.sin(a)
    on_wall = (np.abs(px) < 1e-9) | (np.abs(px - 5) < 1e-9) | (np.abs(py) < 1e-9) | (np.abs(py - 6) < 1e-9)
    cx, cy, cr = scene.cylinders.T
    on_cylinder = (np.abs(np.hypot(px[:, None] - cx, py[:, None] - cy) - cr) < 1e-9).any(axis=1)
    assert np.all(np.isfinite(r)) and np.all(on_wall | on_cylinder)  # a closed room: every ray hits
    if inside.all():  # and nothing nearer: a few points before the hit are in free space
        for f in (0.25, 0.5, 0.99):
            qx, qy = x + f * r * np.cos(a), y + f * r * np.sin(a)
            dq = np.hypot(qx[:, None] - scene.cylinders[:, 0], qy[:, None] - scene.cylinders[:, 1])
            assert np.all(dq > scene.cylinders[:, 2] - 1e-9)


def test_scene_known_ranges() -> None:
    scene = paper_arena()
    r = scene.ranges(1.0, 2.5, 0.0, np.array([0.0, math.pi / 2, math.pi, -math.pi / 2]))
    assert np.allclose(r, [0.75, 3.5, 1.0, 2.5])  # cylinder at (2, 2.5) r 0.25; walls at y 6, x 0, y 0


def test_unicode_digits_in_a_command_are_refused_by_status() -> None:
    # latin-1 0xB9 is '¹': str.isdigit() says yes, int() says no. The echo repeats the byte as sent.
    dev = Utm30lx()
    sent = [dev.step(0.001 * i, c) for i, c in enumerate([b"MD0\xb900108001000\n", b"GD000010800\xb9\n"])]
    assert [e.data for e in sent[0] + sent[1]] == [scip2.encode_reply(b"MD0\xb900108001000", "01"),
                                                  scip2.encode_reply(b"GD000010800\xb9", "03")]


def test_a_half_command_times_out_on_the_sensors_clock() -> None:
    dev = Utm30lx()
    late = 0.05 + HALF_FRAME_TIMEOUT + 0.01  # the rest comes too late
    out = run(dev, {0.0: b"MD00001080", 0.05: b"010", late: b"BM\n"}, late + 0.01)
    assert [(f.echo, f.status) for _, f in out] == [("BM", "00")]
    assert dev.command_stats.other == {"timed_out": 1} and dev.command_stats.dropped_bytes == 13
