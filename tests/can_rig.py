"""Test rig for CAN: the hub in this process, the drive emulator as a `lead-hil emulate drives` process."""

from __future__ import annotations

import json
import logging
import subprocess
import time
from collections.abc import Iterator
from contextlib import contextmanager

from conftest import lead_hil, project_env
from hil.canbus.hub import CanHub, MemoryRecorder, bus_config

# python-can's socketcand client warns whenever TCP splits a frame: noise, not an error
logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.ERROR)


@contextmanager
def emulated_drives(options: dict[str, object], nodes: str = "1,2") -> Iterator[subprocess.Popen[str]]:
    proc = subprocess.Popen(lead_hil("emulate", "drives", "--can", json.dumps(options), "--nodes", nodes),
                            env=project_env(), stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.startswith(f"CiA 402 drives {nodes} on "), line
        yield proc
    finally:
        proc.terminate()
        proc.wait(10)


@contextmanager
def hub_with_drives(nodes: str = "1,2") -> Iterator[CanHub]:
    """Yields once every node has sent its boot-up: a master starting during a node's boot could take
    the power-on boot-up for the answer to its own reset (as on a real bus)."""
    with CanHub() as hub:
        rec = MemoryRecorder()
        hub.add_recorder(rec)
        with emulated_drives(bus_config(hub.port), nodes):
            wanted = {0x700 + int(n) for n in nodes.split(",")}
            end = time.monotonic() + 10
            while not wanted <= {f.can_id for f in rec.frames if f.data == b"\x00"}:
                assert time.monotonic() < end, "the drives never booted"
                time.sleep(0.01)
            hub.recorders.remove(rec)
            yield hub
