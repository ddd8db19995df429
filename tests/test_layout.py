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


# -- no import cycles among our modules (TYPE_CHECKING imports included: they are a cycle of the design)
def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(module: str, source: str, modules: set[str]) -> set[str]:
    """The modules of ours that `module` imports (`from pkg import name` is pkg.name if that is a module)."""
    package = module if module in PACKAGES else module.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(source)):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*up, base] if base else up)
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
        out |= {n for n in names if n in modules and n != module}
    return out


def import_graph(sources: dict[str, str]) -> dict[str, set[str]]:
    modules = set(sources)
    return {m: imports_of(m, s, modules) for m, s in sources.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while (w := stack.pop()) != v:
                on.discard(w)
                comp.append(w)
            on.discard(v)
            comp.append(v)
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


PACKAGES = {module_name(p) for pkg in OURS for p in (ROOT / pkg).rglob("__init__.py")}


def test_our_modules_import_each_other_without_cycles() -> None:
    sources = {module_name(p): p.read_text() for pkg in OURS for p in sorted((ROOT / pkg).rglob("*.py"))}
    assert cycles(import_graph(sources)) == []


def test_the_cycle_checker_finds_a_cycle_through_type_checking() -> None:
    sources = {
        "hil.rig": "from hil.startup import StartUp\n",
        "hil.startup": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from hil.rig import Rig\n",
        "hil.clock": "",
        "hil.devices": "from hil.devices import mti\nfrom . import base\n",
        "hil.devices.mti": "from hil.devices.base import Device\n",
        "hil.devices.base": "from hil import clock\n",
    }
    graph = import_graph(sources)
    assert graph["hil.devices"] == {"hil.devices.mti", "hil.devices.base"}
    assert graph["hil.devices.base"] == {"hil.clock"}
    assert cycles(graph) == [["hil.rig", "hil.startup"]]
