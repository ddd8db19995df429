"""One scenario run on the rig, as a library: what `lead-hil run` does (hil/commands/run.py is its command
line) and what the pytest plugin's `hil_run` does (hil/pytest_plugin.py), one path for both.

The rig with every device and (unless the rig file says not) the core as its own process, to an MCAP
file; once the recording is finished, the scenario's verdict computed from it. Every way out is an exit
status of hil.run.exit_codes, said in one line on stderr, and leaves a finished recording (or none, if
nothing was recorded) and no temporary folder. A verdict that fails makes the status FAILED."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from hil import rigfile
from hil.core_config import core_env, write_core_config
from hil.coreside.process import CoreProcess
from hil.coreside.startup import StartUpError
from hil.devices import start_streams
from hil.fault_kinds import KINDS as FAULT_KINDS
from hil.faults.fault import parse as parse_fault
from hil.peer_died import how_it_ended
from hil.rig import Rig, RunReport, Scenario
from hil.rigfile import RigSpec
from hil.run import exit_codes
from hil.run.folder import run_folder
from hil.run.interrupts import Interrupts
from hil.run.outcome import fail, guarded, start_failed
from hil.run.progress import Progress
from hil.verdict import Evaluation


@dataclass
class RunResult:
    scenario: str
    seed: int
    mcap: Path  # the recording (absent if the run recorded nothing: `problems` say why)
    status: int = exit_codes.FAILED  # hil.run.exit_codes
    report: RunReport | None = None  # None: the rig's loop did not end in order (a set-up or start-up
    # failure, a dead peer, a signal before the loop)
    evaluation: Evaluation | None = None  # None: the scenario has no verdict, or the run did not end in order
    core_log: Path | None = None  # the core's output (None: no core)
    core_config: Path | None = None  # the configuration the core was started with
    problems: list[str] = field(default_factory=list)  # the run's one-line errors, as stderr said them

    @property
    def passed(self) -> bool:
        return self.status == exit_codes.OK

    def __repr__(self) -> str:  # what an assertion on a result shows
        verdict = "no verdict" if self.evaluation is None else (
            "verdict passed" if self.evaluation.passed
            else "verdict failed: " + ", ".join(m.name for m in self.evaluation.failed))
        problems = "".join(f"; {p}" for p in self.problems)
        return (f"<RunResult {self.scenario} seed {self.seed}: exit status {self.status}, {verdict}, "
                f"{self.mcap}{problems}>")


def load_spec(scenario: Scenario, env: str | Path, *, seed: int | None = None,
              duration: float | None = None, realtime: bool | None = None, out: str | Path | None = None,
              core: bool | None = None, faults: Sequence[str] = ()) -> RigSpec:
    """The rig file `env` for a run of `scenario`, the given values overriding the file's; the duration:
    the one given, else the scenario's own, else the rig file's. `faults`: KIND@START[+DURATION][:...]
    each (hil.faults.fault), after the rig file's; a bad one raises ConfigError naming it."""
    return rigfile.load(env, seed=seed, duration=scenario.duration if duration is None else duration,
                        realtime=realtime, out=out, core=core,
                        faults=tuple(parse_fault(f, FAULT_KINDS) for f in faults))


def _say(line: str) -> None:
    print(line, flush=True)


def run_scenario(scenario: Scenario, spec: RigSpec, mcap: Path, *, streams: bool = False,
                 say: Callable[[str], None] = _say, progress: TextIO | None = None) -> RunResult:
    """Run `scenario` on the rig `spec` describes (its seed, duration, clock), recording to `mcap` (which
    `hil.run.output.claim` has let be written). `streams`: without a core, start the laser's, the
    StarGazer's and the Kinect's streams as their drivers would. `say`: where the run's lines go (ports,
    what was written); `progress`: where its progress is shown (hil.run.progress; None: nowhere)."""
    result = RunResult(scenario.name, spec.seed, mcap)
    run = _ScenarioRun(scenario, spec, result, streams, say, progress)
    result.status = guarded("run", mcap, run.body, run.problem)
    return result


@dataclass
class _ScenarioRun:
    scenario: Scenario
    spec: RigSpec
    result: RunResult
    streams: bool
    say: Callable[[str], None]
    progress: TextIO | None

    def problem(self, message: object) -> None:
        fail("run", message)
        self.result.problems.append(str(message))

    def body(self, interrupts: Interrupts) -> int:
        spec, mcap, result, say = self.spec, self.result.mcap, self.result, self.say
        progress = None if self.progress is None else Progress(self.progress)
        with run_folder("rig") as work, Rig(spec, self.scenario, Path(work), mcap) as rig:
            interrupts.arm(rig)
            result.core_config = write_core_config(rig, mcap.with_suffix(".core.toml"))
            for name, where in rig.ports().items():
                say(f"{name}: {where}")
            if spec.core:
                log = result.core_log = mcap.with_suffix(".core.log")
                env, toml = core_env(rig), result.core_config
                rig.attach_core(lambda: CoreProcess(toml, log, env))
                say(f"core: python -m core --config {toml} (output in {log})")
            hosts = start_streams(rig.ports()) if self.streams and not spec.core else None
            try:
                with contextlib.nullcontext() if progress is None else progress.follow(rig):
                    report = rig.run()
            except StartUpError as exc:
                self.problem(exc)
                self.problem(f"the recording up to here is {mcap}")
                return start_failed(rig)
            finally:
                interrupts.settle()
                if hosts is not None:
                    hosts.close()
        result.report = report  # the rig has closed: its recording is finished, its core stopped
        status = self._outcome(rig, report, interrupts.signum)
        if interrupts.signum is None and self.scenario.evaluate is not None:
            result.evaluation = self.scenario.evaluate(mcap)
            if not result.evaluation.passed:
                self.problem(f"{self.scenario.name} failed its verdict: "
                             + ", ".join(m.name for m in result.evaluation.failed))
                status = exit_codes.FAILED if status == exit_codes.OK else status
        return status

    def _outcome(self, rig: Rig, report: RunReport, signum: int | None) -> int:
        """What was written, and the run's status before its verdict."""
        spec, mcap, say = rig.spec, self.result.mcap, self.say
        say(f"wrote {mcap} ({mcap.stat().st_size} bytes, {report.duration:.2f} s of world time, "
            f"{'real time' if spec.realtime else 'lockstep'})")
        say(f"wrote {self.result.core_config} (the core's configuration for these ports)")
        say("device bytes: " + ", ".join(f"{k} {v}" for k, v in report.bytes_out.items()))
        if spec.realtime:
            say(f"real time: the loop fell at most {report.max_lateness * 1e3:.1f} ms behind the wall clock "
                f"(at {report.max_lateness_at:.2f} s)")
        if rig.startup is not None:
            r = rig.startup.report
            say(f"core start-up: {r.wall:.1f} s, cycling from T_0 = {r.first_cycle:.3f} s of world time")
        if rig.core_exit is not None:
            say(f"core: {how_it_ended(rig.core_exit)}")
        if signum is not None:
            self.problem(f"interrupted at {report.duration:.2f} s of world time; the recording is finished")
            return exit_codes.interrupted(signum)
        if report.core_timeouts:
            self.problem(f"the core did not answer {len(report.core_timeouts)} of {report.cycles_waited} "
                         "cycles in time")
            return exit_codes.FAILED
        if rig.core_exit not in (None, 0):
            self.problem(f"the core did not stop cleanly ({how_it_ended(rig.core_exit)}; its log: "
                         f"{self.result.core_log})")
            return exit_codes.FAILED
        return exit_codes.OK

