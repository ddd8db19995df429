"""What `lead-hil run`, `replay` and `recover` exit with: one small table, the same for each command
(docs/rig.md), so a script or CI can tell a failed test from a broken rig from an interrupted one."""

from __future__ import annotations

import signal

OK = 0  # the run went through and passed
FAILED = 1  # it went through and did not pass: unanswered cycles, a replay's divergence, no start in time
USAGE = 2  # nothing was run: a bad argument or rig file, an output that exists, an unusable recording,
# a rig that could not be set up (a port taken)
PEER_DIED = 3  # a process the run waits on ended under it (the core, the recorder, a delivery worker), or
# the core lives but answers no cycle


def interrupted(signum: int) -> int:
    """Ended by a signal: 128 + its number, as a shell reports it (130 Ctrl-C, 143 SIGTERM)."""
    return 128 + signum


EPILOG = (f"exit status: {OK} passed, {FAILED} failed (unanswered cycles, a divergence, the core did not "
          f"start cycling in time or did not stop cleanly), {USAGE} usage, input or set-up error (a bad "
          "rig file, an existing output without --force, an unusable recording, a port taken), "
          f"{PEER_DIED} a process of the run died or stopped answering (the core, the recorder, a "
          f"delivery worker), {interrupted(signal.SIGINT)} / {interrupted(signal.SIGTERM)} interrupted "
          "by SIGINT / SIGTERM (the recording is still finished)")
