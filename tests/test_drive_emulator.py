"""The CiA 402 drive emulator, stepped on the harness's clock with frames built by the CiA 301 codec."""

from __future__ import annotations

import itertools
import math
import struct
from collections.abc import Sequence

import pytest

from core.protocols import canopen as co
from firmware_emulators.can_device import CanFrame
from firmware_emulators.cia402 import Cia402Drive
from firmware_emulators.cia402.power import State

NODE = 3


class Host:
    """A minimal master: sends frames at harness time t and steps the drive."""

    def __init__(self) -> None:
        self.drive = Cia402Drive(NODE)
        self.t = 0.0
        self.seen: list[CanFrame] = []

    def run(self, until: float, frames: Sequence[tuple[int, bytes]] = ()) -> list[CanFrame]:
        rx = [CanFrame(self.t, i, d) for i, d in frames]
        out = self.drive.step(until, rx)
        self.t = until
        self.seen += out
        return out

    def sdo(self, request: bytes) -> bytes:
        out = [f for f in self.run(self.t + 0.001, [(0x600 + NODE, request)]) if f.can_id == 0x580 + NODE]
        assert len(out) == 1
        return out[0].data

    def write(self, index: int, sub: int, value: bytes) -> bytes:
        return self.sdo(co.sdo_download_request(index, sub, value))

    def read(self, index: int, sub: int) -> bytes:
        return self.sdo(co.sdo_upload_request(index, sub))

    def u16(self, index: int) -> int:
        return int(struct.unpack_from("<H", self.read(index, 0), 4)[0])

    def cw(self, value: int) -> None:
        assert self.write(0x6040, 0, struct.pack("<H", value))[0] == 0x60

    def nmt(self, cmd: co.NmtCommand) -> list[CanFrame]:
        return self.run(self.t + 0.001, [co.nmt(cmd, NODE)])

    def enable(self, mode: int) -> None:
        assert self.write(0x6060, 0, bytes([mode]))[0] == 0x60
        for cw in (0x06, 0x07, 0x0F):
            self.cw(cw)
        assert self.drive.power.state is State.OPERATION_ENABLED


@pytest.fixture
def host() -> Host:
    h = Host()
    h.run(0.1)
    return h


def abort_code(reply: bytes) -> int:
    assert reply[0] == 0x80
    return int(struct.unpack_from("<I", reply, 4)[0])


def test_boot_up_heartbeat_nmt_states_and_reset() -> None:
    h = Host()
    assert h.run(0.049) == []
    assert [(f.can_id, f.data) for f in h.run(0.051)] == [(0x703, b"\x00")]  # boot-up after 50 ms
    assert h.run(0.5) == []  # 0x1017 = 0: no heartbeat
    h.write(0x1017, 0, struct.pack("<H", 100))
    beats = [f for f in h.run(1.0015) if f.can_id == 0x703]
    assert [f.data for f in beats] == [b"\x7f"] * 5 and beats[1].t - beats[0].t == pytest.approx(0.1)
    h.nmt(co.NmtCommand.START)
    assert h.run(1.1015)[-1].data == b"\x05"
    h.nmt(co.NmtCommand.STOP)
    assert h.run(1.2015)[-1].data == b"\x04"
    assert h.run(h.t + 0.001, [(0x600 + NODE, co.sdo_upload_request(0x1000, 0))]) == []  # no SDO when STOPPED
    h.nmt(co.NmtCommand.RESET_NODE)
    out = h.run(h.t + 0.2)
    assert [(f.can_id, f.data) for f in out] == [(0x703, b"\x00")]  # boot-up; 0x1017 back to 0
    assert h.u16(0x1017) == 0


def test_identity_and_segmented_upload(host: Host) -> None:
    assert host.read(0x1000, 0) == co.sdo_upload_response(0x1000, 0, struct.pack("<I", 0x00020192))
    assert struct.unpack_from("<I", host.read(0x1018, 4), 4)[0] == 0x4C480000 + NODE
    first = host.read(0x1008, 0)
    assert first[0] == 0x41
    size = struct.unpack_from("<I", first, 4)[0]
    text, toggle = b"", 0
    while True:
        seg = host.sdo(bytes([0x60 | toggle << 4]) + bytes(7))
        assert seg[0] >> 4 & 1 == toggle
        text += seg[1:8 - (seg[0] >> 1 & 7)]
        toggle ^= 1
        if seg[0] & 1:
            break
    assert text == b"lead-hil CiA 402 wheel drive" and len(text) == size
    # a wrong toggle bit aborts with 0x05030000
    host.read(0x1008, 0)
    assert abort_code(host.sdo(bytes([0x70]) + bytes(7))) == co.SdoAbort.TOGGLE


