"""Property: any TOML document of the core configuration's shape (or the robot description's), with
arbitrary values at some of its keys, either loads or raises ConfigError naming the file and a key —
never another exception — and what loads has only finite numbers, the drives' watchdogs on."""

from __future__ import annotations

import json
import math
import tempfile
import tomllib
from dataclasses import fields, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import ROOT
from core import app_config, description
from core.config import ConfigError
from core.drives import DifferentialDrives
from firmware_emulators.cia402 import EDS_PATH
from hil import rigfile
from hil.arguments import DURATIONS

DELETE = object()  # the key is removed
EXAMPLE = tomllib.loads((ROOT / "core" / "data" / "core.example.toml").read_text()
                        .replace("/opt/lead/lead_drive.eds", str(EDS_PATH)))
EXAMPLE["drives"]["can"] = {"interface": "virtual", "channel": "config-property"}  # in-process bus
ROBOT = tomllib.loads(description.DEFAULT_PATH.read_text())


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"


def toml(doc: dict[str, Any]) -> str:
    """One `key = value` line per top-level key (tables inline): tomllib reads back the same dict."""
    return "".join(f"{json.dumps(k)} = {toml_value(v)}\n" for k, v in doc.items())


def leaves(doc: Any, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    out = [path] if path else []
    for k, v in items:
        out += leaves(v, (*path, k))
    return out


def child(node: Any, key: Any) -> Any:
    if isinstance(node, dict) and isinstance(key, str):
        return node.get(key)
    if isinstance(node, list) and isinstance(key, int) and key < len(node):
        return node[key]
    return None


def mutated(doc: dict[str, Any], changes: list[tuple[tuple[Any, ...], Any]]) -> dict[str, Any]:
    doc = json.loads(json.dumps(doc))  # a deep copy (the documents hold JSON types only)
    for path, value in changes:
        parent: Any = doc
        for key in path[:-1]:
            parent = child(parent, key)
        last = path[-1]
        if isinstance(parent, dict) and isinstance(last, str):
            if value is DELETE:
                parent.pop(last, None)
            else:
                parent[last] = value
        elif child(parent, last) is not None and value is not DELETE:
            parent[last] = value
    return doc


text = st.text(st.characters(categories=("L", "N", "P", "S", "Zs")), max_size=12)
scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**63), 2**63 - 1),
    st.sampled_from([math.inf, -math.inf, math.nan, 0, -1, 1, 2**63 - 1, -(2**63), 1e308, -1e308, 5e-324]),
    st.booleans(),
    text,
)
values = st.one_of(scalars, st.lists(scalars, max_size=4), st.dictionaries(text, scalars, max_size=2),
                   st.just(DELETE))


def changes_of(doc: dict[str, Any], skip: tuple[str, ...] = ()) -> st.SearchStrategy[Any]:
    paths = [p for p in leaves(doc) if p[0] not in skip and p[:2] != ("drives", "can")]
    return st.lists(st.tuples(st.sampled_from(paths), values), min_size=1, max_size=4)


def numbers_in(obj: Any) -> list[float]:
    """Every number held by a loaded configuration (dataclasses, tuples, arrays, dicts)."""
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return []
    if isinstance(obj, int | float):
        return [float(obj)]
    if isinstance(obj, np.ndarray):
        return [float(x) for x in obj.ravel()]
    if is_dataclass(obj):
        return [x for f in fields(obj) for x in numbers_in(getattr(obj, f.name))]
    if isinstance(obj, dict):
        return [x for v in obj.values() for x in numbers_in(v)]
    if isinstance(obj, tuple | list):
        return [x for v in obj for x in numbers_in(v)]
    return []  # a Section (the drives' table: read below) or a path


def load_or_error(doc: dict[str, Any], load: Any) -> Any:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "config.toml"
        path.write_text(toml(doc))
        try:
            return load(path)
        except ConfigError as exc:
            assert exc.file and exc.key and exc.problem, exc
            assert exc.key == "<file>" or exc.file == str(path), exc  # the <file> of a file it names
            return None


def drives_of(config: app_config.CoreConfig) -> DifferentialDrives | None:
    try:
        return DifferentialDrives.from_config(config.drives, config.description)
    except ConfigError as exc:
        assert exc.file == config.file and exc.key.startswith("drives."), exc
        return None


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_any_core_configuration_loads_or_names_its_key(data: st.DataObject) -> None:
    doc = mutated(EXAMPLE, data.draw(changes_of(EXAMPLE)))
    config = load_or_error(doc, app_config.load)
    if config is None:
        return
    assert all(math.isfinite(x) for x in numbers_in(config))
    drives = drives_of(config)
    if drives is None:
        return
    try:  # the watchdogs cannot be switched off: a silent drive is noticed within a second
        assert 0.0 < drives.heartbeat_timeout <= 1.0
        assert drives.heartbeat_timeout > drives.heartbeat_ms / 1000.0
        assert 1 <= drives.feedback_cycles <= 50
    finally:
        drives.close()


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_any_robot_description_loads_or_names_its_key(data: st.DataObject) -> None:
    doc = mutated(ROBOT, data.draw(changes_of(ROBOT)))
    desc = load_or_error(doc, description.load)
    if desc is not None:
        assert all(math.isfinite(x) for x in numbers_in(desc))


RIG = tomllib.loads(rigfile.DEFAULT_PATH.read_text())


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_any_rig_file_loads_or_names_its_key(data: st.DataObject) -> None:
    # recorder.out is a directory the rig writes: tests/test_cli_arguments
    doc = mutated(RIG, data.draw(changes_of(RIG, skip=("recorder",))))
    spec = load_or_error(doc, rigfile.load)
    if spec is not None:
        assert all(math.isfinite(x) for x in numbers_in(spec))
        assert spec.duration <= DURATIONS[1] and spec.core_start_at <= 60.0  # every run ends
