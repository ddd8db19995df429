"""`lead-hil report RUN.mcap` as a person sees it: the page opened in Debian's headless Chromium, every
figure loaded (a decoded PNG) and painted where the page lays it out (the screenshot's pixels there);
for a real run of the rig with the core, for a run killed outright (cut short: reported up to its cut),
and for a recording with the topics other parts add (tests/contract_recording.py). Bad input: one line,
exit status 2."""

from __future__ import annotations

import os
import random
import re
import signal
import subprocess
import time
from pathlib import Path

import browser
import contract_recording
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import lead_hil, project_env
from hil.recording import reader
from hil.recording.writer import Recorder
from hil.report import run_data
from hil.report.build import write
from hil.rig import Scenario
from hil.run import exit_codes
from hil.scenarios import SCENARIOS, series
from hil.verdict import Evaluation, Metric

FIGURES = ("track", "outputs", "distance")


def _cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(lead_hil(*args), capture_output=True, text=True, timeout=timeout, env=project_env())


def _stderr(done: subprocess.CompletedProcess[str]) -> list[str]:
    return [ln for ln in done.stderr.splitlines() if not ln.startswith("pybullet build time")]


def _report(recording: Path, *out: str) -> str:
    done = _cli("report", str(recording), *out)
    assert done.returncode == exit_codes.OK and "Traceback" not in done.stderr, done.stderr
    return done.stdout


def _figures(page: Path) -> dict[str, str]:
    """Each figure's part of the page, by its id."""
    html = page.read_text()
    return {m.group(1): m.group(2) for m in re.finditer(r"<figure id=(\w+)>(.*?)</figure>", html, re.S)}


def _cycles(recording: Path) -> int:
    """The core's cycles the recording holds (the page shows walk's verdict, not the plain figures)."""
    return len(series.read(recording).cycles)


def _page_cycles(page: Path) -> int:
    """The cycles the page's plain figures count (a recording whose scenario has no verdict)."""
    m = re.search(r"<td>cycles</td><td class=num>(\d+)</td>", page.read_text())
    assert m is not None
    return int(m.group(1))


def _every_figure_rendered(page: Path, shot: Path) -> None:
    """In a real browser: each <img> decoded with a nonzero size, and drawn where the page lays it out."""
    shown, height = browser.probe(page)
    assert sorted(s.src for s in shown) == sorted(f"{name}.png" for name in FIGURES)
    pixels = browser.screenshot(page, shot, height)
    for s in shown:
        assert s.complete and s.width > 100 and s.height > 100, s
        assert s.rect[2] > 100 and s.rect[3] > 100, s  # laid out, not collapsed
        assert browser.painted(pixels, s.rect) > 0.02, s  # axes, lines, text: not a blank box
    print(f"screenshot: {shot}")


