"""The pytest plugin (hil.pytest_plugin) as a user meets it: a user's test file run by pytest (pytester, in
its own process, this checkout on its path), with the rig's real runs (the core left out where only the
plugin's handling of a run is at stake: they take a few seconds then). Also: it is declared as the
package's pytest11 entry point, so that installing lead-hil installs it."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

import pytest

from conftest import ROOT, laser_port_taken
from hil import rigfile
from hil.ports.tcp import ListenError
from hil.pytest_plugin import DEFAULT_ENV, any_port
from hil.rig import Rig
from hil.scenarios import SCENARIOS

pytest_plugins = ["pytester"]

# the plugin by module, whether or not the package has been installed with its entry point ("hil")
PLUGIN = ("-p", "no:hil", "-p", "hil.pytest_plugin", "-p", "no:cacheprovider")

USER_TESTS = '''
import dataclasses, json
from pathlib import Path

import pytest
from mcap.reader import make_reader

from hil.scenarios import SCENARIOS
from hil.verdict import Evaluation, Metric


def truth_samples(mcap: Path) -> Evaluation:
    """A verdict from the recording: how many /truth/state records it holds, against a limit."""
    with mcap.open("rb") as f:
        n = sum(1 for _, ch, _ in make_reader(f).iter_messages() if ch.topic == "/truth/state")
    return Evaluation("judged", 0, [Metric("truth_samples", n, "", ">= 1000", n >= 1000)])


JUDGED = dataclasses.replace(SCENARIOS["walk"], name="judged", evaluate=truth_samples)


def test_passes(hil_run, hil_spec):
    run = hil_run("walk", seed=3, duration=0.5, core=False)
    assert run.passed and run.mcap.name == "walk-seed3.mcap" and run.mcap.stat().st_size > 10_000
    assert run.report.duration == pytest.approx(0.5) and hil_spec.emulated("mti")
    (Path(__file__).parent / "passed-recording.txt").write_text(str(run.mcap))


def test_fails_after_a_run(hil_run):
    run = hil_run("walk", seed=4, duration=0.5, core=False)
    assert run.mcap.name == "nothing"


def test_verdict(hil_run):
    run = hil_run(JUDGED, duration=0.5, core=False)
    (Path(__file__).parent / "verdict.txt").write_text(json.dumps(
        [run.status, run.evaluation.metrics[0].value, run.problems]))
    assert run.passed


@pytest.mark.hil_real("mti", "laser")
def test_real(hil_spec):
    assert not hil_spec.emulated("mti")
'''


@pytest.fixture
def user(pytester: pytest.Pytester, monkeypatch: pytest.MonkeyPatch) -> pytest.Pytester:
    monkeypatch.setenv("PYTHONPATH", str(ROOT))  # the subprocess runs this checkout's hil
    pytester.makepyfile(test_user=USER_TESTS)
    return pytester


def test_the_plugin_is_the_package_s_pytest11_entry_point() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["entry-points"]["pytest11"] == {"hil": "hil.pytest_plugin"}
    assert DEFAULT_ENV == rigfile.DEFAULT_PATH  # the plugin's default rig file, named without importing hil


@pytest.mark.slow
def test_a_user_s_tests_run_scenarios_and_keep_a_failed_test_s_recording(user: pytest.Pytester) -> None:
    base = user.path / "base"
    done = user.runpytest_subprocess(*PLUGIN, f"--basetemp={base}", "-rs", timeout=600)
    out = done.stdout.str()
    done.assert_outcomes(passed=1, failed=2, skipped=1)
    # passed: its recording removed after the test
    assert not Path((user.path / "passed-recording.txt").read_text()).exists()
    # failed: its recording kept and named in its report, with how the run went
    kept = base / "test_fails_after_a_run0" / "walk-seed4.mcap"
    assert kept.stat().st_size > 10_000
    assert "hil runs" in out and f"walk seed 4: exit status 0; recording {kept}" in out
    # the verdict: computed from the finished recording; a failed one is exit status 1 and its table
    status, samples, problems = json.loads((user.path / "verdict.txt").read_text())
    assert status == 1 and 0 < samples < 1000  # 0.5 s at the control rate (50 Hz)
    assert problems == ["judged failed its verdict: truth_samples"]
    assert "judged (seed 0): FAIL (1 of 1 judged)" in out and "truth_samples" in out and "FAIL" in out
    assert (base / "test_verdict0" / "judged-seed0.mcap").exists()
    # the marker: skipped, saying which devices the rig file has emulated
    assert "needs real mti, laser (emulated in" in out


KEPT_TESTS = '''
import pytest


def test_kept(hil_run):
    assert hil_run("walk", seed=5, duration=0.5, core=False).passed


@pytest.mark.hil_real("mti", "laser")
def test_real(hil_spec):
    assert not hil_spec.emulated("mti") and not hil_spec.emulated("laser")
'''


@pytest.mark.slow
def test_hil_out_keeps_every_run_and_real_devices_run_their_tests(pytester: pytest.Pytester,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PYTHONPATH", str(ROOT))
    pytester.makepyfile(test_kept=KEPT_TESTS)
    env = pytester.path / "rig.toml"  # the MTi and the laser real: left to the core (none here)
    env.write_text(rigfile.DEFAULT_PATH.read_text()
                   .replace('[devices.mti]\nmode = "emulated"\nmodel = "mti-1g"',
                            '[devices.mti]\nmode = "real"\nport = "/dev/ttyUSB0"')
                   .replace('[devices.laser]\nmode = "emulated"\ntransport = "usb"',
                            '[devices.laser]\nmode = "real"\nport = "/dev/ttyACM0"'))
    assert not rigfile.load(env).devices["laser"].emulated
    out_dir = pytester.path / "kept"
    done = pytester.runpytest_subprocess(*PLUGIN, f"--hil-env={env}", f"--hil-out={out_dir}", timeout=600)
    done.assert_outcomes(passed=2)
    kept = sorted(p.relative_to(out_dir).as_posix() for p in out_dir.rglob("*"))
    assert kept == ["test_kept.py_test_kept", "test_kept.py_test_kept/walk-seed5.core.toml",
                    "test_kept.py_test_kept/walk-seed5.mcap"], kept


def test_a_bad_rig_file_is_one_usage_error(user: pytest.Pytester) -> None:
    env = user.path / "bad.toml"
    env.write_text("[world]\nseed = -1\n")
    done = user.runpytest_subprocess(*PLUGIN, f"--hil-env={env}", timeout=120)
    assert done.ret == pytest.ExitCode.USAGE_ERROR
    assert "--hil-env:" in done.stderr.str() and "Traceback" not in done.stderr.str()


SHARDED = '''
import pytest


@pytest.mark.parametrize("seed", range(7))
def test_matrix(seed):
    pass
'''


def test_shards_split_the_matrix_into_disjoint_shares_that_cover_it(pytester: pytest.Pytester,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PYTHONPATH", str(ROOT))
    pytester.makepyfile(test_sharded=SHARDED)
    shares = []
    for i in (1, 2, 3):
        done = pytester.runpytest_subprocess(*PLUGIN, f"--hil-shard={i}/3", "-v", timeout=120)
        shares.append(set(re.findall(r"test_matrix\[(\d)\] PASSED", done.stdout.str())))
        assert f"{7 - len(shares[-1])} deselected" in done.stdout.str()
    assert [len(s) for s in shares] == [3, 2, 2]
    assert set.union(*shares) == {str(k) for k in range(7)} and sum(map(len, shares)) == 7
    bad = pytester.runpytest_subprocess(*PLUGIN, "--hil-shard=4/3", timeout=120)
    assert bad.ret == pytest.ExitCode.USAGE_ERROR and "I must be within 1..N" in bad.stderr.str()


def test_under_xdist_a_fixed_tcp_port_becomes_any_free_one(tmp_path: Path) -> None:
    with laser_port_taken(tmp_path) as (env, port):  # held as another worker's laser would hold it
        spec = rigfile.load(env, out=tmp_path, core=False)
        with pytest.raises(ListenError, match="Address already in use"):
            Rig(spec, SCENARIOS["walk"], tmp_path, tmp_path / "a.mcap")
        own = any_port(spec)
        assert own.devices["laser"].options == {**spec.devices["laser"].options, "tcp_port": 0}
        assert {n: d for n, d in own.devices.items() if n != "laser"} == {
            n: d for n, d in spec.devices.items() if n != "laser"}
        with Rig(own, SCENARIOS["walk"], tmp_path, tmp_path / "b.mcap") as rig:
            where = rig.ports()["laser"]
        assert where.startswith("socket://127.0.0.1:") and not where.endswith(f":{port}")
