"""`lead-hil emulate kinect`: the emulated Kinect for any OpenNI2 program, showing a user walking behind
the robot; with --record, N frames recorded through OpenNI2's own Recorder into an ONI file."""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import tempfile
import threading
from pathlib import Path

from core import description
from core.drivers.kinect import KinectConfig, KinectDriver, KinectError
from firmware_emulators.kinect import HFOV, MODES, VFOV, DepthTruth, KinectEmulator
from firmware_emulators.kinect_wire import Mode
from hil import arguments
from hil.devices import kinect as device
from hil.kinect_feed import KinectFeed, Truth, record_frames
from hil.openni2_folder import SOCKET_ENV, openni2_folder
from hil.ports.unix_socket import UnixSocketServer
from pybullet_world import person
from pybullet_world.raycast import Intrinsics, Scene

DEVICE = device.NAME
HELP = "emulated Kinect (OpenNI2 device emu://kinect); --record writes an ONI file"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--mode", choices=("320x240", "640x480"), default="320x240",
                        help="depth mode to record in (a live OpenNI2 program picks its own)")
    parser.add_argument("--record", type=arguments.out_file, metavar="FILE.oni",
                        help="record through openni2.Recorder")
    parser.add_argument("--frames", type=arguments.integer(1, 100_000), default=30,
                        help="frames to record (with --record)")
    parser.add_argument("--socket", type=arguments.socket_path,
                        help="Unix socket for the driver plugin (default: in /tmp)")
    parser.add_argument("--seed", type=arguments.seed, default=0, help="seed of the sensor noise")


def walking_user() -> Truth:
    """The "walking" test sequence, looping, rendered at the mode the driver asked for."""
    robot = description.load()
    seq = person.sequences(-float(robot.linkage.mount[2]))[0]
    scene = Scene()
    person.room(scene, seq.poses[0].floor_z)
    body = person.Body.add_to(scene, seq.poses[0])

    def truth(t: float, mode: Mode) -> DepthTruth:
        k = Intrinsics.from_fov(mode.width, mode.height, math.degrees(HFOV), math.degrees(VFOV))
        body.set_pose(seq.poses[round(t * 30) % len(seq.poses)])
        return DepthTruth(scene.depth_image(robot.kinect.rotation, robot.kinect.translation, k))

    truth(0.0, MODES[0])  # compiles the ray caster now, not while the driver waits for frames
    return truth


def run(args: argparse.Namespace) -> int:
    folder = openni2_folder()
    sock = args.socket or Path(tempfile.mkdtemp(prefix="lead-hil-")) / "kinect.sock"
    os.environ[SOCKET_ENV] = str(sock)  # for the driver plugin loaded into this process (--record)
    with UnixSocketServer(sock) as server, \
            KinectFeed(KinectEmulator(args.seed), server, walking_user()) as feed:
        if args.record is not None:
            return record(args, folder, feed)
        print(f"emulated Kinect emu://kinect: run OpenNI2 programs with {SOCKET_ENV}={sock} and the "
              f"OpenNI2 folder {folder} (openni2.initialize, or LD_LIBRARY_PATH for C/C++)", flush=True)
        stop = threading.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        stop.wait()
    return 0


def record(args: argparse.Namespace, folder: Path, feed: KinectFeed) -> int:
    w, h = (int(v) for v in args.mode.split("x"))
    feed.budget = 0  # hold frames back until the Recorder is attached
    with KinectDriver.open(KinectConfig("emu://kinect", str(folder), w, h)) as driver:
        try:
            record_frames(driver, feed, args.record, args.frames)
        except KinectError as exc:
            print(f"lead-hil emulate kinect: {exc}", file=sys.stderr)
            return 1
    size = args.record.stat().st_size
    print(f"recorded {args.frames} frames of {args.mode} to {args.record} ({size} bytes)")
    return 0
