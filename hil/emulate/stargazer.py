"""`lead-hil emulate stargazer`: a StarGazer on a pty under the ceiling landmarks of
core/data/landmarks.toml, on a robot standing still or driving a circle."""

from __future__ import annotations

import argparse
import math

from core.description import load as load_description
from core.drivers.stargazer import LandmarkMap
from firmware_emulators.stargazer import StarGazer, StarGazerTruth
from hil import arguments
from hil.devices import stargazer as device
from hil.emulate import serve_serial_on_pty

DEVICE = device.NAME
HELP = "Hagisonic StarGazer landmark localiser on a pty"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--link", type=arguments.link_path,
                   help="also make this symlink to the pty (e.g. /tmp/ttyUSB-stargazer)")
    p.add_argument("--map", type=arguments.config_file,
                   help="landmark map (TOML); default: core/data/landmarks.toml")
    p.add_argument("--pose", type=arguments.pose, nargs=3, default=[2.5, 3.0, 0.0],
                   metavar=("X", "Y", "HEADING_DEG"),
                   help="the robot's pose in the room (m, m, deg)")
    p.add_argument("--circle", type=arguments.number(0.0, 100.0), default=0.0, metavar="RADIUS",
                   help="drive a circle of this radius (m) about X, Y at 0.3 m/s, starting with HEADING_DEG")
    p.add_argument("--update-delay", type=arguments.number(0.0, 60.0), default=2.5,
                   help="seconds from SetEnd to ~!ParameterUpdate` (the guide: 2-3 s)")
    p.add_argument("--seed", type=arguments.seed, default=0, help="seed of the measurement noise")


def run(args: argparse.Namespace) -> int:
    desc = load_description()
    marks = LandmarkMap.load(args.map) if args.map else LandmarkMap.load()
    mount = desc.stargazer.xyz
    device = StarGazer(list(marks.landmarks.values()), mount_xy=(float(mount[0]), float(mount[1])),
                       update_delay=args.update_delay, seed=args.seed)
    x0, y0, h0 = args.pose[0], args.pose[1], math.radians(args.pose[2])
    height = float(mount[2])
    r = args.circle

    def truth(t: float) -> StarGazerTruth:
        if r <= 0:
            return StarGazerTruth(x0, y0, h0, height)
        h = h0 + 0.3 * t / r  # counter-clockwise about (x0, y0), heading along the circle
        return StarGazerTruth(x0 + r * math.sin(h), y0 - r * math.cos(h), h, height)

    return serve_serial_on_pty(device, truth, args.link, name="StarGazer")
