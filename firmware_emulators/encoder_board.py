"""Our capture board: eight MAE2 inputs on a 10 MHz input-capture timer, the handle's start and trim
buttons, SAMPLE frames at the configured rate (protocol version 1, docs/protocols/encoder-board.md)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.protocols import encoder_board as eb
from firmware_emulators.mae2 import Mae2, Period
from firmware_emulators.rx_timeout import TimedReceiver
from firmware_emulators.serial_device import Emission

FIRMWARE = (1, 0, 0)
STALE_AGE = 0.025  # s without a complete period before the channel is reported invalid
JITTER_BLOCK = 512  # synchroniser-jitter draws per call of the generator


@dataclass(frozen=True)
class EncoderBoardTruth:
    """What the board's inputs see: the eight shaft angles (rad, 0..2pi) and the handle's buttons."""

    angles: tuple[float, ...]
    start: bool = False
    trim: bool = False


class EncoderBoard:
    """SerialDevice for the capture board. Power-up (the board's clock zero) is at harness `power_on`."""

    baudrate = eb.BAUDRATE

    def __init__(self, *, seed: int = 0, clock_ppm: float = 0.0, power_on: float = 0.0,
                 serial: int = 0x4C454144) -> None:
        self.rng = np.random.default_rng(seed)
        self.encoders = [Mae2(self.rng.uniform(0.9, 1.1), power_on + self.rng.uniform(0.0, 4.6e-3), self.rng)
                         for _ in range(eb.CHANNELS)]
        self.clock_scale = 1.0 + clock_ppm * 1e-6  # board seconds per harness second
        self.power_on = power_on
        self.serial = serial
        self.rate = eb.DEFAULT_RATE
        self.truth = EncoderBoardTruth((0.0,) * eb.CHANNELS)
        self.rx = TimedReceiver(eb.FrameDecoder())
        self._latest: list[Period | None] = [None] * eb.CHANNELS
        self._presses = [0, 0]
        self._n = 1  # next frame index at the current rate
        self._epoch = power_on  # harness time of frame 0 at the current rate
        self._seq = 0
        self._line_free = power_on
        self._jitter: list[int] = []
        self._drawn = 0

    def set_truth(self, truth: EncoderBoardTruth) -> None:
        if len(truth.angles) != eb.CHANNELS:
            raise ValueError(f"the board has {eb.CHANNELS} channels, truth has {len(truth.angles)}")
        if truth.start and not self.truth.start:
            self._presses[0] += 1
        if truth.trim and not self.truth.trim:
            self._presses[1] += 1
        self.truth = truth

    def reset(self, t: float) -> None:
        """A reset at harness time t (a brown-out, the watchdog): the board's clock, frame sequence and
        rate start again from power-up; its encoders go on turning (their PWM does not restart)."""
        self.power_on = self._epoch = self._line_free = t
        self.rate, self._n, self._seq = eb.DEFAULT_RATE, 1, 0
        self._presses = [0, 0]

    def _frame_time(self, n: int) -> float:
        return self._epoch + n / self.rate / self.clock_scale

    def next_event(self) -> float:
        return self._frame_time(self._n)

    def step(self, t: float, rx: bytes) -> list[Emission]:
        out: list[Emission] = []
        captured = None
        while (tf := self._frame_time(self._n)) <= t:
            self._capture(tf)
            captured = tf
            self._send(tf, self._sample(tf), out)
            self._n += 1
        if captured != t:  # a capture at the time just captured finds no further edge
            self._capture(t)
        for frame in self.rx.feed((t - self.power_on) * self.clock_scale, rx):
            self._command(t, frame, out)
        return out

    def _send(self, t: float, data: bytes, out: list[Emission]) -> None:
        start = max(t, self._line_free)
        self._line_free = start + len(data) * 10 / self.baudrate
        out.append(Emission(start, data))

    def _capture(self, t: float) -> None:
        latest = self._latest
        for i, (enc, angle) in enumerate(zip(self.encoders, self.truth.angles, strict=True)):
            periods = enc.advance(t, angle)
            if periods:
                latest[i] = periods[-1]

    def _ticks(self, seconds: float) -> int:
        """A pulse width as the capture timer counts it: board clock, 0.1 us ticks, +-1 tick of
        synchroniser jitter on each edge pair."""
        if self._drawn == len(self._jitter):  # drawn in blocks: one call of the generator per block
            self._jitter, self._drawn = self.rng.integers(-1, 2, JITTER_BLOCK).tolist(), 0
        ticks = round(seconds * self.clock_scale * eb.TIMER_HZ) + self._jitter[self._drawn]
        self._drawn += 1
        return max(0, min(0xFFFF, ticks))

    def _sample(self, t: float) -> bytes:
        t_on, t_off, age = [0] * eb.CHANNELS, [0] * eb.CHANNELS, [eb.AGE_MAX] * eb.CHANNELS
        valid = 0
        for i, p in enumerate(self._latest):
            if p is None:
                continue
            since = (t - p.end) * self.clock_scale
            age[i] = min(eb.AGE_MAX, int(since / eb.AGE_UNIT))
            if since < STALE_AGE:
                valid |= 1 << i
                t_on[i], t_off[i] = self._ticks(p.t_on), self._ticks(p.t_off)
        buttons = (eb.Button.START if self.truth.start else 0) | (eb.Button.TRIM if self.truth.trim else 0)
        presses = (self._presses[0] & 0xF) | (self._presses[1] & 0xF) << 4
        board_us = round((t - self.power_on) * self.clock_scale * 1e6) & 0xFFFFFFFF
        frame = eb.encode_sample(eb.Sample(self._seq & 0xFFFF, board_us, buttons, presses, valid,
                                           tuple(t_on), tuple(t_off), tuple(age)))
        self._seq += 1
        return frame

    def _command(self, t: float, frame: eb.Frame, out: list[Emission]) -> None:
        if frame.version != eb.VERSION:
            return  # not addressed to this firmware
        if frame.type == eb.Type.IDENTIFY:
            ident = eb.Identity(eb.VERSION, FIRMWARE, self.serial, eb.CHANNELS, eb.TIMER_HZ, self.rate,
                                self.baudrate)
            self._send(t, eb.encode_identity(ident), out)
            return
        if frame.type != eb.Type.SET_RATE:
            self._send(t, eb.encode_reply(eb.Reply(frame.type, eb.Status.UNKNOWN_COMMAND)), out)
            return
        try:
            hz = eb.decode_set_rate(frame.payload)
        except eb.ProtocolError:
            self._send(t, eb.encode_reply(eb.Reply(frame.type, eb.Status.BAD_LENGTH)), out)
            return
        if hz not in eb.RATE_RANGE:
            self._send(t, eb.encode_reply(eb.Reply(frame.type, eb.Status.BAD_PARAMETER)), out)
            return
        self._send(t, eb.encode_reply(eb.Reply(frame.type, eb.Status.OK)), out)
        self._epoch, self._n, self.rate = t, 1, hz  # the frame clock restarts at the command
