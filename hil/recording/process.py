"""The rig's recorder in a process of its own, so that encoding (JSON, base64, protobuf) and chunk
compression (zstd) take no time from the rig's loop, whose wall time is the run's.

`RecorderProcess` has the `Recorder`'s record methods; each call is pickled as it is made (an array
the caller changes afterwards is recorded as it was) and sent down a pipe in batches to
`python -m hil.recording.process`, which makes the same calls on a real `Recorder` in the
same order, so the file is the one the rig would have written itself. The child ignores SIGINT and
SIGTERM (the rig decides when a run ends) and finishes the file at end of input: when the rig calls
`finish`, and also when the rig dies, so a killed run still leaves a finished file.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import os
import pickle
import signal
import subprocess
import sys
import threading
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from hil.child_env import checkout_env
from hil.peer_died import how_it_ended
from hil.profile import Profile
from hil.recording.writer import CHUNK_SIZE, Recorder

BATCH = 64  # calls per message on the pipe: one write syscall each
PIPE_SIZE = 1 << 20  # bytes: room for a few depth frames before the rig waits for the child
METHODS = ("json", "serial", "can", "depth", "laser_scan", "transform", "pose", "metadata")


class RecorderError(RuntimeError):
    """The recorder's process failed; its own message is in the rig's stderr."""


def _forward(name: str) -> Callable[..., None]:
    def method(self: RecorderProcess, *args: Any, **kwargs: Any) -> None:
        self._timed(name, args, kwargs)
    method.__name__ = name
    return method


class RecorderProcess:
    """The Recorder's interface (hil.recording.writer.Records) in front of a child process. Thread-safe: calls
    from the rig's threads are queued in the order they are made. With `profile`, the time the calls
    take here counts as its "recorder" part."""

    def __init__(self, output: Path, *, chunk_size: int = CHUNK_SIZE, profile: Profile | None = None) -> None:
        read_fd, write_fd = os.pipe()
        # above /proc/sys/fs/pipe-max-size it stays at the default size, which only costs waits
        with contextlib.suppress(OSError):
            fcntl.fcntl(write_fd, fcntl.F_SETPIPE_SZ, PIPE_SIZE)
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "hil.recording.process", str(read_fd), str(output), str(chunk_size)],
            pass_fds=[read_fd], env=checkout_env())
        os.close(read_fd)
        self.output = output
        self._conn = Connection(write_fd, readable=False)
        self._batch: list[bytes] = []  # each call pickled when made: what is recorded is what was passed
        self._lock = threading.Lock()
        self._profile = profile
        self.finished = False

    @property
    def pid(self) -> int:
        return self._proc.pid

    def poll(self) -> int | None:
        """The child's exit status once it has ended, else None (it ends only after `finish`)."""
        return self._proc.poll()

    def ended(self, status: int | None) -> str:
        """What to tell the user when the child has ended before `finish`."""
        how = "still running" if status is None else how_it_ended(status)
        return (f"the recorder's process ended mid-run ({how}); {self.output} is cut short: "
                f"`lead-hil recover {self.output}` saves what it has")

    def _call(self, name: str, args: tuple[Any, ...], kwargs: dict[str, Any]) -> None:
        with self._lock:
            if self.finished:
                raise RecorderError(f"{name}: the recording is finished")
            self._batch.append(pickle.dumps((name, args, kwargs), protocol=pickle.HIGHEST_PROTOCOL))
            if len(self._batch) >= BATCH:
                self._send()

    def _send(self) -> None:
        batch, self._batch = self._batch, []
        try:
            self._conn.send_bytes(pickle.dumps(batch, protocol=pickle.HIGHEST_PROTOCOL))
        except OSError as exc:  # the child has died: its traceback, if it had one, is on stderr
            raise RecorderError(self.ended(self._proc.wait())) from exc

    def _timed(self, name: str, args: tuple[Any, ...], kwargs: dict[str, Any]) -> None:
        if self._profile is None:
            self._call(name, args, kwargs)
            return
        with self._profile.part("recorder"):
            self._call(name, args, kwargs)

    # the Recorder's record methods, each sent on with its arguments
    json = _forward("json")
    serial = _forward("serial")
    can = _forward("can")
    depth = _forward("depth")
    laser_scan = _forward("laser_scan")
    transform = _forward("transform")
    pose = _forward("pose")
    metadata = _forward("metadata")

    def finish(self) -> None:
        """Send what is batched, end the input and wait until the child has finished the file; safe to
        call more than once."""
        with self._lock:
            if self.finished:
                return
            self.finished = True
            try:
                if self._batch:
                    self._send()
            finally:
                self._conn.close()
                status = self._proc.wait()
        if status != 0:  # killed, or failed to finish the file: said as wherever else its end is found
            raise RecorderError(self.ended(status))


def serve(conn: Connection, output: Path, chunk_size: int) -> None:
    """The child: every batch of calls on `conn` made on a Recorder, until end of input."""
    recorder = Recorder(output, chunk_size=chunk_size)
    try:
        while True:
            try:
                data = conn.recv_bytes()
            except EOFError:
                return
            for call in pickle.loads(data):
                name, args, kwargs = pickle.loads(call)
                if name not in METHODS:
                    raise ValueError(f"not a record method: {name!r}")
                getattr(recorder, name)(*args, **kwargs)
    finally:
        recorder.finish()


def main() -> None:
    ap = argparse.ArgumentParser(description="the rig's recorder process (started by RecorderProcess)")
    ap.add_argument("fd", type=int)
    ap.add_argument("output", type=Path)
    ap.add_argument("chunk_size", type=int)
    args = ap.parse_args()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    serve(Connection(args.fd, writable=False), args.output, args.chunk_size)


if __name__ == "__main__":
    main()
