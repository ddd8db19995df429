"""A virtual CAN bus for machines without kernel CAN: a hub speaking the socketcand protocol.

Every participant is an ordinary python-can client (`interface="socketcand"`) on 127.0.0.1. The hub
relays each frame to every other client in the order the bus carries them, models bus time (each frame
gets the start/end of its wire time at the configured bitrate; frames waiting for the bus are
arbitrated by ID), records every frame through `FrameRecorder`s and offers fault hooks.

A frame starts when the modelled bus is free and is relayed then; the timestamp receivers see is the
end of its wire time (when a real controller stamps it). Offered load beyond the bitrate queues, as on
a real bus (`stats.max_queue`: the most frames ever waiting).
"""

from __future__ import annotations

import contextlib
import enum
import fcntl
import heapq
import itertools
import math
import selectors
import socket
import struct
import termios
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from hil.canwire import wire_time

# A client joining may coalesce our "< ok >" with the first frames in one recv(), which python-can's
# handshake rejects; frames for a client are held (not lost) this long after its rawmode "< ok >".
JOIN_HOLD = 0.05
# Frames are started up to this far ahead of the wall clock (what has arrived by now is arbitrated), so
# the hub need not wake for every frame of a busy bus.
HORIZON = 0.0005
SEND_TIMEOUT = 2.0  # a client that reads nothing for this long is disconnected rather than stall the bus


class Fate(enum.Enum):
    RELAYED = "relayed"
    DROPPED = "dropped"  # a fault hook removed it: nobody saw it
    CORRUPTED = "corrupted"  # receivers saw an error frame instead (CRC error), never wrong data
    BUS_OFF = "bus-off"  # sent by a node that is bus-off: it never reached the wire


class NodeState(enum.Enum):
    ERROR_ACTIVE = "error-active"
    ERROR_PASSIVE = "error-passive"  # still sends, but waits 8 more bit times after each frame
    BUS_OFF = "bus-off"  # neither sends nor receives


@dataclass(frozen=True)
class BusFrame:
    """One frame as the bus saw it. Times are seconds on the hub's clock (bus time)."""

    seq: int
    sender: int  # client number, in order of connection (0 = the hub itself)
    can_id: int
    extended: bool
    data: bytes
    arrival: float  # when the hub received it from the sender
    start: float  # start of frame on the wire
    end: float  # end of frame (receivers' timestamp)
    fate: Fate
    error: bool = False  # an error frame (injected, or what a corrupted frame became)


class FrameRecorder(Protocol):
    def record(self, frame: BusFrame) -> None: ...


@dataclass
class MemoryRecorder:
    """Keeps every frame in a list (tests, benches)."""

    frames: list[BusFrame] = field(default_factory=list)

    def record(self, frame: BusFrame) -> None:
        self.frames.append(frame)


class Drop:
    """Fault: the frame vanishes."""


class Corrupt:
    """Fault: a CRC error; receivers get an error frame, the sender's frame is lost."""


@dataclass(frozen=True)
class Delay:
    """Fault: the frame enters arbitration `seconds` later than it was sent."""

    seconds: float


Fault = Drop | Corrupt | Delay


@dataclass
class FaultRule:
    match: Callable[[int, int, bytes], bool]  # (sender, can_id, data) -> applies?
    fault: Fault
    remaining: int | None  # None = forever

    def take(self, sender: int, can_id: int, data: bytes) -> Fault | None:
        if self.remaining == 0 or not self.match(sender, can_id, data):
            return None
        if self.remaining is not None:
            self.remaining -= 1
        return self.fault


@dataclass
class HubStats:
    clients: int = 0
    received: int = 0
    relayed: int = 0
    dropped: int = 0
    corrupted: int = 0
    bus_off_discarded: int = 0
    malformed: int = 0  # unparseable client commands (skipped, the connection stays)
    max_queue: int = 0  # most frames ever waiting for the bus


@dataclass(order=True)
class _Pending:  # ordered by (ready, order) for the delay heap
    ready: float
    order: int
    sender: int = field(compare=False)
    can_id: int = field(compare=False)
    extended: bool = field(compare=False)
    data: bytes = field(compare=False)
    arrival: float = field(compare=False)
    corrupt: bool = field(compare=False, default=False)


