"""Configuration errors name the file and the dotted key."""

from __future__ import annotations

from pathlib import Path

import pytest

from core.config import ConfigError, Section, read_text


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "robot.toml"
    p.write_text(text)
    return p


def test_values_are_read_and_validated(tmp_path: Path) -> None:
    s = Section.load(write(tmp_path, "[wheel]\nradius = 0.165\nnodes = [1, 2]\nname = 'left'\n"))
    wheel = s.table("wheel")
    assert wheel.number("radius", min=0.0, max=1.0) == 0.165
    assert wheel.numbers("nodes", length=2, min=1, max=127) == [1.0, 2.0]
    assert wheel.text("name", choices=("left", "right")) == "left"
    assert wheel.integer("count", default=3, min=0, max=10) == 3
    wheel.finish()
    s.finish()


@pytest.mark.parametrize(
    ("text", "read", "key", "problem"),
    [
        ("[wheel]\n", lambda s: s.table("wheel").number("radius", min=0, max=1), "wheel.radius", "missing"),
        ("[wheel]\nradius = -1\n", lambda s: s.table("wheel").number("radius", min=0.0, max=1.0),
         "wheel.radius", "-1 is outside 0..1"),
        ("[wheel]\nradius = 'big'\n", lambda s: s.table("wheel").number("radius", min=0, max=1),
         "wheel.radius", "expected a number"),
        ("[wheel]\nradius = inf\n", lambda s: s.table("wheel").number("radius", min=0, max=1e300),
         "wheel.radius", "not a finite number"),
        ("[wheel]\nradius = nan\n", lambda s: s.table("wheel").number("radius", min=0, max=1),
         "wheel.radius", "not a finite number"),
        ("n = 9223372036854775807\n", lambda s: s.integer("n", min=1, max=50), "n", "outside 1..50"),
        ("n = 1e308\n", lambda s: s.number("n", min=0, max=1.0), "n", "outside 0..1"),
        ("x = [1, -inf, 2]\n", lambda s: s.numbers("x", min=-10, max=10), "x[1]", "not a finite number"),
        ("x = [1, 20]\n", lambda s: s.numbers("x", min=-10, max=10), "x[1]", "outside -10..10"),
        ("wheel = 3\n", lambda s: s.table("wheel"), "wheel", "expected a table"),
        ("[[joint]]\nzero = 1\n[[joint]]\nzero = true\n",
         lambda s: [j.number("zero", min=0, max=1) for j in s.tables("joint")], "joint[1].zero",
         "expected a number"),
        ("[wheel]\nradious = 1\n", lambda s: s.table("wheel").finish(), "wheel.radious", "unknown key"),
        ("x = [1, 2]\n", lambda s: s.numbers("x", length=3, min=0, max=9), "x", "expected 3 numbers"),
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


@pytest.mark.parametrize(("make", "problem"), [
    (lambda p: p.mkdir(), "a directory, not a file"),
    (lambda p: p.write_bytes(b"# caf\xe9 (Latin-1)\nx = 1\n"), "not UTF-8 text (byte 0xE9 on line 1)"),
    (lambda p: p.symlink_to("/dev/zero"), "not a regular file"),
])
def test_a_file_that_is_not_a_utf8_text_file_is_named(tmp_path: Path, make, problem: str) -> None:
    path = tmp_path / "robot.toml"
    make(path)
    with pytest.raises(ConfigError) as err:
        Section.load(path)
    assert (err.value.file, err.value.key, err.value.problem) == (str(path), "<file>", problem)


def test_a_file_read_for_a_key_names_the_key_and_the_file(tmp_path: Path) -> None:
    (tmp_path / "drive.eds").write_bytes(b"[FileInfo]\n\xff\n")
    with pytest.raises(ConfigError) as err:
        read_text(tmp_path / "drive.eds", "core.toml", "drives.eds")
    assert (err.value.file, err.value.key) == ("core.toml", "drives.eds")
    assert err.value.problem == f"{tmp_path / 'drive.eds'}: not UTF-8 text (byte 0xFF on line 2)"