def test_segmented_download_and_stalled_transfer(host: Host) -> None:
    assert host.sdo(bytes([0x21, 0x83, 0x60, 0x00, 4, 0, 0, 0]))[0] == 0x60
    assert host.sdo(bytes([0x00 | (3 << 1) | 1]) + struct.pack("<I", 123456) + bytes(3))[0] == 0x20
    assert struct.unpack_from("<I", host.read(0x6083, 0), 4)[0] == 123456
    host.read(0x1008, 0)  # start a segmented upload and let it stall
    out = host.run(host.t + 1.5)
    assert [abort_code(f.data) for f in out if f.can_id == 0x580 + NODE] == [co.SdoAbort.TIMEOUT]


@pytest.mark.parametrize(("request_", "code"), [
    (co.sdo_upload_request(0x1234, 0), co.SdoAbort.NO_OBJECT),
    (co.sdo_upload_request(0x1018, 9), co.SdoAbort.NO_SUBINDEX),
    (co.sdo_upload_request(0x6040, 1), co.SdoAbort.NO_SUBINDEX),
    (co.sdo_download_request(0x1000, 0, bytes(4)), co.SdoAbort.READ_ONLY),
    (co.sdo_download_request(0x6040, 0, bytes(4)), co.SdoAbort.LENGTH_TOO_HIGH),
    (co.sdo_download_request(0x6083, 0, bytes(2)), co.SdoAbort.LENGTH_TOO_LOW),
    (co.sdo_download_request(0x6060, 0, bytes([5])), co.SdoAbort.VALUE_RANGE),  # mode not in 0x6502
    (co.sdo_download_request(0x605A, 0, struct.pack("<h", 9)), co.SdoAbort.VALUE_TOO_HIGH),
    (co.sdo_download_request(0x1600, 1, struct.pack("<I", 0x60410010)), co.SdoAbort.DEVICE_STATE),
    (bytes([0xC0]) + bytes(7), co.SdoAbort.BAD_COMMAND),  # block upload is not offered
])
def test_sdo_aborts(host: Host, request_: bytes, code: int) -> None:
    assert abort_code(host.sdo(request_)) == code


def test_pdo_remapping_rules(host: Host) -> None:
    w = host.write
    assert abort_code(w(0x1A00, 0, b"\x00")) == co.SdoAbort.DEVICE_STATE  # TPDO1 is valid
    assert w(0x1800, 1, struct.pack("<I", 0x80000183))[0] == 0x60  # invalidate
    assert w(0x1A00, 0, b"\x00")[0] == 0x60
    assert abort_code(w(0x1A00, 1, struct.pack("<I", 0x10000020))) == co.SdoAbort.NOT_MAPPABLE
    assert abort_code(w(0x1A00, 1, struct.pack("<I", 0x60410020))) == co.SdoAbort.LENGTH_MISMATCH
    for sub, entry in enumerate((0x60640020, 0x606C0020, 0x60410010), start=1):
        assert w(0x1A00, sub, struct.pack("<I", entry))[0] == 0x60
    assert abort_code(w(0x1A00, 0, b"\x03")) == co.SdoAbort.PDO_TOO_LONG  # 80 bits
    assert w(0x1A00, 0, b"\x02")[0] == 0x60
    assert w(0x1800, 1, struct.pack("<I", 0x183))[0] == 0x60  # valid again
    assert abort_code(w(0x1800, 1, struct.pack("<I", 0x184))) == co.SdoAbort.VALUE_RANGE  # not while valid
    assert host.drive.tpdos[0].entries() == [(0x6064, 0, 32), (0x606C, 0, 32)]


