"""What a device of the rig is: one subclass of `Device` per device, one module each (hil.devices).

A device says how the rig file describes it (its `[devices.NAME]` section), how the rig builds it on its
transport (`build`: an emulator and its link, fed from the world's truth) and how a replay plays it back
(`replay`), its section of the core's configuration, and how a stand-in host starts its stream. The rig,
the rig file, the core's configuration and the stream hosts only iterate over the registry.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Protocol

import numpy as np

from core.config import Section
from core.description import RobotDescription
from firmware_emulators.serial_device import SerialDevice
from hil.canbus.hub import CanHub
from hil.canbus.listener import BusListener
from hil.canbus.scripted_master import Command
from hil.devices.link import SerialLink
from hil.faults.kind import FaultKind
from hil.faults.line import LineFaults
from hil.faults.runner import Actor
from hil.ports.pty import PtyPort
from hil.recording.reader import Recording
from hil.recording.replay_device import ReplayDevice
from hil.recording.writer import Records
from hil.stream_hosts import SocketHost
from hil.truth_cache import TruthCache


@dataclass(frozen=True)
class DeviceSpec:
    """One device. Emulated: the rig makes its port; real: `where` is what the core opens (a serial path
    or pyserial URL, an OpenNI2 URI, python-can options), and the rig leaves the device alone."""

    name: str
    emulated: bool
    where: str | dict[str, Any] | None = None  # real devices only
    options: dict[str, Any] = field(default_factory=dict)  # emulated devices: model, transport, ...


class Bus(Protocol):
    """A device's own CAN bus on the rig (the hub with its in-process nodes), stepped at each world step."""

    @property
    def hub(self) -> CanHub: ...
    @property
    def nodes(self) -> tuple[int, ...]:  # the drives' node ids, whose answers the core gate counts
        ...

    def step(self, t: float) -> None: ...


@dataclass
class Build:
    """What the rig builds a device from, and what it builds: links on its transports, a bus."""

    workdir: Path
    seed: int  # the run's; each emulator draws from seed + its device's `seed_offset`
    desc: RobotDescription
    recorder: Records
    now: Callable[[], float]  # the rig's clock
    period: float  # s per control cycle
    world: Any
    truth: TruthCache
    start_held: Callable[[], bool]  # the handle's start button, as the scenario's user presses it
    drive_command: Command  # the scenario's (v, omega) while no core drives
    scripted: bool  # no core drives the robot: a scripted master does
    links: list[SerialLink] = field(default_factory=list)
    bus: Bus | None = None
    listener: BusListener | None = None  # a real shared bus, recorded
    where: dict[str, Any] = field(default_factory=dict)  # device -> what the core opens (emulated ones)
    # (a fault kind or its family, its target) -> what acts it (hil.faults): ("serial", "mti"), ("can", "bus")
    actors: dict[tuple[str, str], Actor] = field(default_factory=dict)

    def add(self, link: SerialLink) -> None:
        self.links.append(link)
        self.where[link.name] = link.where
        if link.LINE_FAULTS:  # its line's own generator: a fault on one line draws nothing from another's
            rng = np.random.default_rng((self.seed, len(self.links)))
            link.line = self.actors["serial", link.name] = LineFaults(rng)

    def serial(self, name: str, device: SerialDevice[Any], truth: Callable[[], Any],
               link: type[SerialLink] = SerialLink) -> None:
        """A serial emulator on a fresh pty."""
        pty = PtyPort(self.workdir / f"tty-{name}")
        self.add(link(name, device, pty, truth, self.recorder, str(pty.link)))


class Device(ABC):
    """One kind of device. Subclasses set `name` (its key in the rig file and everywhere else) and
    `seed_offset`, and override what differs from a plain serial device on a pty."""

    name: ClassVar[str]
    seed_offset: ClassVar[int] = 0
    core_model: ClassVar[str] = ""  # a serial device's model, as the core's schema names it
    stream: ClassVar[str] = ""  # the core's name for its samples' stream (core.app), "" if it has none
    serial_line: ClassVar[bool] = True  # its emulated link is a serial line (the serial.* faults' target)
    fault_kinds: ClassVar[tuple[FaultKind, ...]] = ()  # its own faults (NAME.what), acted by its build

    # -- the rig file -----------------------------------------------------------------------------------
    def real(self, sec: Section) -> DeviceSpec:
        """A real device: where the core finds it (a serial device: its path or pyserial URL)."""
        return DeviceSpec(self.name, False, sec.text("port"))

    def options(self, sec: Section) -> dict[str, Any]:
        """An emulated device's options."""
        return {}

    # -- the rig ----------------------------------------------------------------------------------------
    @abstractmethod
    def build(self, b: Build, spec: DeviceSpec) -> None:
        """The emulated device on its transport, added to `b`."""

    def build_real(self, b: Build, spec: DeviceSpec) -> None:
        """A real device: the rig leaves it to the core."""
        return None

    def replay(self, b: Build, spec: DeviceSpec, rec: Recording) -> None:
        """The recording's side of this device, played back on a fresh port (hil.replay)."""
        if self.name in rec.serial:
            pty = PtyPort(b.workdir / f"tty-{self.name}")
            b.add(SerialLink(self.name, ReplayDevice(rec.serial[self.name]), pty, lambda: None,
                             b.recorder, str(pty.link)))

    def warm_up(self, world: Any) -> None:
        """Compile (or load from numba's cache) the kernels its truth needs, before the clock starts."""
        return None

    # -- the core ---------------------------------------------------------------------------------------
    def core_section(self, spec: DeviceSpec, where: Any, lockstep: bool) -> tuple[str, dict[str, Any]]:
        """(key, table) of the core's configuration (core/app_config.py's schema) for this device at
        `where` (the rig's port for an emulated device, the rig file's for a real one)."""
        return self.name, {"model": self.core_model, "port": serial_path(self.name, where)}

    def core_env(self, where: str) -> dict[str, str]:
        """Environment the core's process needs for the emulated device at `where`."""
        return {}

    # -- a stand-in host --------------------------------------------------------------------------------
    def start_stream(self, where: str, mode: Any = None) -> SocketHost | None:
        """Send what starts its stream as its driver would (nothing: it streams by itself); a host
        that must go on reading the device's socket is returned."""
        return None


def serial_path(name: str, where: Any) -> str:
    assert isinstance(where, str), f"{name}: a serial device is found by a path or URL"
    return where
