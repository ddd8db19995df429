"""Every fault kind the rig can act, by name: the serial lines' (on each device whose emulated link is a
serial line), the bus's and the drives' (hil/faults), each device's own (hil/devices) and the world's
(hil/world_faults)."""

from __future__ import annotations

from hil import world_faults
from hil.devices import DEVICES
from hil.faults import can, serial_line
from hil.faults.kind import FaultKind, registry

SERIAL_LINES = tuple(name for name, d in DEVICES.items() if d.serial_line)
KINDS: dict[str, FaultKind] = registry(serial_line.kinds(SERIAL_LINES), can.KINDS,
                                      *(d.fault_kinds for d in DEVICES.values()), world_faults.KINDS)
