"""The rig's TOML writer for the core's configuration reads back as the same data (tomllib)."""

from __future__ import annotations

import tomllib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.core_config import to_toml

keys = st.text(st.sampled_from("abcdefghijklmnopqrstuvwxyz_0123456789"), min_size=1, max_size=8) | st.text(
    max_size=6)
scalars = (st.booleans() | st.integers(-2**63, 2**63 - 1) | st.text(max_size=20)
           | st.floats(allow_nan=False, allow_infinity=False))
values = scalars | st.lists(st.integers(-1000, 1000) | st.text(max_size=5), max_size=4)
tables = st.recursive(st.dictionaries(keys, values, max_size=5),
                      lambda inner: st.dictionaries(keys, values | inner, max_size=4), max_leaves=12)


@settings(max_examples=200, deadline=None)
@given(tables)
def test_to_toml_reads_back_as_the_same_data(data: dict) -> None:
    assert tomllib.loads(to_toml(data)) == data


@pytest.mark.parametrize("resolution", [None, "640x480"])
def test_the_core_accepts_the_configuration_the_rig_writes(tmp_path, resolution: str | None) -> None:
    """The rig writes the core's own schema: core.app_config loads it and sees the rig's ports, and the
    depth mode the rig file chose (devices.kinect.resolution; 320x240 by default)."""
    from core import app_config
    from hil import rigfile
    from hil.core_config import write_core_config
    from hil.rig import Rig
    from hil.scenarios.walk import SCENARIO

    path = rigfile.DEFAULT_PATH
    if resolution is not None:
        path = tmp_path / "rig.toml"
        path.write_text(rigfile.DEFAULT_PATH.read_text().replace('resolution = "320x240"',
                                                                 f'resolution = "{resolution}"'))
    spec = rigfile.load(path, duration=0.1)
    work = tmp_path / "work"
    work.mkdir()
    with Rig(spec, SCENARIO, work, tmp_path / "run.mcap") as rig:
        cfg = app_config.load(write_core_config(rig, tmp_path / "core.toml"))
        ports = rig.ports()
    assert cfg.imu is not None and cfg.imu.port == ports["mti"] and cfg.imu.model == "mti-1g"
    assert cfg.encoders.port == ports["encoders"]
    assert cfg.laser is not None and cfg.laser[0].port == ports["laser"]
    assert cfg.stargazer is not None and cfg.stargazer[0].port == ports["stargazer"]
    assert cfg.kinect is not None and cfg.kinect.source == "emu://kinect"
    assert f"{cfg.kinect.width}x{cfg.kinect.height}" == (resolution or "320x240")
    # lockstep: the rig decides when a reply comes
    assert cfg.drives.number("sdo_timeout", 0.0, min=0.0, max=60.0) >= 10.0
