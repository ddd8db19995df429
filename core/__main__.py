"""`python -m core --config FILE` (also `lead-core`): the core's production entry point, the same process
on the robot and in the harness. Exit status: 0 after a clean stop (SIGTERM/SIGINT), 1 when a device
cannot be opened or configured, 2 for a configuration error. Errors are one line naming the file and
key or the device, never a traceback."""

from __future__ import annotations

import argparse
import faulthandler
import logging
import signal
import sys
import threading

import can

from core import app_config
from core.app import CoreApp, StartupError
from core.config import ConfigError
from core.drivers.cia402 import DriveError
from core.telemetry import Telemetry


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="lead-core", description=__doc__.split("\n")[0])
    parser.add_argument("--config", required=True, metavar="FILE", help="the core's configuration (TOML)")
    args = parser.parse_args(argv)
    faulthandler.enable()  # a crash inside a C library (libOpenNI2, numba) still says where it happened
    logging.basicConfig(format="lead-core: %(name)s: %(message)s", level=logging.WARNING)
    # python-can's socketcand client warns whenever TCP splits a frame: noise, not an error
    logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.ERROR)
    try:
        config = app_config.load(args.config)
    except ConfigError as exc:
        print(f"lead-core: configuration error: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        telemetry = Telemetry(config.telemetry.socket, config.telemetry.mcap)
    except OSError as exc:
        print(f"lead-core: {config.file}: telemetry: {exc}", file=sys.stderr)
        return 1
    app = CoreApp(config, telemetry, stop)
    code = 0
    try:
        app.open()
        app.configure()
        app.event("running")
        app.run()
    except ConfigError as exc:
        print(f"lead-core: configuration error: {exc}", file=sys.stderr)
        code = 2
    except (StartupError, DriveError, can.CanError) as exc:
        print(f"lead-core: {exc}", file=sys.stderr)
        code = 1
    except Exception as exc:  # a fault must end in a safe stop and one line, never a traceback
        print(f"lead-core: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        code = 1
    finally:
        if code:
            app.event("error", exit_code=code)
        app.shutdown()
        telemetry.close()
    return code


if __name__ == "__main__":
    sys.exit(main())
