"""A thread's time slice under Linux's fair scheduler (EEVDF, Linux >= 6.12: sched_attr.sched_runtime of
a SCHED_OTHER thread is its slice), set and read with sched_setattr/sched_getattr.

Why the rig wants it: bytes written into a pty reach its reader through a kernel worker
(flush_to_ldisc on the events_unbound workqueue), an ordinary thread. A busy ordinary thread of the rig
keeps its CPU to the end of its slice, so the worker, and the host behind it, waited for the next tick
(4 ms at HZ=250): MTi period p99 3 ms at the host, with the writes on time (traced, docs/rig.md). A
thread with a longer slice than the worker's default is preempted at once by it (EEVDF's PREEMPT_SHORT).
Children and threads started afterwards inherit the slice.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import platform
import struct
from collections.abc import Iterator

LONG_SLICE = 0.010  # s: far above the default (0.7 ms times 1 + log2 of the CPUs: 1.4 ms on 2); max 100 ms

_ATTR = struct.Struct("=IIQiIQQQII")  # struct sched_attr, version 1 (56 bytes)
_SYSCALLS = {"x86_64": (314, 315), "aarch64": (274, 275)}  # (sched_setattr, sched_getattr)


def _libc() -> ctypes.CDLL:
    return ctypes.CDLL(None, use_errno=True)


def get_slice(tid: int = 0) -> float | None:
    """The slice (s) of thread `tid` (0: the caller), None when this kernel or machine cannot say."""
    calls = _SYSCALLS.get(platform.machine())
    if calls is None:
        return None
    buf = ctypes.create_string_buffer(_ATTR.size)
    if _libc().syscall(calls[1], tid, buf, _ATTR.size, 0) != 0:
        return None
    _, policy, _, _, _, runtime, *_ = _ATTR.unpack(buf.raw)
    return runtime / 1e9 if policy == 0 else None  # SCHED_OTHER only: a FIFO thread has no slice


def set_slice(seconds: float, tid: int = 0) -> str | None:
    """Give thread `tid` (0: the caller), an ordinary (SCHED_OTHER) thread, a slice of `seconds` (0: the
    kernel's default). None when done, else why not: like SCHED_FIFO, a refusal is an answer."""
    calls = _SYSCALLS.get(platform.machine())
    if calls is None:
        return f"no sched_setattr number known for {platform.machine()}"
    if os.sched_getscheduler(tid) != os.SCHED_OTHER:
        return "not an ordinary (SCHED_OTHER) thread"
    nice = os.getpriority(os.PRIO_PROCESS, tid)  # setattr sets the nice value too: keep it
    attr = _ATTR.pack(_ATTR.size, os.SCHED_OTHER, 0, nice, 0, round(seconds * 1e9), 0, 0, 0, 0)
    libc = _libc()
    if libc.syscall(calls[0], tid, ctypes.create_string_buffer(attr), 0) != 0:
        return os.strerror(ctypes.get_errno())
    got = get_slice(tid)
    if seconds > 0 and (got is None or abs(got - seconds) > 1e-9):  # before 6.12 the slice is ignored
        return f"the kernel keeps its own slice (asked {seconds * 1e3:g} ms, has {got})"
    return None


@contextlib.contextmanager
def kernel_default() -> Iterator[None]:
    """The caller's thread has the kernel's default slice inside the block: for starting a process that
    must not inherit the caller's (the core, which runs as on the robot; a bench's host)."""
    before = get_slice()
    if set_slice(0.0) is not None or before is None:
        yield
        return
    try:
        yield
    finally:
        set_slice(before)
