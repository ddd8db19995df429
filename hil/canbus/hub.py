"""A virtual CAN bus for machines without kernel CAN: a hub speaking the socketcand protocol.

Every participant is an ordinary python-can client (`interface="socketcand"`) on 127.0.0.1. The hub
relays each frame to every other client in the order the bus carries them, models bus time (each frame
gets the start/end of its wire time at the configured bitrate; frames waiting for the bus are
arbitrated by ID), records every frame through `FrameRecorder`s and offers fault hooks.

A frame starts when the modelled bus is free and is relayed then; the timestamp receivers see is the
end of its wire time (when a real controller stamps it). Offered load beyond the bitrate queues, as on
a real bus (`stats.max_queue`: the most frames ever waiting).

A misbehaving client costs that client its command or its connection, never the bus: every write to a
client is non-blocking from a bounded buffer, its commands are read in bounded memory
(hil.canbus.socketcand), and the hub's thread, if it ever fails, says so (`failure`, `dead`).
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
import sys
import termios
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from hil.canbus.socketcand import CommandReader, Refused, error_frame_text, frame_text, parse_send, refusal
from hil.canbus.wire import arbitration_key, wire_time

# A client joining may coalesce our "< ok >" with the first frames in one recv(), which python-can's
# handshake rejects; frames for a client are held (not lost) this long after its rawmode "< ok >".
JOIN_HOLD = 0.05
# Frames are started up to this far ahead of the wall clock (what has arrived by now is arbitrated), so
# the hub need not wake for every frame of a busy bus.
HORIZON = 0.0005
SEND_TIMEOUT = 2.0  # a client that reads nothing for this long is disconnected rather than stall the bus
MAX_BACKLOG = 4 << 20  # bytes waiting for a client beyond its socket buffer; past it, it is disconnected
FD_LIMIT = 1024  # select() watches descriptors below FD_SETSIZE only: a connection at or above is refused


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
    malformed: int = 0  # commands refused (answered `< error ... >`, the connection stays)
    garbage_bytes: int = 0  # bytes outside any command, or in one too long to be one (dropped)
    tx_full: int = 0  # sends refused because the client's transmit queue was full
    refused: int = 0  # connections refused (too many clients)
    disconnected: int = 0  # clients the hub gave up on (not reading, or their connection failed)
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
        self.reader = CommandReader()
        self.out: list[str] = []  # frames not yet written (held while the client joins)
        self.out_bytes = 0
        self.wbuf = bytearray()  # written, not yet taken by its socket
        self.stalled_since: float | None = None  # wall time since which wbuf has not moved
        self.writing = False  # registered for write readiness
        self.raw = False
        self.hold_until = 0.0
        self.state = NodeState.ERROR_ACTIVE
        self.ids_sent: set[int] = set()  # standard IDs only: bounded, and COB-IDs are standard
        self.held = 0  # its frames in the hub's hold
        self.closed = False


class CanHub:
    """The hub. `start()` runs it on a thread; `port` is where clients connect (127.0.0.1 only)."""

    MAX_CLIENTS = 256  # socket clients at once; more are refused
    MAX_TX_QUEUE = 16384  # frames a client may have waiting for the bus (its controller's queue)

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
        self._wake_w.setblocking(False)  # a full wake pipe already wakes the thread: never wait on it
        self._sel = selectors.SelectSelector()  # microsecond timeouts (epoll rounds to milliseconds)
        self._sel.register(self._listener, selectors.EVENT_READ, None)
        self._sel.register(self._wake_r, selectors.EVENT_READ, None)
        self._closing: list[_Client] = []  # dropped clients whose sockets the hub's thread closes
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.failure: BaseException | None = None  # what ended the hub's thread, if not stop()
        self.dead = threading.Event()  # the hub's thread has ended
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

    def remove_fault(self, rule: FaultRule) -> None:
        """End a rule that `add_fault` made (a fault with a duration ends)."""
        with self._lock:
            if rule in self._faults:
                self._faults.remove(rule)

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
                self._tell(c, error_frame_text(t), BusFrame(next(self._seq), 0, 0, False, b"", t, t, t,
                                                             Fate.RELAYED, True))
        self._wake()

    def error_frame(self) -> None:
        """Inject an error frame on the bus (every client sees it)."""
        with self._lock:
            t = max(self.now(), self._bus_free)
            end = t + 14 / self.bitrate  # 6 dominant flag bits + 8 delimiter bits
            self._bus_free = end
            frame = BusFrame(next(self._seq), 0, 0, False, b"", t, t, end, Fate.RELAYED, True)
            text = error_frame_text(end)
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
        """Hold mode: hand the held frames that arrived before arrival number `before` (default: all) to
        their sender's controller at the rig's time now, in arrival order; how many. They start at the
        rig's next `run_bus`, in arbitration with whatever else it handed in for that time."""
        with self._lock:
            n = len(self._held) if before is None else sum(1 for h in self._held if h[0] < before)
            held, self._held = self._held[:n], self._held[n:]
            self.released += n
            now = self.now()
            for _, sender, can_id, extended, data in held:
                if sender in self._clients:
                    self._clients[sender].held -= 1
                self._submit(sender, can_id, extended, data, now)
        return len(held)

    def unread(self) -> int:
        """Bytes the socket clients have sent that the hub's thread has not taken in yet (still in the
        kernel; a command begun and not ended counts too)."""
        n = 0
        with self._lock:
            for c in self._clients.values():
                if c.sock is None:
                    continue
                n += c.reader.pending
                with contextlib.suppress(OSError):
                    n += int(struct.unpack("i", fcntl.ioctl(c.sock.fileno(), termios.FIONREAD, b"\0" * 4))[0])
        return n

    def next_local_delivery(self, after: float) -> float | None:
        """The end (bus time) of the earliest frame on the wire after `after`, if any: one already
        started towards an in-process node, or the next to start of those waiting for the bus (nothing
        else being handed in, that is when it will end)."""
        with self._lock:
            ends = [f.end for c in self._clients.values() if c.sock is None for f in c.inbox if f.end > after]
            nxt = self._next_start()
            if nxt is not None:
                ends.append(self._end(*nxt))
            ends = [e for e in ends if e > after]
            return min(ends) if ends else None

    def run_bus(self) -> None:
        """Start whatever is due on the bus now (the rig calls it after handing frames in; the hub's
        own thread does the same for its socket clients unless the bus is stepped)."""
        with self._lock:
            self._run_bus()
            self._flush()

    # -- lifecycle ---------------------------------------------------------------------------------------
    def start(self) -> CanHub:
        self._thread = threading.Thread(target=self.serve, name=f"canhub:{self.port}", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """The thread ends; frames still waiting go on the bus at their times (recorded, and written to
        the clients still connected), so nothing handed in is missing from the record."""
        self._stop.set()
        self._wake()
        if self._thread is not None:
            self._thread.join(5)
        with self._lock:
            self._run_bus(final=True)
            self._flush()
            for c in list(self._clients.values()):
                if c.sock is not None:
                    c.sock.close()
            for c in self._closing:
                assert c.sock is not None
                c.sock.close()
            self._closing.clear()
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
        """The hub's thread. Should it ever fail, the failure is kept in `failure`, printed, and `dead`
        set: a caller (lead-hil can-hub) ends rather than serve a dead bus."""
        try:
            while not self._stop.is_set():
                self._serve_once()
        except BaseException as e:
            self.failure = e
            print(f"CAN hub on port {self.port}: its thread failed:", file=sys.stderr)
            traceback.print_exc(file=sys.stderr)
        finally:
            self.dead.set()

    def _timeout(self) -> float | None:
        """How long the hub's thread may sleep: until the next frame is due on a bus it runs, a join hold
        ends, or a client that is not reading runs out of time."""
        timeout = None
        now = self.now()
        if not self.stepped:  # a stepped bus is run by the rig's calls alone
            due = [q[0].ready for q in self._queues.values() if q]
            if self._delayed:
                due.append(self._delayed[0].ready)
            if due:
                timeout = max(0.0, min(due) - now, self._bus_free - HORIZON - now)
        wall = time.monotonic()
        for c in self._clients.values():
            if c.out and c.hold_until:
                timeout = min(timeout, max(0.0, c.hold_until - now)) if timeout is not None \
                    else max(0.0, c.hold_until - now)
            if c.stalled_since is not None:
                left = max(0.0, c.stalled_since + SEND_TIMEOUT - wall)
                timeout = left if timeout is None else min(timeout, left)
        if self.stepped and timeout is not None:
            timeout = max(timeout, 0.001)  # time may stand still: poll, do not spin
        return timeout

    def _serve_once(self) -> None:
        with self._lock:
            self._close_dropped()
            timeout = self._timeout()
        for key, events in self._sel.select(timeout):
            if key.fileobj is self._listener:
                self._accept()
            elif key.fileobj is self._wake_r:
                with contextlib.suppress(BlockingIOError):
                    self._wake_r.recv(4096)
            else:
                c = key.data
                if events & selectors.EVENT_WRITE:
                    with self._lock:
                        self._write(c)
                if events & selectors.EVENT_READ and not c.closed:
                    self._read(c)
        with self._lock:
            if not self.stepped:
                self._run_bus()
            self._flush()
            self._close_dropped()

    def _close_dropped(self) -> None:
        """(hub's thread, locked) Close what was dropped, and watch for write readiness where a client has
        bytes waiting: only this thread touches the selector, so no socket closes under its select()."""
        for c in self._closing:
            assert c.sock is not None
            with contextlib.suppress(KeyError, ValueError):
                self._sel.unregister(c.sock)
            c.sock.close()
        self._closing.clear()
        for c in self._clients.values():
            if c.sock is not None and c.writing != bool(c.wbuf):
                c.writing = bool(c.wbuf)
                events = selectors.EVENT_READ | (selectors.EVENT_WRITE if c.writing else 0)
                self._sel.modify(c.sock, events, c)

    def _accept(self) -> None:
        for _ in range(64):  # a burst of connections is taken in one go
            try:
                sock, _ = self._listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError as e:  # out of descriptors: the connection waits in the backlog
                print(f"CAN hub on port {self.port}: accept failed: {e}", file=sys.stderr)
                return
            sock.setblocking(False)
            with self._lock:
                sockets = sum(1 for c in self._clients.values() if c.sock is not None)
                if sockets >= self.MAX_CLIENTS or sock.fileno() >= FD_LIMIT:
                    self.stats.refused += 1
                    with contextlib.suppress(OSError):
                        sock.send(refusal("too many clients"))
                    sock.close()
                    continue
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                c = _Client(next(self._numbers), sock)
                self._clients[c.number] = c
                self.stats.clients += 1
                self._sel.register(sock, selectors.EVENT_READ, c)
                self._answer(c, b"< hi >")

    def _drop_client(self, c: _Client) -> None:
        """(locked, any thread) The client leaves the bus; the hub's thread closes its socket."""
        if c.closed:
            return
        c.closed = True
        self._clients.pop(c.number, None)
        self._closing.append(c)
        if threading.current_thread() is not self._thread:
            self._wake()

    def _read(self, c: _Client) -> None:
        assert c.sock is not None  # only socket clients are registered with the selector
        try:
            chunk = c.sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            chunk = b""
        with self._lock:
            if not chunk:
                self._drop_client(c)
                return
            now = self.now()
            before = c.reader.garbage_bytes
            commands = c.reader.feed(chunk)
            self.stats.garbage_bytes += c.reader.garbage_bytes - before
            for body in commands:
                if c.closed:
                    return
                self._command(c, body, now)

    def _command(self, c: _Client, body: str, now: float) -> None:
        if body.startswith("send"):
            try:
                can_id, extended, data = parse_send(body)
            except Refused as e:
                self.stats.malformed += 1
                self._answer(c, refusal(str(e)))
                return
            if len(self._queues.get(c.number, ())) + c.held >= self.MAX_TX_QUEUE:
                self.stats.tx_full += 1
                self._answer(c, refusal("transmit queue full"))
                return
            self.stats.received += 1
            if not extended:
                c.ids_sent.add(can_id)
            self.last_arrival = time.monotonic()
            number, self.arrivals = self.arrivals, self.arrivals + 1
            for observe in self.arrival_observers:
                observe(number, c.number, can_id, data)
            if self.hold:
                c.held += 1
                self._held.append((number, c.number, can_id, extended, data))
            else:
                self._submit(c.number, can_id, extended, data, now)
        elif body.startswith("open "):
            self._answer(c, b"< ok >")
        elif body == "rawmode":
            self._answer(c, b"< ok >")
            c.raw = True
            c.hold_until = now + JOIN_HOLD
        else:
            self.stats.malformed += 1
            self._answer(c, refusal("unknown command"))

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

    def _next_start(self) -> tuple[_Pending, float] | None:
        """The frame that wins the bus next, and when it starts: when the bus is free, of the senders'
        oldest frames ready by then, the one arbitration favours. Ties (one ID from two senders, which a
        real bus forbids) go to the lower client number, never to whichever arrived first."""
        heads = [q[0] for q in self._queues.values() if q]
        if not heads:
            return None
        t = max(self._bus_free, min(h.ready for h in heads))
        win = min((h for h in heads if h.ready <= t),
                  key=lambda h: (arbitration_key(h.can_id, h.extended), h.sender, h.order))
        return win, t

    def _end(self, p: _Pending, start: float) -> float:
        end = start + wire_time(p.can_id, p.data, self.bitrate, p.extended)
        sender = self._clients.get(p.sender)
        if sender is not None and sender.state is NodeState.ERROR_PASSIVE:
            end += 8 / self.bitrate  # suspend transmission
        return end

    def _run_bus(self, final: bool = False) -> None:
        """Start frames while the bus is free (`_next_start`). A stepped bus starts those due by its
        clock's time, and only when the rig calls (run_bus): the rig hands in a step's frames (both
        drives', each at its own bus time) and then runs the bus, so frames of one bus time meet in
        arbitration whichever sender handed its frame in first. A bus on the wall clock starts frames up
        to HORIZON ahead. `final`: everything waiting, now."""
        now = self.now()
        limit = math.inf if final else now if self.stepped else now + HORIZON
        while self._delayed and self._delayed[0].ready <= limit:
            p = heapq.heappop(self._delayed)
            self._queues.setdefault(p.sender, deque()).append(p)
        while (nxt := self._next_start()) is not None:
            win, t = nxt
            if t > limit:
                return
            queue = self._queues[win.sender]
            queue.popleft()
            if not queue:
                del self._queues[win.sender]  # no entry per client that ever sent
            self._queued -= 1
            self._transmit(win, t)

    def _transmit(self, p: _Pending, start: float) -> None:
        end = self._end(p, start)
        self._bus_free = end
        corrupted = p.corrupt
        if corrupted:
            self.stats.corrupted += 1
        else:
            self.stats.relayed += 1
        frame = BusFrame(next(self._seq), p.sender, p.can_id, p.extended, p.data, p.arrival, start, end,
                         Fate.CORRUPTED if corrupted else Fate.RELAYED, corrupted)
        text = ""  # socketcand's text, made for the first socket client it goes to (in-process nodes: none)
        for c in self._clients.values():
            if c.raw and c.state is not NodeState.BUS_OFF and (corrupted or c.number != p.sender):
                if c.sock is not None and not text:
                    text = (error_frame_text(end) if corrupted
                            else frame_text(p.can_id, p.extended, end, p.data))
                self._tell(c, text, frame)
        self._record(frame)

    def _tell(self, c: _Client, text: str, frame: BusFrame) -> None:
        """Deliver to a client: socketcand text for a socket client, the frame for an in-process node."""
        if c.sock is None:
            c.inbox.append(frame)
            return
        c.out.append(text)
        c.out_bytes += len(text)
        if c.out_bytes + len(c.wbuf) > MAX_BACKLOG:
            self._give_up(c)

    def _answer(self, c: _Client, text: bytes) -> None:
        """(locked) A reply to a client's command: written now, ahead of any frames held for it."""
        c.wbuf += text
        self._write(c)

    def _flush(self) -> None:
        """(locked) Frames to the socket clients that are not joining; what a socket does not take now
        waits in its client's buffer (the hub's thread writes it when the socket is ready)."""
        now = self.now()
        for c in list(self._clients.values()):
            if c.sock is None or not c.out or now < c.hold_until:
                continue
            c.hold_until = 0.0
            c.wbuf += "".join(c.out).encode("ascii")
            c.out.clear()
            c.out_bytes = 0
            self._write(c)
        wall = time.monotonic()
        for c in list(self._clients.values()):
            if c.stalled_since is not None and wall - c.stalled_since > SEND_TIMEOUT:
                self._give_up(c)  # not reading at all: it leaves the bus rather than stall it

    def _write(self, c: _Client) -> None:
        """(locked) As much of the client's buffer as its socket takes, never blocking."""
        if c.closed or not c.wbuf:
            return
        assert c.sock is not None
        try:
            n = c.sock.send(c.wbuf)
        except (BlockingIOError, InterruptedError):
            n = 0
        except OSError:  # gone
            self._drop_client(c)
            return
        if n:
            del c.wbuf[:n]
            c.stalled_since = None
        if not c.wbuf:
            return
        if c.stalled_since is None:
            c.stalled_since = time.monotonic()
        if len(c.wbuf) > MAX_BACKLOG:
            self._give_up(c)
        elif not c.writing and threading.current_thread() is not self._thread:
            self._wake()  # the hub's thread watches for the socket to take the rest

    def _give_up(self, c: _Client) -> None:
        self.stats.disconnected += 1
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
