"""paper-test-2 on the lockstep rig, the core as its own process in waypoints mode: the first leg, from
the start (1, 1.5) to (1, 4.5), judged from the recording by the world's truth."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from mcap.reader import make_reader

from conftest import lead_hil, project_env
from hil.recording import reader
from hil.scenarios import paper_test_2

FIRST_LEG = 20.0  # s of world time: the core cycles from ~3.6 s, the leg takes ~10 s at 0.3 m/s


def truth_track(mcap: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """/truth/robot: the world's robot pose (t, x, y)."""
    rows = []
    with open(mcap, "rb") as f:
        for _, _, message in make_reader(f).iter_messages(topics=["/truth/robot"]):
            pose = PoseInFrame()
            pose.ParseFromString(message.data)
            rows.append((message.log_time / 1e9, pose.pose.position.x, pose.pose.position.y))
    rows.sort()
    t, x, y = np.array(rows).T
    return t, x, y


@pytest.mark.slow
def test_paper_test_2_drives_its_first_leg_on_the_rig(tmp_path: Path) -> None:
    argv = lead_hil("run", "paper-test-2", "--duration", str(FIRST_LEG), "--out", str(tmp_path))
    done = subprocess.run(argv, capture_output=True, text=True, timeout=900, env=project_env())
    # one leg of the two laps: the run is sound, its verdict (the whole course) fails
    assert done.returncode == 0 or (done.returncode == 1 and "failed its verdict" in done.stderr), done.stderr
    mcap = tmp_path / "paper-test-2-seed0.mcap"
    rec = reader.read(mcap)
    assert rec.metadata["run"]["mode"] == "waypoints" and rec.metadata["run"]["laps"] == "2"
    t, x, y = truth_track(mcap)
    goal = paper_test_2.WAYPOINTS[1]
    assert float(np.min(np.hypot(x - goal[0], y - goal[1]))) <= 0.3  # (1, 4.5) reached, by truth

    nav = [c["navigation"] for c in rec.cycles]
    assert all(n["mode"] == "waypoints" for n in nav)
    assert any(n["waypoint"] == 2 for n in nav)  # the core counted (1, 4.5) and went on to (4, 4.5)
    errors = []
    for cycle, n in zip(rec.cycles, nav, strict=True):
        if n["estimate"] is not None:
            e, at = n["estimate"], cycle["t"]
            errors.append(math.hypot(e["x"] - np.interp(at, t, x), e["y"] - np.interp(at, t, y)))
    assert len(errors) > 0.9 * len(nav) and max(errors) < 0.1  # the localiser's pose against the truth
    holds = {c["controller"]["hold"] for c in rec.cycles}
    assert holds <= {"", "drives_not_enabled", "no_fix", "blocked"}, holds  # the user's reasons hold nothing
    assert nav[-1]["localiser"]["rejected"] == 0 and nav[-1]["localiser"]["relocated"] == 0
