"""Properties every stream decoder has, checked on each one found (a new decoder cannot be forgotten:
it fails here until it has a sample frame): it never raises, holds at most MAX_PENDING bytes, accounts
for every byte (frame, dropped or pending), and after any garbage decodes every frame that starts
RESYNC bytes or more after it."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.protocols import encoder_board, scip2, stargazer, xbus
from core.protocols.stream import StreamDecoder
from firmware_emulators import kinect_wire
from hil.stream_decoders import every_stream_decoder

text = st.text(st.characters(min_codepoint=0x21, max_codepoint=0x7E, exclude_characters="~`|"),
               min_size=1, max_size=8)

# Per decoder: a strategy of one valid frame's bytes, and a key that makes decoded frames comparable.
Sample = tuple[st.SearchStrategy[bytes], Callable[[Any], object]]
SAMPLES: dict[type[StreamDecoder[Any]], Sample] = {
    xbus.XbusDecoder: (st.builds(lambda mid, data: xbus.encode(xbus.Message(mid, data)), st.integers(0, 255),
                                 st.binary(max_size=300)), lambda m: m),
    encoder_board.FrameDecoder: (st.builds(encoder_board.encode_frame, st.integers(0, 255),
                                           st.binary(max_size=255), st.integers(0, 255)), lambda f: f),
    scip2.CommandDecoder: (st.sampled_from([b"QT\n", b"BM\n", b"MD0000108001000\n", b"VV;tag\n",
                                            b"SCIP2.0\n", b"GS0100020002\r"]), lambda c: c),
    scip2.ReplyDecoder: (
        st.builds(lambda start, n, stamp, seed: scip2.encode_scan(
            scip2.Measure("MD", start, start + n - 1, 1, 0, 0).command_line().echo, "99", stamp,
            [(seed * (i + 1)) % 4096 for i in range(n)], 3), st.integers(0, 100), st.integers(1, 200),
            st.integers(0, (1 << 24) - 1), st.integers(0, 4095))
        | st.just(scip2.encode_info(b"VV", [("VEND", "Hokuyo"), ("PROT", "SCIP 2.0")]))
        | st.just(scip2.encode_reply(b"QT", "00")),
        lambda f: (f.echo, f.status, getattr(f, "timestamp_ms", None),
                   f.values.tobytes() if isinstance(f, scip2.Scan) else f.lines)),
    stargazer.StarGazerDecoder: (
        st.builds(lambda i, a, x, y, z: stargazer.Pose(i, a / 100, x / 100, y / 100, z / 100).encode(),
                  st.integers(0, 9999), st.integers(-18000, 18000), st.integers(-99999, 99999),
                  st.integers(-99999, 99999), st.integers(0, 99999))
        | st.builds(lambda k, n, f: stargazer.Message(k, n, f).encode(), st.sampled_from("@#!$*"), text,
                    st.lists(text, max_size=3).map(tuple)),
        lambda f: f.encode()),
    kinect_wire.ModeDecoder: (st.builds(kinect_wire.Mode, st.integers(1, 640), st.integers(1, 480),
                                        st.integers(1, 60)).map(kinect_wire.encode_mode), lambda m: m),
}
DECODERS = every_stream_decoder()


def test_every_decoder_has_a_sample_and_states_its_bounds() -> None:
    assert set(DECODERS) == set(SAMPLES), "give each stream decoder a sample frame here"
    for cls in DECODERS:
        assert cls.MAX_PENDING > 0 and cls.RESYNC >= 0
        doc = cls.__doc__ or ""
        assert "MAX_PENDING" in doc or "at most" in doc, f"{cls.__name__}'s docstring states its bound"
        assert "RESYNC" in doc, f"{cls.__name__}'s docstring states its resynchronisation distance"


def mangled(frame: bytes, data: st.DataObject) -> bytes:
    """A frame cut short, with a byte changed, or with bytes inserted."""
    b = bytearray(frame)
    how = data.draw(st.sampled_from(["cut", "flip", "insert"]))
    at = data.draw(st.integers(0, len(b)))
    if how == "cut":
        return bytes(b[:at])
    if how == "flip" and at < len(b):
        b[at] ^= data.draw(st.integers(1, 255))
    else:
        b[at:at] = data.draw(st.binary(min_size=1, max_size=8))
    return bytes(b)


@pytest.mark.parametrize("cls", DECODERS, ids=lambda c: c.__name__)
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_never_raises_stays_bounded_and_accounts_for_every_byte(cls: type[StreamDecoder[Any]],
                                                                data: st.DataObject) -> None:
    frames, _ = SAMPLES[cls]
    pieces = []
    for kind in data.draw(st.lists(st.sampled_from(["garbage", "frame", "mangled"]), max_size=12)):
        pieces.append(data.draw(st.binary(max_size=400)) if kind == "garbage" else
                      data.draw(frames) if kind == "frame" else mangled(data.draw(frames), data))
    d = cls()
    n = 0
    for p in pieces:
        n += len(d.feed(p))
        assert d.pending <= cls.MAX_PENDING
    s = d.stats
    assert s.frames == n and s.bytes_in == sum(map(len, pieces))
    assert s.frame_bytes + s.dropped_bytes + d.pending == s.bytes_in


@pytest.mark.parametrize("cls", DECODERS, ids=lambda c: c.__name__)
def test_a_stream_without_frames_never_grows_past_the_bound(cls: type[StreamDecoder[Any]]) -> None:
    d = cls()
    for _ in range(64):  # the worst case for most: frame starts with lengths never completed
        d.feed(b"\xfa\xff\x32\xff\x1f\xf9" b"\xa5\x5a\x01\x01\xff" b"~^I1|" b"EMUM" b"GD" + b"1" * 1000)
        assert d.pending <= cls.MAX_PENDING
    s = d.stats
    assert s.frame_bytes + s.dropped_bytes + d.pending == s.bytes_in


@pytest.mark.parametrize("cls", DECODERS, ids=lambda c: c.__name__)
@settings(max_examples=100, deadline=None)
@given(data=st.data())
def test_resynchronises_within_its_stated_distance(cls: type[StreamDecoder[Any]],
                                                   data: st.DataObject) -> None:
    frames, key = SAMPLES[cls]
    garbage = data.draw(st.binary(max_size=600))
    templates = data.draw(st.lists(frames, min_size=1, max_size=4))
    good, size = [], 0
    while size < cls.RESYNC + 3 * max(map(len, templates)):  # frames to well past the distance
        good.append(templates[len(good) % len(templates)])
        size += len(good[-1])
    stream = garbage + b"".join(good)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=8)))
    d, out = cls(), []
    for a, b in zip([0, *cuts], [*cuts, len(stream)], strict=True):
        out += d.feed(stream[a:b])
    starts = [len(garbage) + sum(map(len, good[:i])) for i in range(len(good))]
    clean = len(garbage) + cls.RESYNC
    must = [key(cls().feed(f)[0]) for f, at in zip(good, starts, strict=True) if at >= clean]
    assert must and [key(f) for f in out[len(out) - len(must):]] == must


def test_a_decoder_that_does_not_state_its_bounds_is_refused_where_it_is_defined() -> None:
    with pytest.raises(TypeError, match="Unbounded must state MAX_PENDING and RESYNC"):
        class Unbounded(StreamDecoder[bytes]):
            def _decode(self, buf: bytearray) -> list[bytes]:
                return []
