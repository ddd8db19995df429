"""`lead-hil emulate drives`: the two CiA 402 wheel drives on any bus python-can reaches."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading

import can

from core import description
from firmware_emulators.cia402 import Cia402Drive, MotorParams
from hil import arguments
from hil.devices import drives as device
from hil.realtime import run_can_realtime

DEVICE = device.NAME
HELP = "CiA 402 wheel drives (CANopen) on a python-can bus"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--can", required=True, metavar="JSON", type=arguments.json_object,
                   help='python-can options, e.g. \'{"interface": "socketcand", "host": "127.0.0.1", '
                        '"port": 29536, "channel": "can0"}\'')
    p.add_argument("--nodes", type=arguments.node_ids, default=[1, 2],
                   help="CANopen node IDs, comma-separated (default 1,2)")
    p.add_argument("--boot-delay", type=arguments.number(0.0, 60.0), default=0.05,
                   help="s from power-on to the boot-up message")


def run(args: argparse.Namespace) -> int:
    options, nodes = args.can, args.nodes
    d = description.load()
    params = MotorParams(rated_power=d.motor.rated_power, rated_torque=d.motor.rated_torque,
                         peak_torque=d.motor.peak_torque, max_speed_rpm=d.motor.max_speed_rpm,
                         encoder_counts=d.motor.encoder_counts, gear_ratio=d.base.gear_ratio)
    drives = [Cia402Drive(n, params, boot_delay=args.boot_delay) for n in nodes]
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        bus = can.Bus(**options)
    except (can.CanError, ValueError, TypeError, OSError, ImportError) as exc:
        print(f"lead-hil emulate drives: --can {json.dumps(options)}: cannot open the bus: {exc}",
              file=sys.stderr)
        return 2
    with bus:
        print(f"CiA 402 drives {','.join(map(str, nodes))} on {bus.channel_info}", flush=True)
        run_can_realtime(drives, bus, stop)
    return 0
