"""The one direction of dependency: hil -> world, emulators, core; core -> nothing else of ours."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OURS = ("core", "firmware_emulators", "pybullet_world", "hil")

# package -> what it may import of ours ("core.protocols" means that subpackage only)
ALLOWED = {
    "core": {"core"},
    "firmware_emulators": {"firmware_emulators", "core.protocols"},
    "pybullet_world": {"pybullet_world", "core.protocols"},
    "hil": set(OURS),
}


def imported_modules(source: str) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module)
    return names


def violations(package: str, source: str) -> list[str]:
    bad = []
    for name in imported_modules(source):
        if name.split(".")[0] not in OURS:
            continue
        if not any(name == a or name.startswith(a + ".") for a in ALLOWED[package]):
            bad.append(name)
    return bad


@pytest.mark.parametrize("package", OURS)
def test_package_imports_follow_the_dependency_direction(package: str) -> None:
    found = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        bad = violations(package, path.read_text())
        if bad:
            found[str(path.relative_to(ROOT))] = bad
    assert found == {}


def test_the_checker_catches_forbidden_imports() -> None:
    assert violations("core", "import hil.rig\nfrom firmware_emulators import xbus\n") == [
        "hil.rig", "firmware_emulators"]
    assert violations("firmware_emulators", "from core.drivers import mti\n") == ["core.drivers"]
    assert violations("firmware_emulators", "from core.protocols.xbus import encode\n") == []
    assert violations("pybullet_world", "def f():\n    import hil.clock\n") == ["hil.clock"]
    assert violations("core", "import numpy\nfrom core.ekf import Ekf\n") == []


# -- the device registry: a device is named in its own module (hil/devices/NAME.py) and nowhere else of hil
DEVICE_LITERAL = re.compile(r"""["'](mti|encoders|laser|stargazer|kinect|drives)["']""")


def device_literals(source: str) -> list[str]:
    return [m.group(0) for m in DEVICE_LITERAL.finditer(source)]


def test_no_file_of_hil_outside_the_registry_names_a_device() -> None:
    found = {}
    for path in sorted((ROOT / "hil").rglob("*.py")):
        rel = path.relative_to(ROOT)
        if rel.parts[:2] != ("hil", "devices") and (names := device_literals(path.read_text())):
            found[str(rel)] = names
    assert found == {}


def test_the_device_checker_catches_a_name() -> None:
    assert device_literals('if name == "laser":\n') == ['"laser"']
    assert device_literals("spec.devices['drives']\n") == ["'drives'"]
    assert device_literals('"/laser/scan", laser_scan, "lasers"\n') == []

