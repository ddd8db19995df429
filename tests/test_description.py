"""The robot description loads, round-trips joint angles, and rejects bad files naming file and key."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from core import description
from core.config import ConfigError


def test_default_description_matches_the_paper() -> None:
    d = description.load()
    assert len(d.linkage.joints) == 8
    assert [round(math.degrees(j.alpha)) for j in d.linkage.joints] == [0, 90, -90, 90, -90, 90, -90, 90]
    assert [j.a for j in d.linkage.joints] == [0.05, 0, 0.2, 0, 0.2, 0, 0.2, 0]
    assert round(math.degrees(d.linkage.imu.alpha)) == -90 and d.linkage.imu.a == 0.01
    assert d.outputs.trim_speed == pytest.approx(math.hypot(0.30, 0.27))  # eq. 18
    assert d.outputs.trim_turn == pytest.approx(math.pi / 2)
    assert d.outputs.theta_v_limit == pytest.approx(math.pi / 4)
    assert d.control.desired_distance == 0.8
    assert d.base.wheel_radius == pytest.approx(13 * 0.0254 / 2, abs=1e-4)
    assert d.base.gear_ratio == 10


@given(st.integers(0, 7), st.floats(-math.pi + 1e-9, math.pi))
def test_encoder_angle_round_trip(i: int, theta: float) -> None:
    joint = description.load().linkage.joints[i]
    raw = joint.raw_from_theta(theta)
    assert 0.0 <= raw < 2 * math.pi
    # equal as angles: at the +-pi seam the wrap may land on either side
    assert description.wrap_pi(joint.theta_from_raw(raw) - theta) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("direction = -1", "direction = 0", "linkage.joints[1].direction"),
        ("upper_arm = 0.30", "upper_arm = 'long'", "user.upper_arm"),
        ("wheel_radius = 0.1651", "wheel_radius = -0.1651", "base.wheel_radius"),
        ("[stargazer]", "[stargazer]\nheight = 3", "stargazer.height"),
        ("-0.173648178, -0.984807753]", "-0.273648178, -0.984807753]", "kinect.rotation"),
        ("handedness = \"right\"", "handedness = \"both\"", "user.handedness"),
    ],
)
def test_bad_descriptions_name_file_and_key(tmp_path: Path, old: str, new: str, key: str) -> None:
    text = description.DEFAULT_PATH.read_text()
    assert old in text
    bad = tmp_path / "robot.toml"
    bad.write_text(text.replace(old, new, 1))
    with pytest.raises(ConfigError) as err:
        description.load(bad)
    assert (err.value.file, err.value.key) == (str(bad), key)