def test_golden_pdo_frames(host: Host) -> None:
    """The default maps (EDS) against CiA 301/402: COB-IDs 0x200/0x180 + node, little-endian objects."""
    h = host
    assert [(p.cob_id, p.valid) for p in h.drive.rpdos[:2]] == [(0x203, True), (0x303, False)]
    assert [(p.cob_id, p.valid) for p in h.drive.tpdos[:3]] == [(0x183, True), (0x283, True), (0x383, False)]
    h.nmt(co.NmtCommand.START)
    h.run(h.t + 0.001, [(0x203, bytes.fromhex("0600a08601ff"))])  # shutdown, target 0xFF0186A0 (negative)
    assert h.drive.store[(0x6040, 0)] == 0x0006 and h.drive.store[(0x60FF, 0)] == 0xFF0186A0 - 2**32
    h.run(h.t + 0.001, [(0x203, bytes.fromhex("0f00a0860100"))])  # enable operation, 100 000 inc/s
    assert h.drive.store[(0x60FF, 0)] == 100_000
    assert h.drive.power.state is State.OPERATION_ENABLED
    assert h.drive.tpdos[0].pack() == struct.pack("<Hi", h.drive.store[(0x6041, 0)],
                                                  h.drive.store[(0x606C, 0)])
    assert h.drive.tpdos[0].pack()[:2] == bytes.fromhex("3702")  # 0x0237: OPERATION ENABLED, voltage, remote


def test_sync_driven_pdos(host: Host) -> None:
    h = host
    h.write(0x1400, 2, b"\x01")  # RPDO1 synchronous
    h.write(0x1800, 2, b"\x02")  # TPDO1 every second SYNC
    h.write(0x1801, 1, struct.pack("<I", 0x80000283))  # TPDO2 off
    h.enable(9)
    h.nmt(co.NmtCommand.START)
    h.run(h.t + 0.05)
    rpdo = struct.pack("<Hi", 0x0F, 500_000)
    h.run(h.t + 0.01, [(0x203, rpdo)])
    assert h.drive.store[(0x60FF, 0)] == 0  # synchronous RPDO data waits for the SYNC
    tpdos = []
    for _ in range(6):
        tpdos += [f for f in h.run(h.t + 0.01, [(0x080, b"")]) if f.can_id == 0x183]
    assert h.drive.store[(0x60FF, 0)] == 500_000
    assert len(tpdos) == 3  # every second SYNC
    sw, velocity = struct.unpack("<Hi", tpdos[-1].data)
    assert sw & 0x6F == 0x27 and velocity == pytest.approx(500_000, rel=0.02)


def test_event_driven_tpdo_respects_the_inhibit_time(host: Host) -> None:
    h = host
    h.enable(9)
    h.nmt(co.NmtCommand.START)
    h.write(0x60FF, 0, struct.pack("<i", 2_000_000))
    out = [f for f in h.run(h.t + 1.0) if f.can_id == 0x183]  # type 255, inhibit 10 ms, timer 100 ms
    gaps = [b.t - a.t for a, b in itertools.pairwise(out)]
    assert 9 <= len(out) <= 101 and min(gaps) >= 0.01 - 1e-9 and max(gaps) <= 0.1 + 0.0011  # 1 ms ticks


def test_csv_and_pv_velocity_and_the_wheel(host: Host) -> None:
    h = host
    h.enable(9)
    counts = 1_000_000  # increments/s = 1e6 / 262144 rev/s at the motor
    h.write(0x60FF, 0, struct.pack("<i", counts))
    h.run(h.t + 0.3)
    motor = counts / 262144 * 2 * math.pi
    assert h.drive.truth().speed == pytest.approx(motor / 10, rel=0.01)
    assert struct.unpack_from("<i", h.read(0x606C, 0), 4)[0] == pytest.approx(counts, rel=0.01)
    # PV: the profile acceleration 0x6083 sets how long the change takes
    h.write(0x6060, 0, b"\x03")
    h.write(0x6083, 0, struct.pack("<I", 5_000_000))
    h.write(0x60FF, 0, struct.pack("<i", 3_500_000))
    h.run(h.t + 0.2)
    v = struct.unpack_from("<i", h.read(0x606C, 0), 4)[0]
    assert v == pytest.approx(2_000_000, rel=0.05)  # 1e6 + 5e6 * 0.2
    h.run(h.t + 0.4)
    assert h.u16(0x6041) & 0x0400  # target reached


@pytest.mark.parametrize(("option", "final"), [(2, State.SWITCH_ON_DISABLED), (6, State.QUICK_STOP_ACTIVE)])
def test_quick_stop_ramp(host: Host, option: int, final: State) -> None:
    h = host
    h.write(0x605A, 0, struct.pack("<h", option))
    h.write(0x6085, 0, struct.pack("<I", 10_000_000))
    h.enable(9)
    h.write(0x60FF, 0, struct.pack("<i", 2_000_000))
    h.run(h.t + 0.3)
    h.cw(0x02)
    assert h.drive.power.state is State.QUICK_STOP_ACTIVE
    h.run(h.t + 0.1)
    assert h.drive.motor.omega > 0  # 2e6 / 1e7 = 0.2 s of ramp
    h.run(h.t + 0.2)
    assert abs(h.drive.motor.omega) < 0.5 and h.drive.power.state is final


