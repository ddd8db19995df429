"""canopen's BaseNode402 as an independent master against the emulated drive, in another process,
through the hub: NMT, SDO (expedited, segmented, aborts), PDOs both ways, PV and CSV, quick stop, faults."""

from __future__ import annotations

import struct
import time
from collections.abc import Iterator

import can
import canopen
import pytest
from can_rig import hub_with_drives
from canopen.sdo.exceptions import SdoAbortedError, SdoCommunicationError

from firmware_emulators.cia402 import EDS_PATH
from hil.canbus.hub import bus_config

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def node() -> Iterator[canopen.BaseNode402]:
    with hub_with_drives("1") as hub:
        network = canopen.Network(can.Bus(**bus_config(hub.port)))
        network.connect()
        n = canopen.BaseNode402(1, str(EDS_PATH))
        network.add_node(n)
        try:
            yield n
        finally:
            network.sync.stop()
            network.disconnect()


def wait_until(check: object, timeout: float = 2.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if check():  # type: ignore[operator]
            return True
        time.sleep(0.01)
    return False


def test_nmt_and_heartbeat(node: canopen.BaseNode402) -> None:
    node.nmt.state = "RESET COMMUNICATION"
    node.nmt.wait_for_bootup(2)
    node.sdo[0x1017].raw = 20
    assert node.nmt.wait_for_heartbeat(1) == "PRE-OPERATIONAL"
    node.nmt.state = "STOPPED"
    assert wait_until(lambda: node.nmt.wait_for_heartbeat(1) == "STOPPED")
    with pytest.raises(SdoCommunicationError):
        node.sdo[0x1000].raw  # noqa: B018  (no SDO in STOPPED)
    node.nmt.state = "PRE-OPERATIONAL"
    assert wait_until(lambda: node.nmt.wait_for_heartbeat(1) == "PRE-OPERATIONAL")


def test_sdo_reads_writes_aborts_and_segments(node: canopen.BaseNode402) -> None:
    assert node.sdo[0x1000].raw == 0x00020192
    assert node.sdo[0x1018][2].raw == 0x402
    assert node.sdo[0x1008].raw == "lead-hil CiA 402 wheel drive"  # segmented upload
    node.sdo.download(0x6083, 0, struct.pack("<I", 7_654_321), force_segment=True)  # segmented download
    assert node.sdo[0x6083].raw == 7_654_321
    node.sdo[0x6084].raw = 1_234_567
    assert node.sdo[0x6084].raw == 1_234_567
    for call, code in [
        (lambda: node.sdo.upload(0x1234, 0), 0x06020000),
        (lambda: node.sdo.download(0x1000, 0, bytes(4)), 0x06010002),
        (lambda: node.sdo.download(0x6060, 0, b"\x05"), 0x06090030),
        (lambda: node.sdo.upload(0x1018, 7), 0x06090011),
    ]:
        with pytest.raises(SdoAbortedError) as err:
            call()
        assert err.value.code == code


def test_pdos_pv_csv_quick_stop_fault_and_reset(node: canopen.BaseNode402) -> None:
    network = node.network
    node.tpdo.read()
    node.rpdo.read()
    node.tpdo[1].trans_type = 1  # statusword + velocity on every SYNC
    node.tpdo[1].save()
    node.tpdo[2].enabled = False
    node.tpdo[2].save()
    node.sdo[0x605A].raw = 6  # quick stop, then stay in QUICK STOP ACTIVE
    node.nmt.state = "OPERATIONAL"
    network.sync.start(0.01)
    node.setup_402_state_machine(read_pdos=False)
    assert node.tpdo[1].wait_for_reception(1) is not None

    node.op_mode = "PROFILED VELOCITY"
    assert node.sdo[0x6061].raw == 3
    node.state = "OPERATION ENABLED"
    assert node.state == "OPERATION ENABLED"
    rpdo = node.rpdo[1]  # controlword + target velocity, event-driven (applied at once)
    rpdo["Target velocity"].raw = 800_000
    rpdo.transmit()
    assert wait_until(lambda: abs(node.tpdo[1]["Velocity actual value"].raw - 800_000) < 8_000)

    node.op_mode = "CYCLIC SYNCHRONOUS VELOCITY"
    assert node.sdo[0x6061].raw == 9
    rpdo["Target velocity"].raw = -300_000
    rpdo.transmit()
    assert wait_until(lambda: abs(node.tpdo[1]["Velocity actual value"].raw + 300_000) < 3_000)

    node.state = "QUICK STOP ACTIVE"
    assert wait_until(lambda: node.tpdo[1]["Velocity actual value"].raw == 0)
    assert node.state == "QUICK STOP ACTIVE"
    node.state = "OPERATION ENABLED"  # transition 16 (option 6)
    assert node.state == "OPERATION ENABLED"

    node.emcy.reset()
    node.sdo[0x2001].raw = 1000  # a following-error window of 1000 increments/s for 2 ms
    node.sdo[0x2002].raw = 2
    rpdo["Target velocity"].raw = 20_000_000
    rpdo.transmit()
    wait_until(lambda: node.emcy.log)
    assert [e.code for e in node.emcy.log] == [0x8611], (node.emcy.log, node.sdo[0x6041].raw)
    assert node.emcy.log[0].register & 0x01  # generic error
    assert wait_until(lambda: node.state == "FAULT")
    assert node.sdo[0x603F].raw == 0x8611
    rpdo["Target velocity"].raw = 0
    node.sdo[0x2001].raw = 2_000_000
    node.reset_from_fault()
    assert node.state == "OPERATION ENABLED"
    assert node.sdo[0x603F].raw == 0
    node.state = "SWITCH ON DISABLED"
    network.sync.stop()
