"""The pytest plugin (installed with the package: the `pytest11` entry point `hil`): a user's tests run
the rig's scenarios and assert on their verdicts (docs/pytest-plugin.md).

- `--hil-env FILE`: the rig file (default: all emulated, hil/data/rig.toml); `--hil-out DIR`: keep every
  run's files in DIR/TEST/ (default: only a failed test's, in its tmp_path).
- `--hil-shard I/N`: only every N-th collected test, from the I-th: a matrix spread over N machines.
- `hil_spec`: the rig file, read (hil.rigfile.RigSpec).
- `hil_run(scenario, seed=..., duration=..., realtime=..., core=...) -> RunResult`: one run
  (hil.run.scenario_run) recorded to the test's tmp_path. A failed test's report names its recordings
  and shows their verdicts; a passed test's are removed (unless --hil-out).
- `@pytest.mark.hil_real(DEVICE, ...)`: skipped unless the rig file has those devices `mode = "real"`.

Under pytest-xdist each worker is its own process: its runs' ports are ones the kernel picks (a rig file's
fixed TCP port becomes 0 there: any_port), and its folders, sockets and recordings are its own.

pytest loads the plugin in every session of the environment it is installed in, so the harness is
imported only when a test uses it (it takes seconds).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import signal
import sys
from collections.abc import Callable, Generator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    from hil.rig import Scenario
    from hil.rigfile import RigSpec
    from hil.run.scenario_run import RunResult

DEFAULT_ENV = Path(__file__).parents[1] / "data" / "rig.toml"  # hil.rigfile.DEFAULT_PATH, without its imports
SPEC = pytest.StashKey["RigSpec"]()
RUNS = pytest.StashKey[list["RunResult"]]()


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("hil", "lead-hil: scenario runs on the rig")
    group.addoption("--hil-env", metavar="FILE", default=None,
                    help="rig file (TOML; default: all emulated, hil/data/rig.toml)")
    group.addoption("--hil-out", metavar="DIR", default=None,
                    help="keep every run's recording in DIR/TEST/ (default: only a failed test's, in its "
                         "tmp_path)")
    group.addoption("--hil-shard", metavar="I/N", type=shard, default=None,
                    help="run only the I-th of N equal shares of the collected tests (1 <= I <= N): one "
                         "share per machine")


def shard(text: str) -> tuple[int, int]:
    """`I/N` -> (I, N), 1 <= I <= N."""
    try:
        i, n = (int(x) for x in text.split("/"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not I/N (e.g. 2/3)") from None
    if not 1 <= i <= n:
        raise argparse.ArgumentTypeError(f"{text}: I must be within 1..N")
    return i, n


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "hil_real(*devices): needs these devices real (mode = \"real\" in "
                                       "the rig file, --hil-env); skipped otherwise")
    if config.getoption("--hil-env") is not None:
        spec(config)  # a rig file asked for is checked at once


def spec(config: pytest.Config) -> RigSpec:
    """The rig file, read once a test needs it; an error in it is a usage error (one line)."""
    if SPEC not in config.stash:
        from core.config import ConfigError
        from hil import rigfile

        try:
            config.stash[SPEC] = rigfile.load(config.getoption("--hil-env") or DEFAULT_ENV,
                                              out=config.getoption("--hil-out") or ".")
        except ConfigError as exc:
            raise pytest.UsageError(f"--hil-env: {exc}") from None
    return config.stash[SPEC]


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if (share := config.getoption("--hil-shard")) is not None:
        # every N-th test of the collection, which is the same on every machine (and every xdist worker)
        i, n = share
        keep = [item for k, item in enumerate(items) if k % n == i - 1]
        config.hook.pytest_deselected(items=[item for k, item in enumerate(items) if k % n != i - 1])
        items[:] = keep
    for item in items:
        for mark in item.iter_markers("hil_real"):
            from hil.devices import DEVICES

            if unknown := [d for d in mark.args if d not in DEVICES]:
                raise pytest.UsageError(f"{item.nodeid}: hil_real names unknown devices {unknown} "
                                        f"(known: {', '.join(DEVICES)})")
            rig = spec(config)
            if emulated := [d for d in mark.args if rig.emulated(d)]:
                item.add_marker(pytest.mark.skip(reason=f"needs real {', '.join(emulated)} (emulated in "
                                                        f"{rig.file})"))


@pytest.fixture(scope="session")
def hil_spec(pytestconfig: pytest.Config) -> RigSpec:
    """The rig file (--hil-env), read."""
    return spec(pytestconfig)


@pytest.fixture
def hil_run(request: pytest.FixtureRequest, hil_spec: RigSpec,
            tmp_path: Path) -> Callable[..., RunResult]:
    """`hil_run(scenario, *, seed=None, duration=None, realtime=None, core=None, faults=())`: run a
    scenario (a name in hil.scenarios.SCENARIOS, or a Scenario) to `tmp_path/SCENARIO-seedN.mcap`; None
    takes the rig file's value (the duration: the scenario's, then the rig file's); `faults`: each
    KIND@START[+DURATION][:KEY=VALUE,...], as `lead-hil run --fault` takes them. A seed run again in one
    test is recorded to SCENARIO-seedN-2.mcap, -3, ..."""
    from hil.run import exit_codes
    from hil.run.output import claim
    from hil.run.scenario_run import load_spec, run_scenario
    from hil.scenarios import SCENARIOS

    runs = request.node.stash.setdefault(RUNS, [])

    def run(scenario: str | Scenario, *, seed: int | None = None, duration: float | None = None,
            realtime: bool | None = None, core: bool | None = None, faults: Sequence[str] = ()) -> RunResult:
        s = SCENARIOS[scenario] if isinstance(scenario, str) else scenario
        spec = load_spec(s, hil_spec.file, seed=seed, duration=duration, realtime=realtime, out=tmp_path,
                         core=core, faults=faults)
        if os.environ.get("PYTEST_XDIST_WORKER"):
            spec = any_port(spec)
        again = sum(r.scenario == s.name and r.seed == spec.seed for r in runs)  # one seed run twice
        mcap = tmp_path / f"{s.name}-seed{spec.seed}{f'-{again + 1}' if again else ''}.mcap"
        result = run_scenario(s, spec, claim(mcap, False), progress=sys.stdout)
        runs.append(result)
        if result.status in (exit_codes.interrupted(signal.SIGINT), exit_codes.interrupted(signal.SIGTERM)):
            signal.raise_signal(result.status - 128)  # the session's own, now the run has ended in order
        return result

    return run


def any_port(spec: RigSpec) -> RigSpec:
    """`spec` with each emulated device's fixed TCP port (the laser's `tcp_port`) made 0, any free one: two
    xdist workers cannot both listen on one port (the core is told the port the rig got)."""
    devices = {name: dataclasses.replace(d, options={**d.options, "tcp_port": 0})
               if d.emulated and d.options.get("tcp_port") else d for name, d in spec.devices.items()}
    return dataclasses.replace(spec, devices=devices)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item) -> Generator[None, pytest.TestReport, pytest.TestReport]:
    report = yield
    runs = item.stash.get(RUNS, [])
    if not runs or report.when == "teardown" or (report.when == "setup" and report.passed):
        return report  # the runs' files are dealt with once: after the test, or its failed set-up
    from hil.pytest_plugin.recordings import settle, told

    out = item.config.getoption("--hil-out")
    settle(runs, report.passed, None if out is None else Path(out) / re.sub(r"[^\w.-]+", "_", item.nodeid))
    if report.failed:
        report.sections.append(("hil runs", "\n\n".join(told(r) for r in runs)))
    runs.clear()
    return report
