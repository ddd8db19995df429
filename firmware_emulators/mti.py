"""An Xsens MTi on its serial line: the WakeUp/Config/Measurement state machine, the Xbus command set,
MTData2 (MTi-300 class) or legacy MTData (the first-generation MTi), paced by the device's own clock.

Decisions where the manuals are silent (docs/protocols/xbus.md): in Measurement only GoToConfig, Reset
and WakeUpAck are accepted, anything else gets Error 0x04; frame bits (ENU/NED/NWU) change the global
frame of orientation and free acceleration only; rotation matrices are sent row-major.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from core.protocols import xbus
from core.protocols import xbus_mtdata as mtdata
from core.protocols import xbus_mtdata2 as mtdata2
from core.protocols.xbus import ErrorCode, Mid
from core.protocols.xbus_mtdata import OutputSettings
from core.protocols.xbus_mtdata2 import DataId
from firmware_emulators.imu_model import (
    AT_REST,
    MTI_1G,
    MTI_300,
    G,
    ImuErrors,
    ImuModel,
    ImuReading,
    ImuTruth,
    quat_mul,
    quat_to_matrix,
)
from firmware_emulators.rx_timeout import TimedReceiver
from firmware_emulators.serial_device import Emission

__all__ = ["MODELS", "ImuTruth", "MtiEmulator", "MtiModel"]

TICK_HZ = 10_000  # SampleTimeFine
WAKEUP_WINDOW = 0.5  # s for the host to answer WakeUp before the device starts measuring
TX_BUFFER = 512  # bytes of UART transmit buffer (UNVERIFIED); data that does not fit is dropped
BOOT_TIME = 0.1  # s from power-up or Reset to WakeUp (UNVERIFIED; the manuals give no figure)


@dataclass(frozen=True)
class MtiModel:
    name: str
    product_code: str
    device_id: int
    firmware: tuple[int, int, int]
    mtdata2: bool  # False: the first generation, legacy MTData only
    base_rate: int  # Hz: the output clock that every item frequency divides
    errors: ImuErrors
    default_output: tuple[tuple[int, int], ...] = ()


MODELS = {
    "mti-1g": MtiModel("mti-1g", "MTi-28A53G35", 0x00500321, (2, 3, 1), False, 512, MTI_1G),
    "mti-300": MtiModel("mti-300", "MTi-300-2A8G4", 0x03700456, (1, 8, 2), True, 400, MTI_300,
                        ((DataId.PACKET_COUNTER, xbus.FREQ_MAX), (DataId.SAMPLE_TIME_FINE, xbus.FREQ_MAX),
                         (DataId.QUATERNION, 100), (DataId.STATUS_WORD, xbus.FREQ_MAX))),
}

RIDE_ALONG = {DataId.PACKET_COUNTER, DataId.SAMPLE_TIME_FINE, DataId.SAMPLE_TIME_COARSE,
              DataId.STATUS_BYTE, DataId.STATUS_WORD}
MTDATA2_ITEMS = RIDE_ALONG | {DataId.TEMPERATURE, DataId.QUATERNION, DataId.ROTATION_MATRIX,
                              DataId.EULER_ANGLES, DataId.DELTA_V, DataId.ACCELERATION,
                              DataId.FREE_ACCELERATION, DataId.RATE_OF_TURN, DataId.DELTA_Q,
                              DataId.MAGNETIC_FIELD}
# q of the change of global frame from ENU: NED = 180 deg about (1,1,0)/sqrt2, NWU = -90 deg about z.
FRAME_Q = {mtdata2.Frame.ENU: np.array([1.0, 0, 0, 0]),
           mtdata2.Frame.NED: np.array([0.0, math.sqrt(0.5), math.sqrt(0.5), 0.0]),
           mtdata2.Frame.NWU: np.array([math.sqrt(0.5), 0.0, 0.0, -math.sqrt(0.5)])}


def euler_deg(r: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw (Z-Y-X) in degrees from a rotation matrix S -> global."""
    return (math.degrees(math.atan2(r[2, 1], r[2, 2])),
            math.degrees(-math.asin(max(-1.0, min(1.0, r[2, 0])))),
            math.degrees(math.atan2(r[1, 0], r[0, 0])))


