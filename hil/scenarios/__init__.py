"""The scenarios `lead-hil run` knows, by name: one module each (hil/scenarios/NAME.py)."""

from __future__ import annotations

from hil.rig import Scenario
from hil.scenarios import paper_test_1, paper_test_2, paper_test_3, walk

SCENARIOS: dict[str, Scenario] = {s.name: s for s in (walk.SCENARIO, paper_test_1.SCENARIO,
                                                      paper_test_2.SCENARIO, paper_test_3.SCENARIO)}
