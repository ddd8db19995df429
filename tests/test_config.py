"""Configuration errors name the file and the dotted key."""

from __future__ import annotations

from pathlib import Path

import pytest

from core.config import ConfigError, Section


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "robot.toml"
    p.write_text(text)
    return p


def test_values_are_read_and_validated(tmp_path: Path) -> None:
    s = Section.load(write(tmp_path, "[wheel]\nradius = 0.165\nnodes = [1, 2]\nname = 'left'\n"))
    wheel = s.table("wheel")
    assert wheel.number("radius", min=0.0) == 0.165
    assert wheel.numbers("nodes", length=2) == [1.0, 2.0]
    assert wheel.text("name", choices=("left", "right")) == "left"
    assert wheel.integer("count", default=3) == 3
    wheel.finish()
    s.finish()


@pytest.mark.parametrize(
    ("text", "read", "key", "problem"),
    [
        ("[wheel]\n", lambda s: s.table("wheel").number("radius"), "wheel.radius", "missing"),
        ("[wheel]\nradius = -1\n", lambda s: s.table("wheel").number("radius", min=0.0),
         "wheel.radius", "below the minimum"),
        ("[wheel]\nradius = 'big'\n", lambda s: s.table("wheel").number("radius"), "wheel.radius",
         "expected a number"),
        ("wheel = 3\n", lambda s: s.table("wheel"), "wheel", "expected a table"),
        ("[[joint]]\nzero = 1\n[[joint]]\nzero = true\n",
         lambda s: [j.number("zero") for j in s.tables("joint")], "joint[1].zero", "expected a number"),
        ("[wheel]\nradious = 1\n", lambda s: s.table("wheel").finish(), "wheel.radious", "unknown key"),
        ("x = [1, 2]\n", lambda s: s.numbers("x", length=3), "x", "expected 3 numbers"),
    ],
)
def test_errors_name_file_and_key(tmp_path: Path, text: str, read, key: str, problem: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        read(Section.load(path))
    assert err.value.file == str(path)
    assert err.value.key == key
    assert problem in str(err.value)
    assert str(path) in str(err.value)


def test_unreadable_files_are_config_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no such file"):
        Section.load(tmp_path / "absent.toml")
    with pytest.raises(ConfigError, match="not valid TOML"):
        Section.load(write(tmp_path, "x = = 1\n"))
