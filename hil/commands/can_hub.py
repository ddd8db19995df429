"""`lead-hil can-hub`: the virtual CAN bus (socketcand protocol on 127.0.0.1) until SIGINT/SIGTERM; exits
non-zero if the hub's thread ever fails (a dead bus is never served silently)."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from typing import Any

from core.eds_file import CAN_BITRATES
from hil import arguments
from hil.canbus.hub import CanHub, bus_config


def register(sub: Any) -> None:
    p = sub.add_parser("can-hub", help="run the virtual CAN bus (python-can interface 'socketcand')")
    p.add_argument("--port", type=arguments.port, default=0,
                   help="TCP port on 127.0.0.1 (default: any free one)")
    p.add_argument("--bitrate", type=arguments.integer(*CAN_BITRATES), default=1_000_000,
                   help="modelled bus bitrate, bit/s")
    p.add_argument("--slcan", metavar="LINK", type=arguments.link_path, default=None,
                   help="also attach a USB-CAN adapter emulation (slcan) on a pty, linked at LINK")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    with CanHub(args.port, bitrate=args.bitrate) as hub:
        print(f"CAN hub on 127.0.0.1:{hub.port}", flush=True)
        print(f"python-can options: {json.dumps(bus_config(hub.port))}", flush=True)
        if args.slcan:
            from hil.canbus.slcan import SlcanAdapter

            with SlcanAdapter(bus_config(hub.port), link=args.slcan) as adapter:
                print(f"slcan adapter on {adapter.port.slave_path} (linked as {args.slcan})", flush=True)
                _serve(hub, stop)
        else:
            _serve(hub, stop)
        print(f"{hub.stats}", flush=True)
    if hub.failure is not None:
        print(f"lead-hil can-hub: the hub failed: {hub.failure!r}", file=sys.stderr)
        return 1
    return 0


def _serve(hub: CanHub, stop: threading.Event) -> None:
    """Until a signal, or the hub's thread ends (it has printed why)."""
    while not stop.wait(0.2) and not hub.dead.is_set():
        pass
