"""`python -m hil.coreside.orphan_guard PARENT MODULE ARGS...`: run MODULE as `python -m MODULE ARGS...`
would, in a process that gets SIGTERM when its parent dies.

The rig starts the core this way: a rig killed outright (SIGKILL) cannot stop its children, and the
core, whose ports merely go quiet, would run on for ever, orphaned. With the kernel's parent-death
signal (prctl PR_SET_PDEATHSIG) it gets the SIGTERM an operator would send and quick-stops. The module
itself runs unchanged (runpy, as `-m` does). Set here, in the child, because Popen's preexec_fn is not
safe in a parent that has threads.
"""

from __future__ import annotations

import ctypes
import os
import runpy
import signal
import sys

PR_SET_PDEATHSIG = 1  # linux/prctl.h


def main() -> None:
    parent, module, *args = sys.argv[1:]
    if ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_PDEATHSIG)")
    if os.getppid() != int(parent):  # it died before the signal was asked for
        sys.exit(f"hil.coreside.orphan_guard: the parent ({parent}) has ended; not starting {module}")
    sys.argv = [module, *args]
    runpy.run_module(module, run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()
