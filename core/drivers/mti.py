"""Host driver for an Xsens MTi (either generation), as the low-level manual prescribes.

`configure()` puts the device in Config, identifies it, sets the outputs the core needs (MTData2 via
SetOutputConfiguration; a first-generation MTi answers that with Error 0x04 and is set up with
OutputMode/OutputSettings/Period instead), reads back what the device will actually send, and starts
Measurement. `read()` never raises: it resynchronises, timestamps each sample from the device's clock
(SampleTimeFine, or the legacy sample counter) and counts gaps, errors and malformed messages.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

from core.drivers.errors import DeviceError
from core.drivers.serialport import SerialLike, discard_input, open_port, read_some
from core.drivers.unwrap import Unwrap
from core.protocols import xbus
from core.protocols import xbus_mtdata as mtdata
from core.protocols import xbus_mtdata2 as mtdata2
from core.protocols.xbus import ErrorCode, Mid
from core.protocols.xbus_mtdata import OutputMode, OutputSettings
from core.protocols.xbus_mtdata2 import DataId

Reals = tuple[float, ...]

# Asked of an MTData2 device: float32, ENU. Counters, time and status ride along with every packet.
OUTPUTS = (DataId.PACKET_COUNTER, DataId.SAMPLE_TIME_FINE, DataId.QUATERNION, DataId.ACCELERATION,
           DataId.RATE_OF_TURN, DataId.MAGNETIC_FIELD, DataId.STATUS_WORD)
RIDE_ALONG = (DataId.PACKET_COUNTER, DataId.SAMPLE_TIME_FINE, DataId.STATUS_WORD)
LEGACY_MODE = OutputMode.CALIBRATED | OutputMode.ORIENTATION | OutputMode.STATUS
LEGACY_SETTINGS = OutputSettings.SAMPLE_COUNTER  # quaternion, float32, ENU, acc+gyr+mag
TICK_HZ = 10_000  # SampleTimeFine
JUMP_S = 60.0  # a longer step of SampleTimeFine is a restart, not lost samples (frames are checksummed)


def _counters() -> tuple[Unwrap, Unwrap]:
    """The packet (or sample) counter and SampleTimeFine. The counter's bound is half its range: at
    2 kHz, JUMP_S would be more than a wrap."""
    return Unwrap(16, 1 << 15), Unwrap(32, round(JUMP_S * TICK_HZ))


class MtiError(DeviceError):
    """The device did not accept the configuration (raised by configure(), never by read())."""


class MtiReplyError(MtiError):
    """The device answered a request with an Error message."""

    def __init__(self, request: int, code: int) -> None:
        super().__init__(f"{Mid(request).name}: device answered Error {code:#04x}")
        self.code = code


@dataclass(frozen=True)
class DeviceInfo:
    device_id: int
    product_code: str
    firmware: tuple[int, ...]
    mtdata2: bool
    rate_hz: float  # the output rate the device reported back
    output: tuple[tuple[int, int], ...] = ()  # MTData2 items as the device will send them


@dataclass(frozen=True)
class ImuSample:
    t: float  # device time (s) since its power-up, from SampleTimeFine or the sample counter
    counter: int  # packet (MTData2) or sample (legacy) counter, unwrapped
    acc: Reals | None  # m/s^2, sensor frame (3)
    gyr: Reals | None  # rad/s, sensor frame (3)
    mag: Reals | None  # normalised (3)
    q: Reals | None  # orientation sensor -> ENU (w, x, y, z)
    status: int | None


@dataclass
class MtiStats:
    samples: int = 0
    gaps: int = 0  # counter jumps
    missed: int = 0  # samples lost in those jumps
    jumps: int = 0  # samples dropped because their counter or time jumped (see JUMP_S)
    errors: dict[int, int] = field(default_factory=dict)  # Error messages by code
    unexpected: int = 0  # well-formed messages that are not data
    malformed: int = 0  # data messages whose contents do not parse
    port_errors: int = 0
    stale_bytes: int = 0  # input discarded before configuring (what piled up while nobody read)


class MtiDriver:
    def __init__(self, port: SerialLike, *, rate_hz: float = 100.0, idle_reads: int = 20) -> None:
        """`port` is open; `idle_reads` empty reads (each bounded by the port timeout) end a wait."""
        self.port = port
        self.rate_hz = rate_hz
        self.idle_reads = idle_reads
        self.decoder = xbus.XbusDecoder()
        self.stats = MtiStats()
        self.info: DeviceInfo | None = None
        self._layout: mtdata.LegacyLayout | None = None
        self._period = 0.0  # s per sample counter step (legacy)
        self._step = 1  # expected counter step
        self._counter, self._time = _counters()

    @classmethod
    def open(cls, url: str, baudrate: int = 115200, **kw: float) -> MtiDriver:
        return cls(open_port(url, baudrate, key="imu.port"), **kw)  # type: ignore[arg-type]

    def close(self) -> None:
        self.port.close()

    # -------------------------------------------------------------------------------- configuration
    def _transact(self, mid: int, data: bytes = b"") -> xbus.Message:
        """Send one message and wait for its reply (MID + 1); an Error reply raises MtiReplyError."""
        want = xbus.ack_of(mid)
        self.port.write(xbus.encode(xbus.Message(mid, data)))
        idle = 0
        while idle < self.idle_reads:
            chunk = read_some(self.port) or b""
            idle = 0 if chunk else idle + 1
            for msg in self.decoder.feed(chunk):
                if msg.mid == want:
                    return msg
                if msg.mid == Mid.ERROR and msg.data:
                    raise MtiReplyError(mid, msg.data[0])
                if msg.mid == Mid.WAKEUP:  # it has just booted and did not hear the request
                    self.port.write(xbus.encode(Mid.WAKEUP_ACK) + xbus.encode(xbus.Message(mid, data)))
        raise MtiError(f"{Mid(mid).name}: no reply from the device")

    def _try(self, mid: int, data: bytes = b"") -> xbus.Message | int:
        """Like _transact, but an Error reply is returned as its code."""
        try:
            return self._transact(mid, data)
        except MtiReplyError as exc:
            return exc.code

    def configure(self) -> DeviceInfo:
        for attempt in range(3):
            self.stats.stale_bytes += discard_input(self.port)
            try:
                self._transact(Mid.GOTO_CONFIG)
                break
            except MtiError:
                if attempt == 2:
                    raise
        did = self._transact(Mid.REQ_DID).data
        device_id = int.from_bytes(did, "big")
        product = self._transact(Mid.REQ_PRODUCT_CODE).data.split(b"\0", 1)[0].decode("ascii", "replace")
        fw = tuple(self._transact(Mid.REQ_FW_REV).data[:3])
        wanted = [(x, xbus.FREQ_MAX if x in RIDE_ALONG else round(self.rate_hz)) for x in OUTPUTS]
        reply = self._try(Mid.OUTPUT_CONFIGURATION, xbus.encode_output_configuration(wanted))
        if isinstance(reply, xbus.Message):
            output = tuple(xbus.decode_output_configuration(reply.data))
            rates = [f for x, f in output if f != xbus.FREQ_MAX]
            info = DeviceInfo(device_id, product, fw, True, float(max(rates, default=0)), output)
            self._layout = None
        elif reply == ErrorCode.INVALID_MESSAGE:
            info = self._configure_legacy(device_id, product, fw)
        else:
            raise MtiError(f"SetOutputConfiguration: device answered Error {reply:#04x}")
        self._transact(Mid.GOTO_MEASUREMENT)
        self.info = info
        self._counter, self._time = _counters()
        return info

    def _configure_legacy(self, device_id: int, product: str, fw: tuple[int, ...]) -> DeviceInfo:
        period = max(mtdata.LEGACY_MIN_PERIOD, round(mtdata.LEGACY_PERIOD_HZ / self.rate_hz))
        self._transact(Mid.OUTPUT_MODE, struct.pack(">H", LEGACY_MODE))
        self._transact(Mid.OUTPUT_SETTINGS, struct.pack(">I", LEGACY_SETTINGS))
        self._transact(Mid.PERIOD, struct.pack(">H", period))
        self._transact(Mid.SKIP_FACTOR, struct.pack(">H", 0))
        # Decode by what the device says it will send, not by what was asked.
        try:
            conf = xbus.decode_configuration(self._transact(Mid.REQ_CONFIGURATION).data)
            self._layout = mtdata.LegacyLayout(conf.output_mode, conf.output_settings)
        except xbus.XbusError as exc:
            raise MtiError(f"ReqConfiguration: {exc}") from exc
        self._period = conf.period / mtdata.LEGACY_PERIOD_HZ
        self._step = conf.skip_factor + 1
        return DeviceInfo(device_id, product, fw, False, 1.0 / (self._period * self._step))

    # ----------------------------------------------------------------------------------- streaming
    def read(self) -> list[ImuSample]:
        """Samples that arrived since the last call (waits at most one port timeout for the first)."""
        chunk = read_some(self.port)
        if chunk is None:
            self.stats.port_errors += 1
            return []
        return self.feed(chunk)

    def feed(self, chunk: bytes) -> list[ImuSample]:
        out: list[ImuSample] = []
        for msg in self.decoder.feed(chunk):
            try:
                sample = self._sample(msg)
            except (xbus.XbusError, ValueError, TypeError):
                self.stats.malformed += 1
                continue
            if sample is not None:
                out.append(sample)
        self.stats.samples += len(out)
        return out

    def _gap(self, step: int) -> None:
        if step and step != self._step:
            self.stats.gaps += 1
            self.stats.missed += max(0, step // self._step - 1)

    def _sample(self, msg: xbus.Message) -> ImuSample | None:
        if msg.mid == Mid.MTDATA2:
            return self._mtdata2(msg.data)
        if msg.mid == Mid.MTDATA and self._layout is not None:
            s = mtdata.decode_mtdata(self._layout, msg.data)
            if s.sample_counter is None:
                raise xbus.XbusError("legacy MTData without a sample counter")
            unwrapped = self._counter(s.sample_counter, resume=self._step)
            if unwrapped is None:
                self.stats.jumps += 1
                return None
            counter, step = unwrapped
            self._gap(step)
            q = s.orientation if s.orientation is not None and len(s.orientation) == 4 else None
            return ImuSample(counter * self._period, counter, s.acc, s.gyr, s.mag, q, s.status)
        if msg.mid == Mid.ERROR and msg.data:
            self.stats.errors[msg.data[0]] = self.stats.errors.get(msg.data[0], 0) + 1
        else:
            self.stats.unexpected += 1
        return None

    def _mtdata2(self, data: bytes) -> ImuSample | None:
        items = mtdata2.by_base(mtdata2.decode_mtdata2(data))

        def reals(data_id: int, n: int) -> tuple[float, ...] | None:
            v = items.get(data_id)
            if v is not None and (not isinstance(v, tuple) or len(v) != n):
                raise xbus.XbusError(f"item {data_id:#06x}")
            return v

        pc, stf = items.get(DataId.PACKET_COUNTER), items.get(DataId.SAMPLE_TIME_FINE)
        if not isinstance(pc, int) or not isinstance(stf, int):
            raise xbus.XbusError("MTData2 without PacketCounter and SampleTimeFine")
        unwrapped = self._counter(pc, resume=self._step)
        fine = self._time(stf, resume=round(TICK_HZ / self.rate_hz))
        if unwrapped is None or fine is None:  # a device that restarted: both jump
            self.stats.jumps += 1
            return None
        counter, step = unwrapped
        self._gap(step)
        ticks = fine[0]
        status = items.get(DataId.STATUS_WORD)
        return ImuSample(ticks / TICK_HZ, counter, reals(DataId.ACCELERATION, 3),
                         reals(DataId.RATE_OF_TURN, 3), reals(DataId.MAGNETIC_FIELD, 3),
                         reals(DataId.QUATERNION, 4),
                         status if isinstance(status, int) else None)