# -- a real run of the rig with the core -----------------------------------------------------------------
@pytest.fixture(scope="module")
def walk(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("walk")
    done = _cli("run", "walk", "--duration", "6", "--out", str(out), timeout=600)
    assert done.returncode == exit_codes.OK, done.stderr[-3000:]
    return out / "walk-seed0.mcap"


@pytest.mark.slow
def test_a_run_s_report_shows_every_figure_in_a_browser(walk: Path) -> None:
    page = walk.with_name("walk-seed0.report") / "index.html"  # the default: beside the recording
    assert _report(walk).strip() == f"report: {page}"
    figures = _figures(page)
    assert list(figures) == list(FIGURES)
    assert all(f'<img src="{name}.png"' in figures[name] for name in FIGURES)
    assert "cut-short" not in page.read_text()
    assert _cycles(walk) >= 250  # 6 s at 50 Hz, less the core's start
    assert "Verdict of walk (seed 0)" in page.read_text()  # its verdict's table
    _every_figure_rendered(page, walk.with_name("walk-report.png"))


@pytest.mark.slow
def test_a_run_killed_outright_is_reported_up_to_its_cut(tmp_path: Path) -> None:
    run = subprocess.Popen(lead_hil("run", "walk", "--duration", "120", "--out", str(tmp_path)),
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=project_env(),
                           start_new_session=True)  # its own process group: the rig, recorder, core
    assert run.stdout is not None
    try:
        for line in run.stdout:
            if "core: cycling" in line:
                break
        time.sleep(6.0)  # some chunks of cycles written
    finally:
        os.killpg(run.pid, signal.SIGKILL)
        run.wait()
    recording = tmp_path / "walk-seed0.mcap"
    with pytest.raises(reader.CutShort):
        reader.check(recording)
    done = _cli("report", str(recording), "--out", str(tmp_path / "page"))
    assert done.returncode == exit_codes.OK, done.stderr
    assert _stderr(done) == [f"{recording} was cut short: reported up to its cut"]
    page = tmp_path / "page" / "index.html"
    assert "<p class=cut id=cut-short><b>This recording was cut short</b>" in page.read_text()
    assert _cycles(recording) > 0
    _every_figure_rendered(page, tmp_path / "cut-short.png")


# -- the topics other parts add, and what a page says without them ------------------------------------
def test_a_recording_with_every_topic_draws_every_figure_whole(tmp_path: Path) -> None:
    cycles = contract_recording.write(tmp_path / "full.mcap")
    _report(tmp_path / "full.mcap", "--out", str(tmp_path / "page"))
    page = tmp_path / "page" / "index.html"
    for name, part in _figures(page).items():
        assert f'<img src="{name}.png"' in part and "class=absent" not in part, (name, part)
    html = page.read_text()
    assert _page_cycles(page) == cycles
    assert "<td>gated_bent_waist</td><td class=num>5.556 %</td>" in html  # 50 of 900 cycles
    assert "<td>gated_no_skeleton</td><td class=num>2.778 %</td>" in html  # 25 of 900
    assert "<td>distance_mean</td><td class=num>0.8" in html
    assert "<td>user</td><td>handedness left, height 1.72</td>" in html  # the seed's user (/truth/scene)
    _every_figure_rendered(page, tmp_path / "full.png")


def test_a_cut_recording_is_read_up_to_its_cut(tmp_path: Path) -> None:
    whole = tmp_path / "whole.mcap"
    cycles = contract_recording.write(whole, chunk_size=16 << 10)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole.read_bytes()[: whole.stat().st_size * 2 // 3])  # as a killed writer leaves it
    _report(cut)
    page = tmp_path / "cut.report" / "index.html"
    assert "id=cut-short" in page.read_text()
    assert 0 < _page_cycles(page) < cycles
    assert all(f'<img src="{name}.png"' in part for name, part in _figures(page).items())


def test_figures_without_data_say_so(tmp_path: Path) -> None:
    with Recorder(tmp_path / "bare.mcap") as rec:
        rec.metadata("run", {"scenario": "walk", "seed": "0"})
    _report(tmp_path / "bare.mcap")
    figures = _figures(tmp_path / "bare.report" / "index.html")
    assert list(figures) == list(FIGURES)
    for part in figures.values():
        assert "<img" not in part and "Not drawn: the recording holds nothing for it." in part
    assert "no cycles of the core (/core/cycle) in this recording" in figures["outputs"]
    assert "no scene (/truth/scene)" in figures["track"]
    assert "no user truth (/truth/user)" in figures["distance"]


def test_a_missing_file_or_one_not_mcap_is_one_line_exit_2(tmp_path: Path) -> None:
    missing = tmp_path / "nothing.mcap"
    done = _cli("report", str(missing))
    assert done.returncode == exit_codes.USAGE
    assert _stderr(done) == [f"lead-hil report: [Errno 2] No such file or directory: '{missing}'"]
    csv = tmp_path / "paper_test1.csv"
    csv.write_text("t,o_s,o_t\n0.0,0.1,0.2\n")
    done = _cli("report", str(csv))
    assert done.returncode == exit_codes.USAGE
    assert _stderr(done) == [f"lead-hil report: {csv}: not an MCAP recording (it does not begin with "
                             "MCAP's magic bytes)"]
    assert not (tmp_path / "paper_test1.report").exists()


def test_a_scenario_s_verdict_is_the_table(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def evaluate(mcap: Path) -> Evaluation:  # a scenario's own metrics, from the recording it is given
        cycles = len(reader.read(mcap).cycles)
        return Evaluation("judged", 3, [
            Metric("cycles", float(cycles), "", ">= 1000", cycles >= 1000, "too few"),
            Metric("laps", 1.0, "", "== 1", True)])

    walk = SCENARIOS["walk"]
    monkeypatch.setitem(SCENARIOS, "judged", Scenario("judged", walk.policy, walk.drive_command,
                                                      evaluate=evaluate))
    contract_recording.write(tmp_path / "judged.mcap", scenario="judged")
    page, _ = write(tmp_path / "judged.mcap", tmp_path / "page")
    html = page.read_text()
    assert "<h2 class=fail>Verdict of judged (seed 3): FAIL (cycles)</h2>" in html
    assert ("<tr><td>cycles</td><td class=num>900</td><td>&gt;= 1000</td><td class=fail>FAIL</td>"
            "<td>too few</td></tr>") in html
    assert "<td>laps</td><td class=num>1</td><td>== 1</td><td class=pass>pass</td>" in html


def test_a_recording_damaged_inside_is_one_line_exit_2(tmp_path: Path) -> None:
    # before: zstandard's ZstdError traceback from a chunk whose bytes were overwritten
    good = tmp_path / "good.mcap"
    contract_recording.write(good, chunk_size=16 << 10)
    data = bytearray(good.read_bytes())
    middle = len(data) // 2
    data[middle:middle + 3000] = random.Random(1).randbytes(3000)
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    done = _cli("report", str(damaged))
    assert done.returncode == exit_codes.USAGE
    said = _stderr(done)
    assert len(said) == 1 and said[0].startswith(f"lead-hil report: {damaged}: damaged ("), done.stderr


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("small") / "small.mcap"
    contract_recording.write(path, chunk_size=4 << 10, seconds=3.0)
    return path


@settings(max_examples=300, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(at=st.floats(0.0, 1.0), junk=st.binary(min_size=1, max_size=64), cut=st.booleans())
def test_damaged_bytes_give_the_data_before_them_or_a_recording_error(tmp_path: Path, small: Path, at: float,
                                                                      junk: bytes, cut: bool) -> None:
    whole = small.read_bytes()
    i = int(at * (len(whole) - 1))
    damaged = whole[:i] + junk + (b"" if cut else whole[i + len(junk):])
    path = tmp_path / "damaged.mcap"
    path.write_bytes(damaged)
    try:
        data = run_data.load(path)
    except reader.RecordingError as exc:
        assert str(exc).startswith(("not an MCAP recording", "damaged (")), exc
    else:
        assert len(data.cycles) <= 150 and data.cut_short == (damaged[-8:] != whole[-8:])
