"""libOpenNI2 and threads: a thread's first call probes every earlier caller with pthread_kill(id, 0), a
read of an ended thread's freed descriptor. The core loads OpenNI2 on its main thread before its Kinect
reader enters (core.drivers.kinect.initialize); these runs show that order survives what crashed."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap

import pytest

from conftest import project_env
from hil.openni2_folder import openni2_folder

# A device thread enters OpenNI2 and ends; threads with larger stacks (they cannot reuse its cached stack),
# all alive at once, then end too, so glibc's 40 MiB stack cache unmaps the oldest, the device thread's;
# then the main thread calls OpenNI2, as the core's shutdown does when it closes the Kinect.
SCRIPT = textwrap.dedent("""
    import os, sys, threading, time
    from openni import openni2
    from core.drivers import kinect
    folder = sys.argv[2]
    if sys.argv[1] == "main-first":
        kinect.initialize(folder)
        device_thread = lambda: openni2.get_version()
    else:  # the order the core had: only the reader's thread loaded and used OpenNI2
        device_thread = lambda: (openni2.initialize(folder), openni2.get_version())
    def end(threads):  # join() returns before the system thread is gone and its stack given back
        for t in threads:
            t.join()
        while any(os.path.exists(f"/proc/self/task/{t.native_id}") for t in threads):
            time.sleep(0.001)
    t = threading.Thread(target=device_thread)
    t.start()
    end([t])
    threading.stack_size(16 << 20)
    go = threading.Event()  # all alive at once: each its own stack (one that ended first gave its own
    others = [threading.Thread(target=go.wait) for _ in range(8)]  # to the next, under load)
    for o in others:
        o.start()
    go.set()
    end(others)
    openni2.get_version()
    print("main thread called OpenNI2", flush=True)
    os._exit(0)
""")


def _run(order: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-X", "faulthandler", "-c", SCRIPT, order, str(openni2_folder())],
                          capture_output=True, text=True, timeout=60, env=project_env())


@pytest.mark.parametrize("attempt", range(3))
def test_with_the_main_thread_first_a_later_call_after_a_thread_ended_is_safe(attempt: int) -> None:
    done = _run("main-first")
    assert done.returncode == 0 and "main thread called OpenNI2" in done.stdout, done.stderr


def test_the_order_the_core_had_crashes_without_a_trace() -> None:
    """The control: the same run with the device thread first ends in SIGSEGV, and faulthandler prints
    nothing (glibc's pthread_kill blocks every signal before it touches the descriptor). Should a newer
    libOpenNI2 stop probing ended threads, this fails and the main-thread rule may be relaxed."""
    done = _run("thread-first")
    assert done.returncode == -signal.SIGSEGV, (done.returncode, done.stdout, done.stderr)
    assert "main thread called OpenNI2" not in done.stdout and "Fatal Python error" not in done.stderr


def test_loading_openni2_first_on_another_thread_is_refused() -> None:
    """In a fresh process (OpenNI2 is process-global), so that no earlier load on the main thread hides it."""
    script = textwrap.dedent("""
        import sys, threading
        from openni import openni2
        from core.drivers.kinect import KinectError, initialize
        def load():
            try:
                initialize(sys.argv[1])
            except KinectError as exc:
                print(exc)
        t = threading.Thread(target=load, name="reader-kinect")
        t.start()
        t.join()
        print("loaded:", openni2.is_initialized())
    """)
    done = subprocess.run([sys.executable, "-c", script, str(openni2_folder())], capture_output=True,
                          text=True, timeout=60, env=project_env())
    assert done.returncode == 0, done.stderr
    refusal, loaded = done.stdout.strip().splitlines()
    assert "on the main thread first" in refusal and "reader-kinect" in refusal
    assert loaded == "loaded: False"
