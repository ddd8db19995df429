"""The project's private OpenNI2 folder (build/openni2/): Debian's libOpenNI2 with the emulated Kinect's
driver plugin and the ONI file player beside it. Built by ci/setup.d/60-kinect.sh."""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDER = ROOT / "build" / "openni2"
SOCKET_ENV = "LEAD_HIL_KINECT_SOCKET"  # where the driver plugin finds the emulator (emu_kinect.cpp)
_SOURCE = ROOT / "firmware_emulators" / "openni2_driver" / "emu_kinect.cpp"
_PLUGIN = FOLDER / "OpenNI2" / "Drivers" / "libEmuKinect.so.0"
_BUILD = ROOT / "ci" / "setup.d" / "60-kinect.sh"


def openni2_folder() -> Path:
    """The folder to initialise OpenNI2 from; (re)builds the plugin if it is missing or out of date."""
    if not _PLUGIN.exists() or _PLUGIN.stat().st_mtime < _SOURCE.stat().st_mtime:
        done = subprocess.run(["bash", str(_BUILD)], capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"building the OpenNI2 driver plugin failed ({_BUILD}):\n{done.stderr}")
    return FOLDER