def test_over_current_fault_emcy_and_reset(host: Host) -> None:
    h = host
    h.write(0x2001, 0, struct.pack("<I", 0xFFFFFFFF))  # no following error: over-current comes first
    h.enable(9)
    h.drive.set_truth(-80.0)  # N m at the wheel: more than 10 x 4.5 N m can hold
    out = h.run(h.t + 0.5)
    assert h.drive.power.state is State.FAULT_REACTION_ACTIVE  # braking against the load ...
    out += h.run(h.t + 1.0)
    emcy = [f.data for f in out if f.can_id == 0x80 + NODE]
    assert emcy == [co.emcy(NODE, 0x2310, 0x03)[1]]
    assert h.drive.power.state is State.FAULT and h.u16(0x603F) == 0x2310  # ... then off after 1 s
    h.drive.set_truth(0.0)
    h.cw(0x00)
    h.cw(0x80)  # rising edge of bit 7
    assert h.drive.power.state is State.SWITCH_ON_DISABLED and h.u16(0x603F) == 0
    assert co.emcy(NODE, 0, 0)[1] in [f.data for f in h.seen if f.can_id == 0x80 + NODE]


def test_following_error_fault(host: Host) -> None:
    h = host
    h.write(0x2001, 0, struct.pack("<I", 10_000))  # window: 10 000 increments/s
    h.write(0x2002, 0, struct.pack("<H", 5))  # for 5 ms
    h.enable(9)
    h.write(0x60FF, 0, struct.pack("<i", 15_000_000))  # a step the motor cannot follow at once
    out = h.run(h.t + 0.3)
    assert [f.data[:2] for f in out if f.can_id == 0x80 + NODE] == [b"\x11\x86"]
    assert h.drive.power.state is State.FAULT


def test_a_harness_injected_fault_takes_the_fault_path(host: Host) -> None:
    h = host
    h.nmt(co.NmtCommand.START)
    h.enable(9)
    h.drive.inject_fault(0x5530)  # e.g. an EEPROM fault of a scenario
    out = h.run(h.t + 0.3)
    assert [f.data for f in out if f.can_id == 0x80 + NODE] == [co.emcy(NODE, 0x5530, 0x21)[1]]
    assert h.drive.power.state is State.FAULT and h.u16(0x603F) == 0x5530


@pytest.mark.parametrize(("option", "final"), [(1, State.FAULT), (2, State.SWITCH_ON_DISABLED),
                                               (3, State.SWITCH_ON_DISABLED), (0, State.OPERATION_ENABLED)])
def test_a_lost_sync_is_the_abort_connection_reaction(host: Host, option: int, final: State) -> None:
    """Armed by a SYNC in Operation Enabled, the watchdog trips after 5 x 0x1006 without one and the drive
    reacts as 0x6007 says: 1 its fault (EMCY 0x8100), 2 disable voltage, 3 quick stop, 0 nothing."""
    h = host
    h.nmt(co.NmtCommand.START)
    h.write(0x1006, 0, struct.pack("<I", 20_000))  # 20 ms
    h.write(0x6007, 0, struct.pack("<h", option))
    h.enable(9)
    for _ in range(10):  # SYNCs every 20 ms: nothing happens
        h.run(h.t + 0.02, [(co.SYNC_ID, b"")])
    assert h.drive.power.state is State.OPERATION_ENABLED
    h.run(h.t + 0.079)  # the last SYNC came at the start of the last 20 ms step
    assert h.drive.power.state is State.OPERATION_ENABLED  # 99 ms since the last: within 5 periods
    out = h.run(h.t + 0.5)
    assert h.drive.power.state is final
    emcy = [f.data[:2] for f in out if f.can_id == 0x80 + NODE]
    assert emcy == ([b"\x00\x81"] if option == 1 else [])


def test_without_a_cycle_period_no_sync_is_watched(host: Host) -> None:
    h = host
    h.nmt(co.NmtCommand.START)
    h.enable(9)
    h.run(h.t + 0.02, [(co.SYNC_ID, b"")])
    h.run(h.t + 5.0)
    assert h.drive.power.state is State.OPERATION_ENABLED
