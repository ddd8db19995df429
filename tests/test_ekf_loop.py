"""The EKF-in-the-loop measurement (hil.scenarios.ekf_loop): its figures on a fixed seed, and the command."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from conftest import lead_hil, project_env
from core import description
from hil.scenarios import ekf_loop

DESC = description.load()


@pytest.fixture(scope="module")
def run() -> tuple[ekf_loop.Recording, dict[str, ekf_loop.Figures]]:
    rec = ekf_loop.record(DESC, seed=1)
    return rec, {name: ekf_loop.figures(tr) for name, tr in ekf_loop.replay(DESC, rec).items()}


@pytest.mark.slow
def test_the_robots_turn_is_what_breaks_the_filters_without_the_bases_rate(
    run: tuple[ekf_loop.Recording, dict[str, ekf_loop.Figures]],
) -> None:
    rec, figs = run
    kinds = [s[1] for s in rec.samples]
    assert [kinds.count(k) for k in (ekf_loop.IMU, ekf_loop.ENCODERS, ekf_loop.ODOMETRY)] == [1100, 2750, 550]
    assert ekf_loop.odometry_error(rec)[1] < -75.0  # seed 1: the robot makes most of the 90 deg right arc
    fk, paper, discrete, odometry, gyro_linkage = (figs[v] for v in ekf_loop.VARIANTS)
    assert fk.jitter_mm < 1.0 and fk.turn_rms_mm < 10.0 and fk.turn_attitude_max_deg < 2.0  # MAE2 class
    # the base's turn read as the hand's: without the robot's own rate the attitude follows the turn
    assert paper.turn_attitude_rms_deg > 5 * odometry.turn_attitude_rms_deg
    assert discrete.turn_attitude_rms_deg > 4 * odometry.turn_attitude_rms_deg
    # with the closed-loop user (session 7): 28 and 115 mm against 11.6 mm
    assert discrete.turn_rms_mm > 2 * odometry.turn_rms_mm and paper.turn_rms_mm > 8 * odometry.turn_rms_mm
    assert paper.jitter_mm > 10 * discrete.jitter_mm  # the paper's x += A x dt on the rough floor
    # the base's rate as the gyro minus the linkage's: all three axes, no wheel slip
    assert gyro_linkage.turn_attitude_rms_deg < min(paper.turn_attitude_rms_deg / 10,
                                                     odometry.turn_attitude_rms_deg / 2)
    assert gyro_linkage.turn_attitude_max_deg < 3.0 and gyro_linkage.straight_attitude_deg < 3.0
    assert gyro_linkage.turn_rms_mm < min(paper.turn_rms_mm / 5, discrete.turn_rms_mm / 2)
    assert gyro_linkage.jitter_mm < paper.jitter_mm / 10


@pytest.mark.slow
def test_ekf_loop_command_prints_the_table_and_writes_the_figure(tmp_path: Path) -> None:
    res = subprocess.run(lead_hil("ekf-loop", "--out", str(tmp_path)), env=project_env(), capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    rows = {line[:28].strip(): line[28:].split() for line in res.stdout.splitlines()}
    assert all(len(rows[v]) == 7 for v in ekf_loop.VARIANTS)
    assert (tmp_path / "ekf_loop.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
