"""The Kinect: an OpenNI2 device, emulated behind the project's driver plugin (`emu://kinect`), which
runs inside the core and is fed over a Unix socket (docs/kinect.md). Its frames are recorded as depth
images (foxglove.RawImage, mm), not as bytes."""

from __future__ import annotations

import socket
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from core.config import Section
from firmware_emulators.kinect import FPS, MODES, KinectEmulator
from firmware_emulators.kinect import DepthTruth as KinectTruth
from firmware_emulators.kinect import sense as kinect_sense
from firmware_emulators.kinect_wire import Mode, decode_frame, encode_frame, encode_mode
from firmware_emulators.serial_device import Emission
from hil.devices.base import Build, Device, DeviceSpec
from hil.devices.link import SerialLink
from hil.faults.kind import FaultKind, Param
from hil.faults.line import LineFaults
from hil.openni2_folder import FOLDER, SOCKET_ENV
from hil.ports.unix_socket import UnixSocketServer
from hil.recording.reader import Chunk, Recording
from hil.recording.replay_device import ReplayDevice
from hil.stream_hosts import SocketHost
from pybullet_world import truth

NAME = "kinect"
EMULATED_URI = "emu://kinect"
MODE = Mode(320, 240, 30)  # what a stand-in host asks for


def depth_truth(t: truth.DepthTruth) -> KinectTruth:
    return KinectTruth(np.asarray(t.depth, dtype=np.float64))


@dataclass
class KinectLink(SerialLink):
    """The Kinect: truth rendered only for a frame that is due, at the size the driver asked for.

    Its real-time writes have a delivery worker of their own: a depth frame (150-600 KB) takes a worker
    a while to take in and send on, which no serial line should wait for; not under SCHED_FIFO, which
    would keep the kernel's pty work off its CPU meanwhile (docs/rig.md), and a frame carries its own
    timestamp."""

    WORKER: ClassVar[str] = NAME
    WORKER_FIFO: ClassVar[bool] = False
    LINE_FAULTS: ClassVar[bool] = False  # a socket of frames, not a serial line

    device: KinectEmulator  # type: ignore[assignment]  # a SerialDevice but for its baud rate (USB)
    render: Callable[[int, int], Any] = field(default=lambda w, h: None)
    last_frame_us: int | None = None  # the timestamp of the last frame written

    def awaited(self) -> int | None:
        """OpenNI2 keeps only a stream's newest frame: the next one waits until the core has taken this."""
        return self.last_frame_us

    def forget_awaited(self) -> None:
        self.last_frame_us = None

    def step(self, t: float) -> list[Emission]:
        emu = self.device
        rx, self.rx = self.rx, b""
        nxt = self.next_at
        if emu.mode is not None and nxt is not None and nxt <= t:
            emu.set_truth(depth_truth(self.render(emu.mode.width, emu.mode.height)))
        return emu.step(t, rx)  # a new mode's first frame is due a tick later

    def write(self, e: Emission, t: float | None = None) -> None:
        if self.line is not None and not self.line.to_host(e.data):
            return  # a frame dropped, or the device unplugged: the host never sees it
        self._send(e)
        frame = decode_frame(e.data)
        self.last_frame_us = frame.timestamp_us
        self.recorder.depth(e.t, "/kinect/depth", NAME, np.asarray(frame.depth_mm))


class ReplayKinectLink(KinectLink):
    """The recorded frames, as they were: nothing to render."""

    def step(self, t: float) -> list[Emission]:
        rx, self.rx = self.rx, b""
        return self.device.step(t, rx)


def kinect_chunks(requests: list[Chunk], depth: list[tuple[float, NDArray[np.uint16]]]) -> list[Chunk]:
    """The Kinect's wire, rebuilt: the host's mode requests and each recorded frame encoded as the
    emulator sent it (index counted from 1, timestamp its exposure tick)."""
    frames = [Chunk(t, True, encode_frame(i + 1, round(round(t * FPS) * 1_000_000 / FPS), d))
              for i, (t, d) in enumerate(depth)]
    # a frame follows the requests recorded before it (in time: the recording keeps them apart)
    return sorted([*requests, *frames], key=lambda c: (c.t, c.from_device))


class Kinect(Device):
    name = NAME
    stream = NAME
    seed_offset = 4
    serial_line = False  # a Unix socket of depth frames (its faults are its own)
    fault_kinds = (
        FaultKind("kinect.drop", "depth frames lost on the USB link, each with probability p", (NAME,),
                  (Param("p", 0.5, 0.0, 1.0, help="probability per frame"),), needs_duration=True),
        FaultKind("kinect.unplug", "the Kinect unplugged: no frame arrives", (NAME,), needs_duration=True),
    )

    def real(self, sec: Section) -> DeviceSpec:
        return DeviceSpec(NAME, False, sec.text("uri"))

    def options(self, sec: Section) -> dict[str, Any]:
        # the depth mode the core asks the emulator for (`mode` already says emulated or real)
        sizes = tuple(f"{m.width}x{m.height}" for m in MODES)
        return {"resolution": sec.text("resolution", "320x240", choices=sizes)}

    def build(self, b: Build, spec: DeviceSpec) -> None:
        sock = UnixSocketServer(b.workdir / "kinect.sock")
        w, tr = b.world, b.truth

        def render(width: int, height: int) -> Any:
            return tr.get(("depth", width, height), lambda: w.depth(width, height), "depth")
        link = KinectLink(NAME, KinectEmulator(b.seed + self.seed_offset), sock, lambda: None,
                          b.recorder, str(sock.path), render=render)
        link.line = b.actors[NAME, NAME] = LineFaults(np.random.default_rng((b.seed, 0x4B)))
        b.add(link)

    def replay(self, b: Build, spec: DeviceSpec, rec: Recording) -> None:
        if rec.depth:
            sock = UnixSocketServer(b.workdir / "kinect.sock")
            device = ReplayDevice(kinect_chunks(rec.serial.get(NAME, []), rec.depth))
            b.add(ReplayKinectLink(NAME, device, sock, lambda: None,  # type: ignore[arg-type]
                                   b.recorder, str(sock.path)))

    def warm_up(self, world: Any) -> None:
        for width, height in ((320, 240), (640, 480)):
            kinect_sense(depth_truth(world.depth(width, height)).depth, np.random.default_rng(0))

    def core_section(self, spec: DeviceSpec, where: Any, lockstep: bool) -> tuple[str, dict[str, Any]]:
        if spec.emulated:
            return NAME, {"source": EMULATED_URI, "openni2": str(FOLDER), "mode": spec.options["resolution"]}
        return NAME, {"source": where}

    def core_env(self, where: str) -> dict[str, str]:
        return {SOCKET_ENV: where}

    def start_stream(self, where: str, mode: Any = None) -> SocketHost | None:
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        sock.connect(where)
        return SocketHost(sock, encode_mode(MODE if mode is None else mode))


DEVICE = Kinect()
