"""How `lead-hil run` and `lead-hil replay` end: every way out turned into one line on stderr and an
exit status of hil.run.exit_codes, and a recording that holds nothing removed (hil.run.output)."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from hil.peer_died import PeerDied
from hil.recording.process import RecorderError
from hil.run import exit_codes
from hil.run.interrupts import Interrupted, Interrupts
from hil.run.output import drop_if_empty

if TYPE_CHECKING:
    from hil.rig import Rig


def fail(command: str, message: object) -> None:
    print(f"lead-hil {command}: {message}", file=sys.stderr, flush=True)


def start_failed(rig: Rig) -> int:
    """The status of a run whose core did not start cycling: it died, or it was too slow."""
    died = rig.core is not None and not rig.core.running()
    return exit_codes.PEER_DIED if died else exit_codes.FAILED


def guarded(command: str, mcap: Path, body: Callable[[Interrupts], int],
            say: Callable[[object], None] | None = None) -> int:
    """`body(interrupts)`'s status, with SIGINT/SIGTERM, a dead peer and a rig that could not be set up
    (OSError: a port taken, a folder not writable) said in one line each (by `say`; default `fail`)."""
    say = say or functools.partial(fail, command)
    code = exit_codes.FAILED
    try:
        with Interrupts() as interrupts:
            code = body(interrupts)
    except Interrupted as exc:  # where the rig stood (building, starting the core): it has been closed
        say(f"{exc} before the {command} could end in order; its recording is finished")
        code = exit_codes.interrupted(exc.signum)
    except (PeerDied, RecorderError) as exc:
        say(exc)
        code = exit_codes.PEER_DIED
    except OSError as exc:
        say(exc)
        code = exit_codes.USAGE
    finally:
        if code != exit_codes.OK:
            drop_if_empty(mcap)  # a run that recorded nothing leaves no file (its error said why)
    return code
