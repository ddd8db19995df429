"""PDOs (CiA 301): mapping and communication parameters read from the object dictionary.

RPDOs with transmission types 0-240 take effect at the next SYNC, 254/255 at once. TPDOs are sent every
n-th SYNC (1-240), at a SYNC after a change (0), or on change with inhibit time and event timer (254/255).
Types 252/253 (RTR-only) are not offered.
"""

from __future__ import annotations

from typing import cast

from core.protocols.canopen import SdoAbort
from firmware_emulators.cia402.od import AccessError, ObjectStore, Value

INVALID = 0x80000000


class Pdo:
    def __init__(self, store: ObjectStore, comm: int, mapping: int) -> None:
        self.store = store
        self.comm = comm
        self.mapping = mapping
        self.pending: bytes | None = None  # RPDO data waiting for SYNC
        self.last_sent: bytes | None = None
        self.last_sent_t = -1e9
        self.sync_count = 0
        # read every velocity-loop tick: straight from the store's dict (these objects are integers)
        self._ints = cast(dict[tuple[int, int], int], store.values)
        self._cob_key, self._type_key = (comm, 1), (comm, 2)
        self._inhibit_key, self._timer_key = (comm, 3), (comm, 5)
        store.validators[(comm, 1)] = self._check_cob_id
        store.validators[(mapping, 0)] = self._check_count
        for sub in range(1, 9):
            store.validators[(mapping, sub)] = self._check_entry

    @property
    def valid(self) -> bool:
        return not self._ints[self._cob_key] & INVALID

    @property
    def event_driven(self) -> bool:
        """Transmission type 254/255: sent on change or by its event timer (`on_tick`), not at SYNC."""
        return self.trans_type >= 254

    @property
    def cob_id(self) -> int:
        return self._ints[self._cob_key] & 0x7FF

    @property
    def trans_type(self) -> int:
        return self._ints[self._type_key]

    def entries(self) -> list[tuple[int, int, int]]:
        """(index, subindex, bits) of each mapped object."""
        out = []
        for sub in range(1, self.store[(self.mapping, 0)] + 1):
            e = self.store[(self.mapping, sub)]
            out.append((e >> 16, (e >> 8) & 0xFF, e & 0xFF))
        return out

    # --- validation of SDO writes (CiA 301's reconfiguration sequence) ---------------------------------
    def _check_cob_id(self, value: Value) -> SdoAbort | None:
        assert isinstance(value, int)
        if self.valid and not value & INVALID and (value & 0x7FF) != self.cob_id:
            return SdoAbort.VALUE_RANGE  # a valid PDO's COB-ID may not change
        return None

    def _check_count(self, value: Value) -> SdoAbort | None:
        assert isinstance(value, int)
        if self.valid:
            return SdoAbort.DEVICE_STATE
        if value > 8:
            return SdoAbort.VALUE_TOO_HIGH
        bits = 0
        for sub in range(1, value + 1):
            e = self.store[(self.mapping, sub)]
            try:
                bits += self.store.mappable_bits(e >> 16, (e >> 8) & 0xFF)
            except AccessError as exc:
                return exc.code
        return SdoAbort.PDO_TOO_LONG if bits > 64 else None

    def _check_entry(self, value: Value) -> SdoAbort | None:
        assert isinstance(value, int)
        if self.store[(self.mapping, 0)] != 0:
            return SdoAbort.DEVICE_STATE  # the number of entries must be 0 while the map is rewritten
        if value == 0:
            return None
        try:
            bits = self.store.mappable_bits(value >> 16, (value >> 8) & 0xFF)
        except AccessError as exc:
            return exc.code
        return None if bits == value & 0xFF else SdoAbort.LENGTH_MISMATCH

    # --- data ------------------------------------------------------------------------------------------
    def pack(self) -> bytes:
        return b"".join(self.store.read(i, s) for i, s, _ in self.entries())

    def unpack(self, data: bytes) -> None:
        """Write the mapped objects; a frame shorter than the mapping is ignored (CiA 301: length error)."""
        entries = self.entries()
        if len(data) < sum(b for *_, b in entries) // 8:
            return
        pos = 0
        for index, sub, bits in entries:
            n = bits // 8
            self.store.write(index, sub, data[pos:pos + n], from_pdo=True)
            pos += n

    # --- TPDO triggering -------------------------------------------------------------------------------
    def on_sync(self) -> bool:
        """Whether this TPDO goes out at this SYNC."""
        tt = self.trans_type
        if tt == 0:
            return self.pack() != self.last_sent
        if 1 <= tt <= 240:
            self.sync_count += 1
            if self.sync_count >= tt:
                self.sync_count = 0
                return True
        return False

    def on_tick(self, t: float) -> bool:
        """Whether an event-driven TPDO goes out now (change past the inhibit time, or its event timer)."""
        ints = self._ints
        if ints[self._type_key] < 254:
            return False
        inhibit = ints[self._inhibit_key] * 100e-6
        timer = ints[self._timer_key] / 1000.0
        if t - self.last_sent_t < inhibit:
            return False
        return self.pack() != self.last_sent or (timer > 0 and t - self.last_sent_t >= timer)

    def sent(self, t: float, data: bytes) -> None:
        self.last_sent, self.last_sent_t = data, t