def status_word(reading: ImuReading) -> int:
    word = 0x1 | (0x2 if reading.orientation_valid else 0)  # self-test passed, orientation valid
    for i, clipped in enumerate(reading.clipped):
        word |= int(clipped) << (8 + i)
    return word


@dataclass
class Settings:
    """What the device keeps in non-volatile memory (survives Reset)."""

    output: list[tuple[int, int]] = field(default_factory=list)  # MTData2 items as used
    mode: int = mtdata.OutputMode.ORIENTATION
    settings: int = OutputSettings.SAMPLE_COUNTER
    period: int = 1152  # 100 Hz
    skip_factor: int = 0
    baud_code: int = 0x02


class MtiEmulator:
    """SerialDevice for one MTi. Power-up is at harness time `power_on`."""

    def __init__(self, model: str | MtiModel = "mti-1g", *, seed: int = 0, clock_ppm: float = 0.0,
                 power_on: float = 0.0) -> None:
        self.model = MODELS[model] if isinstance(model, str) else model
        self.imu = ImuModel(self.model.errors, seed)
        self.clock_scale = 1.0 + clock_ppm * 1e-6  # device seconds per harness second
        self.stored = Settings(output=list(self.model.default_output))
        self.baudrate = xbus.BAUD_BY_CODE[self.stored.baud_code]
        self.truth = AT_REST
        self.rx = TimedReceiver(xbus.XbusDecoder())
        self.power_on = power_on
        self.tx_overflow = 0  # data messages lost because the baud rate could not carry them
        self._reboot(power_on)

    # ------------------------------------------------------------------ SerialDevice
    def set_truth(self, truth: ImuTruth) -> None:
        self.truth = truth

    def next_event(self) -> float | None:
        if self.state == "booting":
            return self._wakeup_at
        if self.state == "wakeup":
            return self._wakeup_at + WAKEUP_WINDOW
        if self.state == "measurement":
            return self._sample_time(self._n)
        return None

    def step(self, t: float, rx: bytes) -> list[Emission]:
        out: list[Emission] = []
        self._advance(t, out)
        for msg in self.rx.feed(self._device_time(t), rx):
            self._command(t, msg, out)
            self._advance(t, out)
        return out

    def reset(self, t: float) -> None:
        """A reset at harness time t (a brown-out, the watchdog): it boots again and, unless the host
        answers its WakeUp, measures with its stored configuration."""
        self._reboot(t)

    # ------------------------------------------------------------------ time
    def _device_time(self, t: float) -> float:
        return (t - self.power_on) * self.clock_scale

    def _sample_time(self, n: int) -> float:
        return self.power_on + n / self._rate / self.clock_scale

    def _reboot(self, t: float) -> None:
        self.state = "booting"
        self._wakeup_at = t + BOOT_TIME
        self._line_free = t
        self.baudrate = xbus.BAUD_BY_CODE[self.stored.baud_code]

    def _advance(self, t: float, out: list[Emission]) -> None:
        if self.state == "booting" and t >= self._wakeup_at:
            self.state = "wakeup"
            self._send(self._wakeup_at, xbus.encode(Mid.WAKEUP), out)
        if self.state == "wakeup" and t >= self._wakeup_at + WAKEUP_WINDOW:
            self._start_measurement(self._wakeup_at + WAKEUP_WINDOW)
        while self.state == "measurement" and self._sample_time(self._n) <= t:
            ts = self._sample_time(self._n)
            frame = self._sample(ts)
            if frame and self._line_free - ts <= TX_BUFFER * 10 / self.baudrate:
                self._send(ts, frame, out)
            elif frame:
                self.tx_overflow += 1  # the UART buffer is full: the sample is lost, its counter shows it
            self._n += 1

    def _send(self, t: float, frame: bytes, out: list[Emission]) -> None:
        """Bytes leave one after another at the line rate (8N1: 10 bits a byte)."""
        start = max(t, self._line_free)
        self._line_free = start + len(frame) * 10 / self.baudrate
        out.append(Emission(start, frame))

    # ------------------------------------------------------------------ measurement
    def _start_measurement(self, t: float) -> None:
        self.state = "measurement"
        s = self.stored
        self._rate = (self.model.base_rate if self.model.mtdata2
                      else mtdata.LEGACY_PERIOD_HZ / s.period)
        self._n = math.floor(self._device_time(t) * self._rate) + 1  # first whole tick after t
        self._packets = 0
        self._layout = None if self.model.mtdata2 else mtdata.LegacyLayout(s.mode, s.settings)
        self._last_item: dict[int, float] = {}

    def _sample(self, t: float) -> bytes | None:
        s = self.stored
        if self._layout is not None:
            if self._n % (s.skip_factor + 1):
                return None
            reading = self.imu.sample(self._device_time(t), self.truth)
            return xbus.encode(Mid.MTDATA, self._legacy_payload(reading))
        due = [(x, f) for x, f in s.output if mtdata2.base_id(x) not in RIDE_ALONG
               and self._n % (self.model.base_rate // f) == 0]
        if not due and any(mtdata2.base_id(x) not in RIDE_ALONG for x, _ in s.output):
            return None
        reading = self.imu.sample(self._device_time(t), self.truth)
        due_ids = {x for x, _ in due}
        items = [(x, self._item(x, t, reading)) for x, _ in s.output
                 if x in due_ids or mtdata2.base_id(x) in RIDE_ALONG]
        self._packets += 1
        return xbus.encode(Mid.MTDATA2, mtdata2.encode_mtdata2(items))

    def _orientation(self, reading: ImuReading, frame: int) -> np.ndarray:
        q = quat_mul(FRAME_Q[mtdata2.Frame(frame)], reading.q)
        return q if q[0] >= 0 else -q

    def _item(self, xdi: int, t: float, r: ImuReading) -> mtdata2.Value:
        b = mtdata2.base_id(xdi)
        frame = xdi & mtdata2.FRAME_MASK
        dt = t - self._last_item.get(xdi, t - 1.0 / self._rate)
        self._last_item[xdi] = t
        ticks = round(self._device_time(t) * TICK_HZ)
        ints = {DataId.PACKET_COUNTER: self._packets & 0xFFFF, DataId.SAMPLE_TIME_FINE: ticks & 0xFFFFFFFF,
                DataId.SAMPLE_TIME_COARSE: ticks // TICK_HZ, DataId.STATUS_WORD: status_word(r),
                DataId.STATUS_BYTE: status_word(r) & 0xFF}
        if b in ints:
            return ints[DataId(b)]
        if b == DataId.TEMPERATURE:
            return (r.temperature,)
        if b in (DataId.QUATERNION, DataId.ROTATION_MATRIX, DataId.EULER_ANGLES):
            q = self._orientation(r, frame)
            if b == DataId.QUATERNION:
                return tuple(q)
            m = quat_to_matrix(q)
            return tuple(m.ravel()) if b == DataId.ROTATION_MATRIX else euler_deg(m)
        if b == DataId.FREE_ACCELERATION:
            q = self._orientation(r, frame)
            gravity = quat_to_matrix(FRAME_Q[mtdata2.Frame(frame)]) @ [0.0, 0.0, G]
            return tuple(quat_to_matrix(q) @ r.acc - gravity)
        if b == DataId.DELTA_V:
            return tuple(r.acc * dt)
        if b == DataId.DELTA_Q:
            w = float(np.linalg.norm(r.gyr))
            axis = r.gyr / w if w else r.gyr
            return (math.cos(w * dt / 2), *(math.sin(w * dt / 2) * axis))
        vectors = {DataId.ACCELERATION: r.acc, DataId.RATE_OF_TURN: r.gyr, DataId.MAGNETIC_FIELD: r.mag}
        return tuple(vectors[DataId(b)])

    def _legacy_payload(self, r: ImuReading) -> bytes:
        layout = self._layout
        assert layout is not None
        ned = layout.settings & OutputSettings.NED
        q = self._orientation(r, mtdata2.Frame.NED if ned else mtdata2.Frame.ENU)
        count = layout.orientation_count  # only the form the layout sends is computed
        if count == 4:
            orient: tuple[float, ...] = tuple(q)
        else:
            m = quat_to_matrix(q)
            orient = euler_deg(m) if count == 3 else tuple(m.ravel())
        sample = mtdata.LegacySample(r.temperature, tuple(r.acc), tuple(r.gyr), tuple(r.mag),
                                   orient, (0, 0), status_word(r) & 0xFF, self._n & 0xFFFF)
        return mtdata.encode_mtdata(layout, sample)

    # ------------------------------------------------------------------ commands
    def _reply(self, t: float, mid: int, data: bytes, out: list[Emission]) -> None:
        self._send(t, xbus.encode(xbus.Message(mid, data)), out)

    def _error(self, t: float, code: int, out: list[Emission]) -> None:
        self._send(t, xbus.encode_error(code), out)

    def _command(self, t: float, msg: xbus.Message, out: list[Emission]) -> None:
        mid, data = msg.mid, msg.data
        if mid == Mid.RESET:
            self._reply(t, Mid.RESET_ACK, b"", out)
            self._reboot(self._line_free)
            return
        if self.state == "booting":
            return  # not listening yet
        if mid == Mid.WAKEUP_ACK:
            if self.state == "wakeup":
                self.state = "config"
            return
        if mid == Mid.GOTO_CONFIG:
            self.state = "config"
            self._reply(t, Mid.GOTO_CONFIG_ACK, b"", out)
            return
        if self.state != "config":
            self._error(t, ErrorCode.INVALID_MESSAGE, out)
            return
        handler = self._handlers().get(mid)
        if handler is None:
            self._error(t, ErrorCode.INVALID_MESSAGE, out)
            return
        result = handler(data)
        if isinstance(result, ErrorCode):
            self._error(t, result, out)
        else:
            self._reply(t, xbus.ack_of(mid), result, out)
            if mid == Mid.GOTO_MEASUREMENT:
                self._start_measurement(self._line_free)

    def _handlers(self) -> dict[int, Callable[[bytes], bytes | ErrorCode]]:
        common: dict[int, Callable[[bytes], bytes | ErrorCode]] = {
                  Mid.GOTO_MEASUREMENT: self._goto_measurement, Mid.REQ_DID: self._req_did,
                  Mid.REQ_PRODUCT_CODE: self._req_product_code, Mid.REQ_FW_REV: self._req_fw,
                  Mid.BAUDRATE: self._baudrate, Mid.REQ_CONFIGURATION: self._req_configuration,
                  Mid.REQ_DATA_LENGTH: self._req_data_length}
        if self.model.mtdata2:
            common[Mid.OUTPUT_CONFIGURATION] = self._output_configuration
        else:
            common.update({Mid.OUTPUT_MODE: self._output_mode, Mid.OUTPUT_SETTINGS: self._output_settings,
                           Mid.PERIOD: self._period, Mid.SKIP_FACTOR: self._skip_factor})
        return common

    @staticmethod
    def _empty(data: bytes, value: bytes) -> bytes | ErrorCode:
        return value if not data else ErrorCode.INVALID_PARAMETER

    def _goto_measurement(self, data: bytes) -> bytes | ErrorCode:
        return self._empty(data, b"")

    def _req_did(self, data: bytes) -> bytes | ErrorCode:
        return self._empty(data, struct.pack(">I", self.model.device_id))

    def _req_product_code(self, data: bytes) -> bytes | ErrorCode:
        return self._empty(data, self.model.product_code.encode("ascii"))

    def _req_fw(self, data: bytes) -> bytes | ErrorCode:
        return self._empty(data, bytes(self.model.firmware))

    def _mtdata_length(self) -> int:
        s = self.stored
        return 0 if self.model.mtdata2 else mtdata.LegacyLayout(s.mode, s.settings).size

    def _req_data_length(self, data: bytes) -> bytes | ErrorCode:
        return self._empty(data, struct.pack(">H", self._mtdata_length()))

    def _req_configuration(self, data: bytes) -> bytes | ErrorCode:
        s = self.stored
        period = s.period if not self.model.mtdata2 else mtdata.LEGACY_PERIOD_HZ // self.model.base_rate
        return self._empty(data, xbus.encode_configuration(xbus.Configuration(
            self.model.device_id, period, s.skip_factor, mtdata_length=self._mtdata_length(),
            output_mode=0 if self.model.mtdata2 else s.mode,
            output_settings=0 if self.model.mtdata2 else s.settings)))

    def _baudrate(self, data: bytes) -> bytes | ErrorCode:
        if not data:
            return bytes((self.stored.baud_code,))
        if len(data) != 1 or data[0] not in xbus.BAUD_BY_CODE:
            return ErrorCode.INVALID_BAUDRATE
        self.stored.baud_code = data[0]  # applied at the next Reset, as host software expects
        return b""

    def _output_configuration(self, data: bytes) -> bytes | ErrorCode:
        if data:
            try:
                wanted = xbus.decode_output_configuration(data)
            except xbus.XbusError:
                return ErrorCode.INVALID_PARAMETER
            used = self._used_configuration(wanted)
            if used is None:
                return ErrorCode.INVALID_PARAMETER
            self.stored.output = used
        reported = [(x, xbus.FREQ_MAX if mtdata2.base_id(x) in RIDE_ALONG else f)
                    for x, f in self.stored.output]
        return xbus.encode_output_configuration(reported)

    def _used_configuration(self, wanted: Sequence[tuple[int, int]]) -> list[tuple[int, int]] | None:
        """The configuration the device will run: each frequency rounded to a divisor of the base rate."""
        base = self.model.base_rate
        divisors = [base // d for d in range(1, base + 1) if base % d == 0]
        used: list[tuple[int, int]] = []
        for xdi, freq in wanted:
            if mtdata2.base_id(xdi) not in MTDATA2_ITEMS or freq == 0 or any(x == xdi for x, _ in used):
                return None
            f = base if freq == xbus.FREQ_MAX else min(divisors, key=lambda d: (abs(d - freq), -d))
            used.append((xdi, f))
        return used

    def _set_u16(self, data: bytes, name: str, valid: range) -> bytes | ErrorCode:
        if not data:
            return struct.pack(">H", getattr(self.stored, name))
        if len(data) != 2:
            return ErrorCode.INVALID_PARAMETER
        value = struct.unpack(">H", data)[0]
        if value not in valid:
            return ErrorCode.INVALID_PERIOD if name == "period" else ErrorCode.INVALID_PARAMETER
        setattr(self.stored, name, value)
        return b""

    def _output_mode(self, data: bytes) -> bytes | ErrorCode:
        if data and len(data) == 2 and struct.unpack(">H", data)[0] & ~mtdata.LEGACY_MODES:
            return ErrorCode.INVALID_PARAMETER  # raw, GPS, position, velocity: not on this MTi
        return self._set_u16(data, "mode", range(1 << 16))

    def _output_settings(self, data: bytes) -> bytes | ErrorCode:
        if not data:
            return struct.pack(">I", self.stored.settings)
        if len(data) != 4:
            return ErrorCode.INVALID_PARAMETER
        value = struct.unpack(">I", data)[0]
        try:
            mtdata.LegacyLayout(self.stored.mode, value)
        except xbus.XbusError:
            return ErrorCode.INVALID_PARAMETER
        self.stored.settings = value
        return b""

    def _period(self, data: bytes) -> bytes | ErrorCode:
        return self._set_u16(data, "period", range(mtdata.LEGACY_MIN_PERIOD, 1 << 16))

    def _skip_factor(self, data: bytes) -> bytes | ErrorCode:
        return self._set_u16(data, "skip_factor", range(1 << 16))
