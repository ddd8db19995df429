"""hil.coreside.process_idle against real processes: one that computes, one that waits on its input."""

from __future__ import annotations

import contextlib
import subprocess
import sys
import time
from collections.abc import Iterator

from hil.coreside.process_idle import snapshot


def _settled(pid: int, want: bool, wait: float = 5.0) -> bool:
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline:
        if snapshot(pid).asleep == want:
            return True
        time.sleep(0.01)
    return False


@contextlib.contextmanager
def _line_server(code: str) -> Iterator[subprocess.Popen[bytes]]:
    """A process running `code` on its stdin lines, asleep on its input to begin with; killed after."""
    p = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    try:
        assert _settled(p.pid, True)
        yield p
    finally:
        p.kill()
        p.wait()


def test_a_process_waiting_on_its_input_is_asleep_and_one_that_computes_is_not() -> None:
    waiting = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"], stdin=subprocess.PIPE)
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        assert _settled(waiting.pid, True)
        assert not any(snapshot(busy.pid).asleep for _ in range(50))  # a spinning thread is always R
        assert snapshot(busy.pid).threads
    finally:
        busy.kill()
        waiting.communicate(b"")
        busy.wait()
    gone = snapshot(waiting.pid)
    assert gone.threads == 0 and not gone.asleep


def test_a_thread_woken_by_input_makes_the_process_busy_until_it_is_done() -> None:
    # reads a line, computes for ~0.3 s, waits again: busy in between, asleep before and after
    code = "import sys\nfor line in sys.stdin:\n    s = sum(range(10**7))\n    print(s, flush=True)\n"
    with _line_server(code) as p:
        assert p.stdin is not None and p.stdout is not None
        p.stdin.write(b"go\n")
        p.stdin.flush()
        assert _settled(p.pid, False, wait=1.0)
        assert p.stdout.readline().strip() == str(sum(range(10**7))).encode()
        assert _settled(p.pid, True)


def test_a_wake_up_shows_in_the_sleep_count_even_when_it_is_over() -> None:
    with _line_server("import sys\nfor line in sys.stdin:\n    print(line.strip(), flush=True)\n") as p:
        assert p.stdin is not None and p.stdout is not None
        before = snapshot(p.pid)
        p.stdin.write(b"x\n")
        p.stdin.flush()
        assert p.stdout.readline() == b"x\n"  # answered: it woke, and by now it may be asleep again
        assert _settled(p.pid, True)
        after = snapshot(p.pid)
        assert before.asleep and after.asleep and after.sleeps > before.sleeps
