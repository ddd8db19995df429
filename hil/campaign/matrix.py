"""What the campaign runs: one fault of every kind (a serial line's on every serial device), on each
scenario, for each seed; `slice` is the part CI runs."""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass

from hil.fault_kinds import KINDS, SERIAL_LINES

START, LENGTH = 3.0, 1.0  # s from the scenario's start: the robot moves by then; how long a fault lasts
DURATION = 6.0  # s of a campaign run
# parameters that make a fault of the kind show (a kind's defaults are its mildest form)
PARAMS = {"can.drop": "id=-1", "can.corrupt": "id=-1", "drive.emcy": "code=over_current"}
TARGETS = {"can.busoff": ("left",), "drive.heartbeat": ("right",), "drive.emcy": ("left", "right")}


@dataclass(frozen=True)
class Cell:
    scenario: str
    seed: int
    fault: str  # KIND@START[+DURATION][:PARAMS]

    @property
    def name(self) -> str:
        """Its folder's name: the scenario, the seed and the whole fault (one folder a cell)."""
        return f"{self.scenario}-seed{self.seed}-" + re.sub(r"[^A-Za-z0-9.+=-]+", "_", self.fault)


def faults() -> list[str]:
    out = []
    for name, kind in KINDS.items():
        targets = SERIAL_LINES if name.startswith("serial.") else TARGETS.get(name, kind.targets[:1])
        for target in targets:
            when = f"{START:g}" + (f"+{LENGTH:g}" if kind.needs_duration else "")
            params = ",".join(p for p in (f"target={target}", PARAMS.get(name, "")) if p)
            out.append(f"{name}@{when}:{params}")
    return out


def full(scenarios: tuple[str, ...] = ("walk",), seeds: tuple[int, ...] = (0, 1)) -> list[Cell]:
    return [Cell(sc, seed, f) for sc, seed, f in itertools.product(scenarios, seeds, faults())]


# one of each way the core must react: a lost sensor stream, the user lost, a drive lost, a drive's fault
SLICE = ("serial.unplug@3+1:target=mti", "kinect.unplug@3+1:target=kinect", "can.busoff@3+1:target=left",
         "drive.emcy@3:target=right,code=over_current")


def ci_slice() -> list[Cell]:
    return [Cell("walk", 0, f) for f in SLICE]
