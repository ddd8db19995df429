"""The scenarios `lead-hil run` knows, by name: one module each (hil/scenarios/NAME.py)."""

from __future__ import annotations

from hil.rig import Scenario
from hil.scenarios import paper_test_2, walk

SCENARIOS: dict[str, Scenario] = {s.name: s for s in (walk.SCENARIO, paper_test_2.SCENARIO)}
