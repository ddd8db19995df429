"""A cycle reads the drives' answers to the previous SYNC (DifferentialDrives.await_feedback): against
the emulated drives in another process, over the hub."""

from __future__ import annotations

import time

import pytest
from can_rig import hub_with_drives
from test_drives_client import open_drives

from hil.canbus.hub import Drop, bus_config

CYCLE = 0.02


@pytest.mark.slow
def test_each_cycle_reads_the_answer_to_the_sync_before_it() -> None:
    with hub_with_drives("1,2") as hub:
        drives = open_drives(bus_config(hub.port))
        drives.feedback_wait = 1.0  # as a lockstep rig writes: the emulator's process is loaded
        try:
            drives.start(0.0)
            t = 0.0
            for k in range(1, 31):  # no sleep between a SYNC and the next read: only the wait
                t += CYCLE
                drives.await_feedback()
                s = drives.status()
                assert (s.left.positions, s.right.positions) == (k - 1, k - 1) and s.fault is None
                time.sleep(CYCLE)  # core time runs with the wall's (the heartbeat check), before the SYNC
                drives.cycle(t, 0.3, 0.2)
            drives.await_feedback()  # the answer to the loop's last SYNC
            before = drives.status().left.positions
            # a drive whose TPDO2 is lost: the wait ends at its bound, the watchdog counts the rest
            hub.add_fault(Drop(), match=lambda _s, can_id, _d: can_id == 0x281, count=1)
            drives.feedback_wait = 0.05
            time.sleep(CYCLE)
            drives.cycle(t + CYCLE, 0.3, 0.2)
            drives.await_feedback()
            assert drives.status().left.positions == before and drives.status().right.positions == 31
            assert drives.status().ok
        finally:
            drives.close()
