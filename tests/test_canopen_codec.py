"""CiA 301 frames: golden vectors from the standard's tables, round trips, garbage in."""

from __future__ import annotations

import struct

from hypothesis import given
from hypothesis import strategies as st

from core.protocols import canopen as co


def test_golden_nmt_heartbeat_sync_emcy() -> None:
    # CiA 301 7.2.8.3.1: NMT is COB-ID 0, [command specifier, node id]; node 0 addresses all nodes
    assert co.nmt(co.NmtCommand.START, 5) == (0x000, bytes([0x01, 0x05]))
    assert co.nmt(co.NmtCommand.RESET_COMMUNICATION, 0) == (0x000, bytes([0x82, 0x00]))
    assert co.decode_nmt(bytes([0x80, 0x7F])) == (co.NmtCommand.ENTER_PRE_OPERATIONAL, 0x7F)
    assert co.decode_nmt(bytes([0x03, 0x01])) is None
    # boot-up and heartbeat: 0x700 + node, one state byte
    assert co.heartbeat(5, co.NmtState.BOOTUP) == (0x705, b"\x00")
    assert co.heartbeat(5, co.NmtState.OPERATIONAL) == (0x705, b"\x05")
    assert co.heartbeat(1, co.NmtState.PRE_OPERATIONAL) == (0x701, b"\x7f")
    assert co.heartbeat(127, co.NmtState.STOPPED) == (0x77F, b"\x04")
    # EMCY: 0x80 + node, error code LE, error register, 5 manufacturer bytes
    assert co.emcy(2, 0x8611, 0x21) == (0x082, bytes.fromhex("1186210000000000"))
    assert co.decode_emcy(bytes.fromhex("1023030102030405")) == (0x2310, 0x03, bytes.fromhex("0102030405"))


def test_golden_sdo_expedited() -> None:
    # upload request for 0x1000:00; a 4-byte expedited reply (0x43) carrying 0x00020192
    assert co.sdo_upload_request(0x1000, 0) == bytes.fromhex("4000100000000000")
    assert co.sdo_upload_response(0x1000, 0, struct.pack("<I", 0x00020192)) == bytes.fromhex(
        "4300100092010200")
    # 1, 2, 3 bytes: 0x4F, 0x4B, 0x47
    assert co.sdo_upload_response(0x1001, 0, b"\x00")[:1] == b"\x4f"
    assert co.sdo_upload_response(0x6041, 0, b"\x37\x02")[:1] == b"\x4b"
    assert co.sdo_upload_response(0x2000, 1, b"abc")[:1] == b"\x47"
    # download: 0x2F / 0x2B / 0x27 / 0x23 for 1 / 2 / 3 / 4 bytes; the reply is 0x60
    assert co.sdo_download_request(0x6040, 0, b"\x0f\x00") == bytes.fromhex("2b4060000f000000")
    assert co.sdo_download_request(0x6060, 0, b"\x09") == bytes.fromhex("2f60600009000000")
    assert co.sdo_download_request(0x60FF, 0, struct.pack("<i", -1)) == bytes.fromhex("23ff6000ffffffff")
    assert co.sdo_download_response(0x6040, 0) == bytes.fromhex("6040600000000000")
    # abort: 0x80, the multiplexer, the U32 code (0x06020000: object does not exist)
    assert co.sdo_abort(0x1234, 0x56, co.SdoAbort.NO_OBJECT) == bytes.fromhex("8034125600000206")
    assert co.decode_sdo_response(bytes.fromhex("8034125600000206")) == ("abort", 0x1234, 0x56, 0x06020000)
    assert co.decode_sdo_response(bytes.fromhex("4300100092010200")) == (
        "upload", 0x1000, 0, bytes.fromhex("92010200"))


def test_golden_sdo_segmented() -> None:
    # initiate segmented upload: 0x41, size indicated (28 bytes)
    assert co.sdo_upload_response(0x1008, 0, b"x" * 28) == bytes.fromhex("410810001c000000")
    assert co.sdo_upload_response(0x1008, 0, b"") == bytes.fromhex("4108100000000000")  # empty string
    # segments: toggle in bit 4, 7-n unused bytes in bits 1-3, c = last in bit 0
    assert co.sdo_upload_segment_response(0, b"lead-hi", False) == b"\x00lead-hi"
    assert co.sdo_upload_segment_response(1, b"ve", True) == b"\x1bve\x00\x00\x00\x00\x00"
    assert co.sdo_download_segment_response(1) == bytes.fromhex("3000000000000000")
    seg = co.decode_sdo_request(bytes.fromhex("1b01020000000000"))
    assert (seg.kind, seg.toggle, seg.last, seg.data) == ("download-segment", 1, True, b"\x01\x02")
    start = co.decode_sdo_request(bytes.fromhex("2108100010000000"))
    assert (start.kind, start.index, start.size) == ("download-start", 0x1008, 16)
    assert co.decode_sdo_request(bytes.fromhex("6000000000000000")).kind == "upload-segment"
    assert co.decode_sdo_request(bytes.fromhex("a000100000000000")).kind == "unsupported"  # block


@given(st.integers(0, 0xFFFF), st.integers(0, 0xFF), st.binary(min_size=1, max_size=4))
def test_expedited_download_round_trip(index: int, sub: int, value: bytes) -> None:
    req = co.decode_sdo_request(co.sdo_download_request(index, sub, value))
    assert (req.kind, req.index, req.subindex, req.data, req.size) == ("download", index, sub, value,
                                                                       len(value))


@given(st.integers(0, 0xFFFF), st.integers(0, 0xFF), st.binary(min_size=1, max_size=4))
def test_expedited_upload_round_trip(index: int, sub: int, value: bytes) -> None:
    assert co.decode_sdo_response(co.sdo_upload_response(index, sub, value)) == ("upload", index, sub,
                                                                                   value)


@given(st.binary(max_size=12))
def test_garbage_never_raises(data: bytes) -> None:
    req = co.decode_sdo_request(data)
    assert req.kind in ("download", "download-start", "download-segment", "upload", "upload-segment",
                        "abort", "unsupported")
    if len(data) != 8:
        assert req.kind == "unsupported"
    co.decode_sdo_response(data)
    co.decode_nmt(data)
    co.decode_emcy(data)
