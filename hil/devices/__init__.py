"""The rig's devices, one module each (hil.devices.base says what a module defines), in the order the rig
builds them, steps them (ties between devices' emissions go by it) and configures the core with them.

Adding a device is adding its module and its line here; nothing else in `hil` names a device.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from hil.devices import drives, encoders, kinect, laser, mti, stargazer
from hil.devices.base import Device
from hil.stream_hosts import StreamHosts

BACKENDS = (mti, encoders, laser, stargazer, kinect, drives)
DEVICES: dict[str, Device] = {m.DEVICE.name: m.DEVICE for m in BACKENDS}


def start_streams(where: Mapping[str, str], modes: Mapping[str, Any] | None = None) -> StreamHosts:
    """What the devices' drivers would send to start their streams, into the rig's ports (`where`: device
    name -> its port, as `Rig.ports()` gives; `modes`: a device's stream mode, e.g. the Kinect's)."""
    hosts = StreamHosts()
    for name, device in DEVICES.items():
        if name in where:
            host = device.start_stream(where[name], (modes or {}).get(name))
            if host is not None:
                hosts.sockets.append(host)
    return hosts