class _Client:
    def __init__(self, number: int, sock: socket.socket | None) -> None:
        self.number = number
        self.sock = sock  # None: an in-process node (LocalNode), whose frames go to `inbox`
        self.inbox: deque[BusFrame] = deque()
        self.rx = bytearray()
        self.out: list[str] = []
        self.raw = False
        self.hold_until = 0.0
        self.state = NodeState.ERROR_ACTIVE
        self.ids_sent: set[int] = set()


def _parse_send(body: str) -> tuple[int, bool, bytes]:
    """`send ID DLC B0 B1 ...` (hex) -> (id, extended, data). Raises ValueError if malformed."""
    parts = body.split()
    if len(parts) < 3 or parts[0] != "send":
        raise ValueError(body)
    ident, dlc = parts[1], int(parts[2], 16)
    data = bytes(int(b, 16) for b in parts[3:])
    if len(data) != dlc or dlc > 8:
        raise ValueError(body)
    can_id = int(ident, 16)
    extended = len(ident) > 3
    if can_id > (0x1FFFFFFF if extended else 0x7FF):
        raise ValueError(body)
    return can_id, extended, data


class CanHub:
    """The hub. `start()` runs it on a thread; `port` is where clients connect (127.0.0.1 only)."""

    def __init__(self, port: int = 0, *, bitrate: int = 1_000_000,
                 clock: Callable[[], float] = time.monotonic, stepped: bool = False) -> None:
        """`stepped`: the clock is a rig's, which calls `run_bus` whenever it has handed frames in or
        moved time on; the hub's thread then runs the bus only for what its socket clients send (which,
        in lockstep, arrives while time stands still), so every frame's bus time is reproducible."""
        self.bitrate = bitrate
        self.stepped = stepped
        self._clock = clock
        self._listener = socket.create_server(("127.0.0.1", port))
        self._listener.setblocking(False)
        self.port: int = self._listener.getsockname()[1]
        self.stats = HubStats()
        self.recorders: list[FrameRecorder] = []
        self._faults: list[FaultRule] = []
        self._clients: dict[int, _Client] = {}
        self._numbers = itertools.count(1)
        self._seq = itertools.count()
        self._order = itertools.count()
        self._queues: dict[int, deque[_Pending]] = {}  # per sender, in order: its controller's TX queue
        self._delayed: list[_Pending] = []  # heap by ready time: frames a Delay fault holds back
        self._queued = 0
        self._bus_free = 0.0
        self._lock = threading.RLock()
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._sel = selectors.SelectSelector()  # microsecond timeouts (epoll rounds to milliseconds)
        self._sel.register(self._listener, selectors.EVENT_READ, None)
        self._sel.register(self._wake_r, selectors.EVENT_READ, None)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t0 = clock()
        # Hold mode (a lockstep rig with the core attached): what socket clients send waits here until
        # the rig releases it at a time it chose (a cycle boundary), so bus times never depend on when
        # a frame happened to arrive. Arrival observers see each frame as it comes in.
        self.hold = False
        self._held: list[tuple[int, int, int, bool, bytes]] = []  # (arrival number, sender, id, ext, data)
        self.arrivals = 0  # frames received from socket clients so far (each one's arrival number)
        self.released = 0  # of those, how many the rig has released
        # called with (arrival number, sender, id, data)
        self.arrival_observers: list[Callable[[int, int, int, bytes], None]] = []
        self.last_arrival = -math.inf  # monotonic wall time of the last frame a socket client sent

    # -- control (thread-safe) ---------------------------------------------------------------------------
    def now(self) -> float:
        return self._clock() - self._t0

    def add_recorder(self, recorder: FrameRecorder) -> None:
        with self._lock:
            self.recorders.append(recorder)

    def add_fault(self, fault: Fault, match: Callable[[int, int, bytes], bool] | None = None,
                  count: int | None = 1) -> FaultRule:
        """Apply `fault` to the next `count` frames (None: all) for which `match(sender, id, data)`."""
        rule = FaultRule(match or (lambda *_: True), fault, count)
        with self._lock:
            self._faults.append(rule)
        return rule

    def clear_faults(self) -> None:
        with self._lock:
            self._faults.clear()

    def client_sending(self, can_id: int) -> int | None:
        """The client that has sent frames with this ID (a node is found by its COB-IDs)."""
        with self._lock:
            for c in self._clients.values():
                if can_id in c.ids_sent:
                    return c.number
        return None

    def set_node_state(self, client: int, state: NodeState) -> None:
        """Put a node in error-passive or bus-off (or back to error-active); it is told by an error frame."""
        with self._lock:
            c = self._clients[client]
            c.state = state
            if state is not NodeState.ERROR_ACTIVE:
                t = self.now()
                self._tell(c, self._error_text(t), BusFrame(next(self._seq), 0, 0, False, b"", t, t, t,
                                                             Fate.RELAYED, True))
        self._wake()

    def error_frame(self) -> None:
        """Inject an error frame on the bus (every client sees it)."""
        with self._lock:
            t = max(self.now(), self._bus_free)
            end = t + 14 / self.bitrate  # 6 dominant flag bits + 8 delimiter bits
            self._bus_free = end
            frame = BusFrame(next(self._seq), 0, 0, False, b"", t, t, end, Fate.RELAYED, True)
            text = self._error_text(end)
            for c in self._clients.values():
                if c.state is not NodeState.BUS_OFF:
                    self._tell(c, text, frame)
            self._record(frame)
        self._wake()

    def attach(self) -> LocalNode:
        """An in-process node on the bus (the rig's emulated drives): it sends with explicit bus times
        and reads what the bus delivered, so a lockstep rig decides every frame's time itself."""
        with self._lock:
            c = _Client(next(self._numbers), None)
            c.raw = True
            self._clients[c.number] = c
            self.stats.clients += 1
        return LocalNode(self, c)

    def release(self, before: int | None = None) -> int:
        """Hold mode: put the held frames that arrived before arrival number `before` (default: all) on
        the bus at the rig's time now, in arrival order; how many."""
        with self._lock:
            n = len(self._held) if before is None else sum(1 for h in self._held if h[0] < before)
            held, self._held = self._held[:n], self._held[n:]
            self.released += n
            now = self.now()
            for _, sender, can_id, extended, data in held:
                self._submit(sender, can_id, extended, data, now)
            self._run_bus()
            self._flush()
        return len(held)

    def unread(self) -> int:
        """Bytes the socket clients have sent that the hub's thread has not taken in yet (received
        but unparsed, or still in the kernel)."""
        n = 0
        with self._lock:
            for c in self._clients.values():
                if c.sock is None:
                    continue
                n += len(c.rx) if b"<" in c.rx else 0  # a message begun and not ended
                with contextlib.suppress(OSError):
                    n += int(struct.unpack("i", fcntl.ioctl(c.sock.fileno(), termios.FIONREAD, b"\0" * 4))[0])
        return n

    def next_local_delivery(self, after: float) -> float | None:
        """The end (bus time) of the earliest frame still on the wire to an in-process node after
        `after`, if any."""
        with self._lock:
            ends = [f.end for c in self._clients.values() if c.sock is None for f in c.inbox if f.end > after]
            return min(ends) if ends else None

    def run_bus(self) -> None:
        """Start whatever is due on the bus now (the rig calls it after handing frames in; the hub's
        own thread does the same for its socket clients)."""
        with self._lock:
            self._run_bus()
            self._flush()

    # -- lifecycle ---------------------------------------------------------------------------------------
    def start(self) -> CanHub:
        self._thread = threading.Thread(target=self.serve, name=f"canhub:{self.port}", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._wake()
        if self._thread is not None:
            self._thread.join(5)
        for c in list(self._clients.values()):
            if c.sock is not None:
                c.sock.close()
        self._listener.close()
        self._wake_r.close()
        self._wake_w.close()
        self._sel.close()

    def __enter__(self) -> CanHub:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _wake(self) -> None:
        with contextlib.suppress(OSError):
            self._wake_w.send(b"x")

    # -- the loop ----------------------------------------------------------------------------------------
    def serve(self) -> None:
        while not self._stop.is_set():
            timeout = None
            with self._lock:
                due = [q[0].ready for q in self._queues.values() if q]
                if self._delayed:
                    due.append(self._delayed[0].ready)
                if due:
                    timeout = max(0.0, min(due) - self.now(), self._bus_free - HORIZON - self.now())
                held = [c.hold_until for c in self._clients.values() if c.out and c.hold_until]
                if held:
                    wait = max(0.0, min(held) - self.now())
                    timeout = wait if timeout is None else min(timeout, wait)
            if self.stepped and timeout is not None:
                timeout = max(timeout, 0.001)  # time may stand still: poll, do not spin
            received = False
            for key, _ in self._sel.select(timeout):
                if key.fileobj is self._listener:
                    self._accept()
                elif key.fileobj is self._wake_r:
                    with contextlib.suppress(BlockingIOError):
                        self._wake_r.recv(4096)
                else:
                    self._read(key.data)
                    received = True
            with self._lock:
                if received or not self.stepped:
                    self._run_bus()
                self._flush()

    def _accept(self) -> None:
        try:
            sock, _ = self._listener.accept()
        except BlockingIOError:
            return
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.setblocking(True)
        with self._lock:
            c = _Client(next(self._numbers), sock)
            self._clients[c.number] = c
            self.stats.clients += 1
        sock.sendall(b"< hi >")
        sock.setblocking(False)
        self._sel.register(sock, selectors.EVENT_READ, c)

    def _drop_client(self, c: _Client) -> None:
        assert c.sock is not None
        self._sel.unregister(c.sock)
        c.sock.close()
        with self._lock:
            self._clients.pop(c.number, None)

    def _read(self, c: _Client) -> None:
        assert c.sock is not None  # only socket clients are registered with the selector
        try:
            chunk = c.sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            chunk = b""
        if not chunk:
            self._drop_client(c)
            return
        c.rx += chunk
        now = self.now()
        with self._lock:
            while True:
                start = c.rx.find(b"<")
                if start < 0:
                    c.rx.clear()
                    break
                end = c.rx.find(b">", start)
                if end < 0:
                    del c.rx[:start]
                    break
                body = c.rx[start + 1:end].decode("ascii", "replace").strip()
                del c.rx[:end + 1]
                self._command(c, body, now)

    def _command(self, c: _Client, body: str, now: float) -> None:
        assert c.sock is not None
        if body.startswith("send "):
            try:
                can_id, extended, data = _parse_send(body)
            except ValueError:
                self.stats.malformed += 1
                return
            self.stats.received += 1
            c.ids_sent.add(can_id)
            self.last_arrival = time.monotonic()
            number, self.arrivals = self.arrivals, self.arrivals + 1
            for observe in self.arrival_observers:
                observe(number, c.number, can_id, data)
            if self.hold:
                self._held.append((number, c.number, can_id, extended, data))
            else:
                self._submit(c.number, can_id, extended, data, now)
        elif body.startswith("open "):
            c.sock.sendall(b"< ok >")
        elif body == "rawmode":
            c.sock.sendall(b"< ok >")
            c.raw = True
            c.hold_until = now + JOIN_HOLD
        else:
            self.stats.malformed += 1

    def _submit(self, sender: int, can_id: int, extended: bool, data: bytes, now: float) -> None:
        state = self._clients[sender].state if sender in self._clients else NodeState.ERROR_ACTIVE
        if state is NodeState.BUS_OFF:
            self.stats.bus_off_discarded += 1
            self._record(BusFrame(next(self._seq), sender, can_id, extended, data, now, now, now,
                                  Fate.BUS_OFF))
            return
        ready, corrupt = now, False
        for rule in self._faults:
            fault = rule.take(sender, can_id, data)
            if isinstance(fault, Drop):
                self.stats.dropped += 1
                self._record(BusFrame(next(self._seq), sender, can_id, extended, data, now, now, now,
                                      Fate.DROPPED))
                return
            if isinstance(fault, Delay):
                ready = now + fault.seconds
            elif isinstance(fault, Corrupt):
                corrupt = True  # it still takes its wire time, then fails its CRC
        p = _Pending(ready, next(self._order), sender, can_id, extended, data, now, corrupt)
        if ready > now:
            heapq.heappush(self._delayed, p)
        else:
            self._queues.setdefault(sender, deque()).append(p)
        self._queued += 1
        self.stats.max_queue = max(self.stats.max_queue, self._queued)

    def _run_bus(self) -> None:
        """Start frames while the bus is free: of the senders' oldest frames ready when it became free,
        the lowest ID wins (a controller sends its own queue in order); the others wait their turn."""
        now = self.now()
        while self._delayed and self._delayed[0].ready <= now:
            p = heapq.heappop(self._delayed)
            self._queues.setdefault(p.sender, deque()).append(p)
        while self._bus_free <= now + HORIZON:
            heads = [q[0] for q in self._queues.values() if q]
            if not heads:
                return
            t = max(self._bus_free, min(h.ready for h in heads))
            win = min((h for h in heads if h.ready <= t), key=lambda h: (h.can_id, h.order))
            self._queues[win.sender].popleft()
            self._queued -= 1
            self._transmit(win, t)

    def _transmit(self, p: _Pending, start: float) -> None:
        sender = self._clients.get(p.sender)
        end = start + wire_time(p.can_id, p.data, self.bitrate, p.extended)
        if sender is not None and sender.state is NodeState.ERROR_PASSIVE:
            end += 8 / self.bitrate  # suspend transmission
        self._bus_free = end
        corrupted = p.corrupt
        if corrupted:
            text = self._error_text(end)
            self.stats.corrupted += 1
        else:
            ident = f"{p.can_id:08X}" if p.extended else f"{p.can_id:03X}"
            text = f"< frame {ident} {end:.6f} {p.data.hex()} >"
            self.stats.relayed += 1
        frame = BusFrame(next(self._seq), p.sender, p.can_id, p.extended, p.data, p.arrival, start, end,
                         Fate.CORRUPTED if corrupted else Fate.RELAYED, corrupted)
        for c in self._clients.values():
            if c.raw and c.state is not NodeState.BUS_OFF and (corrupted or c.number != p.sender):
                self._tell(c, text, frame)
        self._record(frame)

    @staticmethod
    def _tell(c: _Client, text: str, frame: BusFrame) -> None:
        """Deliver to a client: socketcand text for a socket client, the frame for an in-process node."""
        if c.sock is None:
            c.inbox.append(frame)
        else:
            c.out.append(text)

    def _error_text(self, t: float) -> str:
        return f"< error 20000000 {t:.6f} >"

    def _flush(self) -> None:
        now = self.now()
        for c in list(self._clients.values()):
            if c.sock is None or not c.out or now < c.hold_until:
                continue
            c.hold_until = 0.0
            payload = "".join(c.out).encode("ascii")
            c.out.clear()
            try:
                c.sock.settimeout(SEND_TIMEOUT)
                c.sock.sendall(payload)
                c.sock.setblocking(False)
            except OSError:  # gone, or not reading at all: it leaves the bus
                self._drop_client(c)

    def _record(self, frame: BusFrame) -> None:
        for r in self.recorders:
            r.record(frame)


class LocalNode:
    """An in-process client of the hub (`CanHub.attach`)."""

    def __init__(self, hub: CanHub, client: _Client) -> None:
        self._hub = hub
        self._client = client
        self.number = client.number

    def send(self, t: float, can_id: int, data: bytes) -> None:
        """Hand a classical frame to this node's controller at bus time t (it is queued, then arbitrated
        at the next `CanHub.run_bus`)."""
        with self._hub._lock:
            self._client.ids_sent.add(can_id)
            self._hub.stats.received += 1
            self._hub._submit(self.number, can_id, False, bytes(data), t)

    def receive(self, until: float) -> list[BusFrame]:
        """Frames (and error frames) the bus delivered to this node whose end is at or before `until`."""
        out = []
        with self._hub._lock:
            inbox = self._client.inbox
            while inbox and inbox[0].end <= until:
                out.append(inbox.popleft())
        return out


def bus_config(port: int, channel: str = "can0") -> dict[str, object]:
    """python-can options that join the hub on `port`. `tcp_tune` turns Nagle off in the client: without
    it, the second and third frame of a control cycle wait for the first one's ACK."""
    return {"interface": "socketcand", "host": "127.0.0.1", "port": port, "channel": channel,
            "tcp_tune": True}


__all__ = ["BusFrame", "CanHub", "Corrupt", "Delay", "Drop", "Fate", "FrameRecorder", "LocalNode",
           "MemoryRecorder",
           "NodeState", "bus_config"]
