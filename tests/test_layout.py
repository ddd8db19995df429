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
            # `from hil import rigfile` imports the module hil.rigfile: the parts of hil below tell them apart
            top = node.module in OURS
            names += [f"{node.module}.{a.name}" for a in node.names] if top else [node.module]
    return names


def within(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def violations(package: str, source: str, allowed: dict[str, set[str]] | None = None) -> list[str]:
    """What `source` of `package` imports of ours that its row of `allowed` (default ALLOWED, our packages;
    HIL_ALLOWED bounds hil's parts among themselves only) does not let it."""
    bad = []
    rows, ours = (ALLOWED, OURS) if allowed is None else (allowed, ("hil",))
    for name in imported_modules(source):
        if name.split(".")[0] not in ours:
            continue
        if not any(within(name, a) for a in rows[package]):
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
        "hil.rig", "firmware_emulators.xbus"]
    assert violations("firmware_emulators", "from core.drivers import mti\n") == ["core.drivers"]
    assert violations("firmware_emulators", "from core.protocols.xbus import encode\n") == []
    assert violations("pybullet_world", "def f():\n    import hil.clock\n") == ["hil.clock"]
    assert violations("core", "import numpy\nfrom core.ekf import Ekf\n") == []


# -- the parts of hil (docs/architecture.md): hil.NAME.* is the part hil.NAME, bounded by its row below.
# LEAVES import nothing of hil and every part may use them. The rig, at hil's top, may import every part
# but hil.run, the one above it; the tree's ends (commands, emulate, scenarios) anything.
LEAVES = {"hil.arguments", "hil.child_env", "hil.clock", "hil.peer_died", "hil.profile", "hil.verdict"}
LOWER = {"hil.ports", "hil.canbus", "hil.delivery", "hil.recording"}  # nothing of the rig
ROWS = {
    "hil.delivery": set(),
    "hil.recording": set(),
    "hil.faults": {"hil.canbus"},  # the hub acts the bus's faults
    "hil.ports": {"hil.delivery"},
    "hil.canbus": {"hil.ports", "hil.recording"},
    "hil.devices": LOWER | {"hil.faults", "hil.truth_cache", "hil.stream_hosts", "hil.openni2_folder"},
    "hil.coreside": {"hil.canbus", "hil.recording", "hil.devices"},
    # above the rig: a run (hil.run.scenario_run: the rig, its core, its verdict), how it ends, told
    "hil.run": {"hil.recording", "hil.rig", "hil.rigfile", "hil.core_config", "hil.coreside", "hil.devices",
                "hil.faults", "hil.fault_kinds"},
    "hil.report": {"hil.recording", "hil.scenarios"},  # a recording drawn, its scenario's verdict
}
IMPORTED_ONLY_BY = {"hil.report": "hil.commands"}  # a part that only the commands (and itself) import
HIL_ALLOWED = {part: {part, *LEAVES, *may} for part, may in ROWS.items()} | {leaf: {leaf} for leaf in LEAVES}


def hil_part(module: str) -> str | None:
    """The row of HIL_ALLOWED that bounds `module` (None: unbounded)."""
    return next((p for p in HIL_ALLOWED if within(module, p)), None)


def test_the_parts_of_hil_import_only_what_their_row_allows() -> None:
    found = {}
    for path in sorted((ROOT / "hil").rglob("*.py")):
        if (part := hil_part(module_name(path))) and (bad := violations(part, path.read_text(), HIL_ALLOWED)):
            found[str(path.relative_to(ROOT))] = bad
    assert found == {}


def test_the_rig_at_the_top_of_hil_imports_nothing_of_the_part_above_it() -> None:
    found = {}
    for path in sorted((ROOT / "hil").glob("*.py")):
        if bad := [n for n in imported_modules(path.read_text()) if within(n, "hil.run")]:
            found[path.name] = bad
    assert found == {}


def test_every_row_is_a_package_or_a_leaf_module_of_hil() -> None:
    for part in HIL_ALLOWED:
        path = ROOT / part.replace(".", "/")
        assert (path / "__init__.py").is_file() or path.with_suffix(".py").is_file(), part


def test_the_parts_only_the_commands_use_are_imported_by_nothing_else() -> None:
    found = {}
    for package in OURS:
        for path in sorted((ROOT / package).rglob("*.py")):
            module = module_name(path)
            for part, user in IMPORTED_ONLY_BY.items():
                if within(module, part) or within(module, user):
                    continue
                if bad := [n for n in imported_modules(path.read_text()) if within(n, part)]:
                    found[str(path.relative_to(ROOT))] = bad
    assert found == {}


def test_the_part_checker_catches_forbidden_imports() -> None:
    assert hil_part("hil.ports.pty") == "hil.ports" and hil_part("hil.rig") is None
    assert hil_part("hil.clock") == "hil.clock" and hil_part("hil.commands.run") is None
    rig = "from hil.rig import Rig\nfrom hil import rigfile\n"
    assert violations("hil.ports", rig, HIL_ALLOWED) == ["hil.rig", "hil.rigfile"]
    assert violations("hil.run", rig + "from hil import replay\n", HIL_ALLOWED) == ["hil.replay"]
    assert violations("hil.delivery", "from hil.ports.port import Port\n", HIL_ALLOWED) == ["hil.ports.port"]
    assert violations("hil.recording", "def f():\n    import hil.canbus.hub\n", HIL_ALLOWED) == [
        "hil.canbus.hub"]
    assert violations("hil.clock", "from hil import profile\n", HIL_ALLOWED) == ["hil.profile"]
    fine = "from hil.ports.pty import Pty\nfrom hil import clock\nimport can\nfrom core.protocols import co\n"
    assert violations("hil.canbus", fine, HIL_ALLOWED) == []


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
    # importing a.b.c first runs a.b's __init__ (unless `module` is inside a.b, which is then already loading)
    inits = {p for n in out for p in _packages_of(n) if p in modules}
    return out | {p for p in inits if p != module and not module.startswith(p + ".")}


def _packages_of(module: str) -> list[str]:
    parts = module.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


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
        "hil.rig": "from hil.coreside.startup import StartUp\n",
        "hil.coreside.startup": (
            "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from hil.rig import Rig\n"),
        "hil.clock": "",
        "hil.devices": "from hil.devices import mti\nfrom . import base\n",
        "hil.devices.mti": "from hil.devices.base import Device\n",
        "hil.devices.base": "from hil import clock\n",
    }
    graph = import_graph(sources)
    assert graph["hil.devices"] == {"hil.devices.mti", "hil.devices.base"}
    assert graph["hil.devices.base"] == {"hil.clock"}
    assert cycles(graph) == [["hil.coreside.startup", "hil.rig"]]


def test_the_cycle_checker_counts_a_package_init_run_by_an_import_of_its_module() -> None:
    sources = {  # hil.rig -> hil.scenarios.verdict runs hil/scenarios/__init__, which imports hil.rig
        "hil.rig": "from hil.scenarios.verdict import Evaluation\n",
        "hil.scenarios": "from hil.rig import Scenario\nfrom hil.scenarios import walk\n",
        "hil.scenarios.verdict": "",
        "hil.scenarios.walk": "from hil.scenarios.verdict import Evaluation\nfrom hil.rig import Scenario\n",
    }
    graph = import_graph(sources)
    assert graph["hil.scenarios.walk"] == {"hil.scenarios.verdict", "hil.rig"}  # its own package: loading
    assert cycles(graph) == [["hil.rig", "hil.scenarios", "hil.scenarios.walk"]]
