"""SCIP 2.0 codec: golden vectors from the manual, round trips, garbage in."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.protocols import scip2
from core.protocols.scip2 import Command, Measure, Reply, ReplyDecoder, Scan, ScipStatus


def test_golden_checksums_and_encodings() -> None:
    # The status lines and the encoding examples of C-42-03320B.
    assert scip2.with_checksum(b"00") == b"00P"
    assert scip2.with_checksum(b"99") == b"99b"
    assert scip2.with_checksum(b"0E") == b"0Ee"
    assert scip2.encode_int(1234, 2) == b"CB"
    assert scip2.encode_int(5432, 3) == b"1Dh"
    assert scip2.decode_int(b"CB") == 1234 and scip2.decode_int(b"1Dh") == 5432
    assert scip2.encode_int(16_000_000, 4) == b"m2@0"
    assert scip2.encode_int(0, 4) == b"0000" and scip2.encode_int((1 << 24) - 1, 4) == b"oooo"


def test_golden_pp_reply_of_a_utm30lx() -> None:
    # The PP reply as a UTM-30LX sends it: checksums over KEY:VALUE, not over the ';'.
    wire = (b"PP\n00P\nMODL:UTM-30LX;@\nDMIN:23;7\nDMAX:60000;J\nARES:1440;^\nAMIN:0;?\nAMAX:1080;Z\n"
            b"AFRT:540;0\nSCAN:2400;U\n\n")
    items = [("MODL", "UTM-30LX"), ("DMIN", "23"), ("DMAX", "60000"), ("ARES", "1440"), ("AMIN", "0"),
             ("AMAX", "1080"), ("AFRT", "540"), ("SCAN", "2400")]
    assert scip2.encode_info(b"PP", items) == wire
    (reply,) = ReplyDecoder().feed(wire)
    assert isinstance(reply, Reply) and reply.status == "00" and reply.info() == dict(items)
    assert scip2.with_checksum(b"VEND:Hokuyo Automatic Co.,Ltd.")[-1:] == b"["


def test_md_scan_layout() -> None:
    m = Measure("MD", 0, 1080, 1, 0, 0)
    values = np.arange(1081) * 37 % 60000
    wire = scip2.encode_scan(m.command_line().echo, "99", 1000, values, 3)
    lines = wire.split(b"\n")
    assert lines[0] == b"MD0000108001000" and lines[1] == b"99b"
    assert len(lines[2]) == 5  # timestamp: 4 characters + checksum
    data = lines[3:-2]
    assert all(len(x) == 65 for x in data[:-1]) and 1 < len(data[-1]) <= 65  # 64 characters + checksum
    assert sum(len(x) - 1 for x in data) == 3 * 1081
    assert wire.endswith(b"\n\n") and len(wire) == 3372  # 40 scans/s: 135 kB/s


@pytest.mark.parametrize(("params", "status"), [
    ("000010800100", "0C"), ("X000108001000", "01"), ("0000X08001000", "02"), ("00001080X1000", "03"),
    ("0000108101000", "04"), ("0500040001000", "05"), ("00001080010X0", "07"), ("0000108001X00", "06"),
])
def test_measure_parameter_errors(params: str, status: str) -> None:
    with pytest.raises(ScipStatus) as exc:
        scip2.parse_measure(Command("MD", params), 0, 1080)
    assert exc.value.status == status


measures = st.builds(
    lambda cmd, a, n, c, skip, scans: Measure(cmd, a, min(a + n, 1080), c, *(
        (skip, scans) if cmd[1] in "DS" and cmd[0] == "M" else (0, 0))),
    st.sampled_from(["MD", "MS", "GD", "GS"]), st.integers(0, 1080), st.integers(0, 1080),
    st.integers(0, 99), st.integers(0, 9), st.integers(0, 99))


@given(m=measures, stamp=st.integers(0, (1 << 24) - 1), data=st.data())
@settings(max_examples=60, deadline=None)
def test_scan_round_trip(m: Measure, stamp: int, data: st.DataObject) -> None:
    top = (1 << (6 * m.nchars)) - 1
    values = np.array(data.draw(st.lists(st.integers(0, top), min_size=m.count, max_size=m.count)))
    status = "99" if m.streaming else "00"
    assert scip2.parse_measure(m.command_line(), 0, 1080) == m
    (scan,) = ReplyDecoder().feed(scip2.encode_scan(m.command_line().echo, status, stamp, values, m.nchars))
    assert isinstance(scan, Scan)
    assert scan.measure == m and scan.timestamp_ms == stamp and np.array_equal(scan.values, values)


@given(v=st.lists(st.integers(0, (1 << 18) - 1), max_size=300), n=st.sampled_from([3, 4]))
def test_values_round_trip(v: list[int], n: int) -> None:
    assert scip2.decode_values(scip2.encode_values(v, n), n).tolist() == v


def _stream() -> tuple[bytes, list[bytes]]:
    m = Measure("MD", 180, 900, 1, 0, 0)
    msgs = [scip2.encode_reply(m.command_line().echo, "00")]
    echo = m.command_line().echo
    msgs += [scip2.encode_scan(echo, "99", 25 * k, np.full(721, 1000 + k), 3) for k in range(6)]
    msgs.append(scip2.encode_info(b"VV", [("PROT", "SCIP 2.0")]))
    return b"".join(msgs), msgs


@given(cuts=st.lists(st.integers(0, 30000), max_size=20))
def test_any_chunking_decodes_the_same(cuts: list[int]) -> None:
    wire, msgs = _stream()
    d = ReplyDecoder()
    out = []
    last = 0
    for c in [*sorted(c % len(wire) for c in cuts), len(wire)]:
        out += d.feed(wire[last:c])
        last = c
    assert len(out) == len(msgs) and d.stats.dropped_bytes == 0 and d.pending == 0


def wire_size(f: Reply | Scan) -> int:
    if isinstance(f, Scan):
        return len(scip2.encode_scan(f.echo.encode(), f.status, f.timestamp_ms, f.values, f.measure.nchars))
    info = f.echo[:2] in scip2.INFO_COMMANDS  # their lines lost the ';' before the checksum
    return len(scip2.encode_reply(f.echo.encode(), f.status, f.lines)) + (len(f.lines) if info else 0)


@given(where=st.integers(0, 7), garbage=st.binary(min_size=1, max_size=200), data=st.data())
@settings(max_examples=150, deadline=None)
def test_garbage_costs_at_most_the_neighbouring_replies(where: int, garbage: bytes,
                                                       data: st.DataObject) -> None:
    _, msgs = _stream()
    pos = data.draw(st.integers(0, len(msgs[where])))
    hit = msgs[where][:pos] + garbage + msgs[where][pos:]
    d = ReplyDecoder()
    out = d.feed(b"".join([*msgs[:where], hit, *msgs[where + 1:]]))
    good = ReplyDecoder().feed(b"".join(msgs))
    keys = [(f.echo, getattr(f, "timestamp_ms", None)) for f in out]
    expected = [(f.echo, getattr(f, "timestamp_ms", None)) for f in good]
    # Every reply away from the damage survives intact, in order.
    survivors = [k for i, k in enumerate(expected) if abs(i - where) > 1]
    assert [k for k in keys if k in survivors] == survivors
    assert len(out) <= len(msgs) + garbage.count(b"\n\n")
    lost = len(good) - len([k for k in keys if k in expected])
    # every byte is in a frame, dropped (and counted) or pending
    assert d.stats.bytes_in == sum(map(wire_size, out)) + d.stats.dropped_bytes + d.pending
    # what was lost is counted, still pending, or (an echo has no checksum) came through changed
    assert lost == 0 or d.stats.dropped_bytes > 0 or d.stats.bad_checksum or d.stats.malformed or d.pending \
        or any(k not in expected for k in keys)


def test_a_flipped_data_byte_is_counted_and_the_next_scan_survives() -> None:
    _, msgs = _stream()
    broken = bytearray(msgs[2])
    broken[40] ^= 0x01
    d = ReplyDecoder()
    out = d.feed(b"".join(msgs[:2]) + bytes(broken) + b"".join(msgs[3:]))
    assert len(out) == len(msgs) - 1 and d.stats.bad_checksum == 1
    assert [f.timestamp_ms for f in out if isinstance(f, Scan)] == [0, 50, 75, 100, 125]


def test_a_lost_empty_line_costs_one_scan_only() -> None:
    _, msgs = _stream()
    d = ReplyDecoder()
    out = d.feed(b"".join(msgs[:2]) + msgs[2][:-1] + b"".join(msgs[3:]))
    assert [f.timestamp_ms for f in out if isinstance(f, Scan)] == [0, 50, 75, 100, 125]


def test_checksum_valid_nonsense_is_dropped_and_counted_not_raised() -> None:
    # A status byte outside ASCII; a time stamp outside the encoding. Both lines pass their checksums.
    bad = [b"PP\n\xb00P\n\n", b"GD0540054001\n00P\n\x7f\x7f\x7f\x7fl\n0m0=\n\n"]
    d = ReplyDecoder()
    assert d.feed(bad[0]) == [] and d.feed(bad[1]) == []
    assert d.stats.dropped_bytes == sum(map(len, bad)) and d.stats.malformed == 1 and d.pending == 0
    assert d.feed(scip2.encode_reply(b"QT", "00")) == [Reply("QT", "00")]


@given(st.integers(0, 10**12))
def test_decimal_reads_ascii_digits_and_nothing_else(n: int) -> None:
    assert scip2.decimal(str(n)) == n
    for bad in (f"+{n}", f" {n}", f"{n} ", f"{n}_0", "", "\u0661\u0662", "\xb9", "1.0"):
        with pytest.raises(ValueError, match="is not a decimal number"):
            scip2.decimal(bad)


def test_unicode_digits_are_not_parameters() -> None:
    # str.isdigit() takes '¹' (0xB9 in latin-1), which int() refuses.
    with pytest.raises(ScipStatus, match="status 01"):
        scip2.parse_measure(scip2.parse_command(b"MD0\xb900108001000"), 0, 1080)
    with pytest.raises(ScipStatus, match="status 07"):
        scip2.parse_measure(scip2.parse_command(b"MD000010800100\xb2"), 0, 1080)


def test_a_reply_that_never_ends_is_held_only_up_to_the_longest_reply() -> None:
    d = ReplyDecoder()
    lines = scip2.with_checksum(b"0" * 64) + b"\n"
    for _ in range(1000):  # 1 MB of data lines and never the empty line that ends a reply
        d.feed(lines * 16)
        assert d.pending <= scip2.MAX_REPLY
    assert d.stats.other["overflow"] > 0
    m = Measure("MD", 0, scip2.MAX_STEP, 1, 0, 0)  # the longest reply there is
    longest = scip2.encode_scan(m.command_line("t" * 16).echo, "99", 7, np.zeros(m.count, int), 3)
    assert len(longest) == scip2.MAX_REPLY
    (scan,) = d.feed(longest)
    assert isinstance(scan, Scan) and scan.timestamp_ms == 7 and d.pending == 0


COMMANDS = ["BM", "QT", "PP", "II", "VV", "TM1", "MD0180090001000;tag", "%ST"]


@given(cmds=st.lists(st.sampled_from(COMMANDS), max_size=10),
       garbage=st.binary(max_size=50).filter(lambda b: b"\n" not in b and b"\r" not in b))
def test_commands_round_trip_and_resync(cmds: list[str], garbage: bytes) -> None:
    d = scip2.CommandDecoder()
    wire = b"".join(scip2.parse_command(c.encode()).encode() for c in cmds)
    got = d.feed(garbage + b"\n" + wire)
    assert [c.encode() for c in got[1 if garbage else 0:]] == [c.encode() + b"\n" for c in cmds]
