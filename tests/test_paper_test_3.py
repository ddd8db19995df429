"""Scenario paper-test-3: the seeded user's lap plan, and (slow) the first leg on the rig with the core as
its own process: the truth topics the metrics read, and the robot leading the user up the first leg."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from conftest import lead_hil, project_env
from core import description
from hil import rigfile
from hil.scenarios import SCENARIOS, evaluations, paper_test_3
from pybullet_world.policy import GoalSeekingPolicy, UserObservation
from pybullet_world.traits import Traits


def test_it_is_registered_as_the_papers_third_test() -> None:
    s = SCENARIOS["paper-test-3"]
    assert s is paper_test_3.SCENARIO
    assert (s.mode, s.waypoints, s.laps) == ("lead", ((1, 1.5), (1, 4.5), (4, 4.5), (4, 1.5)), 2)
    assert s.duration is not None and s.duration >= 120 + 80 and s.evaluate is evaluations.paper_test_3


def test_the_seeded_user_goes_round_twice_faster_on_the_second_lap() -> None:
    for seed in (0, 7):
        policy = paper_test_3.policy(rigfile.load(seed=seed))
        assert isinstance(policy, GoalSeekingPolicy)
        corners = [tuple(g) for g in policy.goals]
        assert corners == [(1, 4.5), (4, 4.5), (4, 1.5), (1, 1.5)] * 2
        factor = Traits.draw(seed, description.load().user).pace_factor
        assert policy.paces == pytest.approx([factor * 0.18] * 4 + [factor * 0.27] * 4)
        # the lap plan fits the paper's limits on the straights with room for the turns (12 m a lap)
        assert 12.0 / policy.paces[0] < 0.8 * 120 and 12.0 / policy.paces[-1] < 0.8 * 80
    assert paper_test_3.policy(rigfile.load(seed=0)).paces != paper_test_3.policy(rigfile.load(seed=7)).paces


def test_the_user_steers_to_each_corner_in_turn() -> None:
    policy = paper_test_3.policy(rigfile.load(seed=0))
    assert isinstance(policy, GoalSeekingPolicy)

    def obs(x: float, y: float, heading: float) -> UserObservation:
        return UserObservation(0.0, np.array([x, y - 0.75]), heading, 0.0, np.array([x, y]), heading, 0.1)

    up = policy.command(obs(1.0, 2.0, math.pi / 2))
    assert abs(up.hand_left) < 1e-9 and up.hand_forward > 0  # straight on, pushing for pace
    turn = policy.command(obs(1.0, 4.0, math.pi / 2))  # within 0.6 m of (1, 4.5): next, (4, 4.5)
    assert policy.current == 1 and turn.hand_left < 0  # to the right
    assert turn.pace is not None and turn.pace < policy.paces[1] / 2  # slowing for the turn


def _messages(path: Path, topics: list[str]) -> dict[str, list[dict[str, object]]]:
    out: dict[str, list[dict[str, object]]] = {t: [] for t in topics}
    with path.open("rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=topics, log_time_order=True):
            out[channel.topic].append(json.loads(message.data))
    return out


@pytest.mark.slow
def test_the_robot_leads_the_user_up_the_first_leg(tmp_path: Path) -> None:
    argv = lead_hil("run", "paper-test-3", "--seed", "3", "--duration", "14", "--out", str(tmp_path))
    done = subprocess.run(argv, capture_output=True, text=True, timeout=900, env=project_env())
    # the first leg of the two laps: the run is sound, its verdict (the whole course) fails
    assert done.returncode == 0 or (done.returncode == 1 and "failed its verdict" in done.stderr), done.stderr
    got = _messages(tmp_path / "paper-test-3-seed3.mcap", ["/truth/scene", "/truth/user", "/truth/state"])
    (scene,) = got["/truth/scene"]
    assert scene["user"] == json.loads(json.dumps(Traits.draw(3, description.load().user).record()))
    assert scene["room"] == [5.0, 6.0] and len(scene["cylinders"]) == 4 and len(scene["landmarks"]) == 16
    assert scene["start"][:2] == [1.0, 1.5] and scene["robot_radius"] == pytest.approx(0.4)
    users, states = got["/truth/user"], got["/truth/state"]
    assert len(users) == len(states) > 50 * 14
    assert set(users[0]) == {"x", "y", "heading", "speed", "distance", "in_view", "grip", "torso"}
    robot = [s["robot"] for s in states]
    assert robot[-1]["y"] - robot[0]["y"] > 1.0  # up the first leg...
    assert max(abs(r["x"] - 1.0) for r in robot) < 0.15  # ...straight, towards (1, 4.5)
    assert all(u["grip"] for u in users)
    walked = users[-1]["y"] - users[0]["y"]
    assert walked == pytest.approx(robot[-1]["y"] - robot[0]["y"], abs=0.3)  # the user came along
    assert sum(u["in_view"] for u in users) > 0.9 * len(users)  # in the Kinect's view on a straight
    assert 0.65 < sum(u["distance"] for u in users) / len(users) < 0.95
