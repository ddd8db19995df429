"""SDO server (CiA 301): expedited and segmented upload/download over the ObjectStore, with abort codes.

Block transfer is not offered: its requests are answered with abort 0x05040001 (bad command).
"""

from __future__ import annotations

from dataclasses import dataclass

from core.protocols import canopen as co
from firmware_emulators.cia402.od import AccessError, ObjectStore, size_of

TRANSFER_TIMEOUT = 1.0  # s without a segment before the server gives up a transfer (abort 0x05040000)


@dataclass
class _Transfer:
    kind: str  # "upload" or "download"
    index: int
    subindex: int
    data: bytearray
    toggle: int
    size: int | None
    last_t: float


class SdoServer:
    def __init__(self, store: ObjectStore) -> None:
        self.store = store
        self._t: _Transfer | None = None
        self.aborts_sent = 0

    def _abort(self, index: int, subindex: int, code: int) -> bytes:
        self._t = None
        self.aborts_sent += 1
        return co.sdo_abort(index, subindex, code)

    @property
    def busy(self) -> bool:
        """A segmented transfer is under way (`poll` may time it out)."""
        return self._t is not None

    def poll(self, t: float) -> bytes | None:
        """A stalled segmented transfer is aborted with 'SDO protocol timed out'."""
        if self._t is not None and t - self._t.last_t > TRANSFER_TIMEOUT:
            tr = self._t
            return self._abort(tr.index, tr.subindex, co.SdoAbort.TIMEOUT)
        return None

    def handle(self, t: float, data: bytes) -> bytes | None:
        """One request frame -> the response frame (None for a client's abort)."""
        req = co.decode_sdo_request(data)
        if req.kind == "abort":
            self._t = None
            return None
        if req.kind == "unsupported":
            return self._abort(req.index, req.subindex, co.SdoAbort.BAD_COMMAND)
        try:
            if req.kind == "upload":
                value = self.store.read(req.index, req.subindex)
                if not 1 <= len(value) <= 4:
                    self._t = _Transfer("upload", req.index, req.subindex, bytearray(value), 0, None, t)
                else:
                    self._t = None
                return co.sdo_upload_response(req.index, req.subindex, value)
            if req.kind == "download":
                value = req.data
                if req.size is None:  # size not indicated: the object's own size
                    size = size_of(self.store.variable(req.index, req.subindex))
                    if size is not None:
                        value = value[:size]
                self._t = None
                self.store.write(req.index, req.subindex, value)
                return co.sdo_download_response(req.index, req.subindex)
            if req.kind == "download-start":
                self.store.variable(req.index, req.subindex)
                self._t = _Transfer("download", req.index, req.subindex, bytearray(), 0, req.size, t)
                return co.sdo_download_response(req.index, req.subindex)
            return self._segment(t, req)
        except AccessError as exc:
            return self._abort(req.index, req.subindex, exc.code)

    def _segment(self, t: float, req: co.SdoRequest) -> bytes:
        tr = self._t
        want = "upload" if req.kind == "upload-segment" else "download"
        if tr is None or tr.kind != want:
            return self._abort(0, 0, co.SdoAbort.BAD_COMMAND)
        if req.toggle != tr.toggle:
            return self._abort(tr.index, tr.subindex, co.SdoAbort.TOGGLE)
        tr.last_t = t
        if tr.kind == "upload":
            chunk = bytes(tr.data[:7])
            del tr.data[:7]
            last = not tr.data
            frame = co.sdo_upload_segment_response(tr.toggle, chunk, last)
            tr.toggle ^= 1
            if last:
                self._t = None
            return frame
        tr.data += req.data
        frame = co.sdo_download_segment_response(tr.toggle)
        tr.toggle ^= 1
        if req.last:
            self._t = None
            if tr.size is not None and tr.size != len(tr.data):
                return self._abort(tr.index, tr.subindex, co.SdoAbort.LENGTH_MISMATCH)
            try:
                self.store.write(tr.index, tr.subindex, bytes(tr.data))
            except AccessError as exc:
                return self._abort(tr.index, tr.subindex, exc.code)
        return frame
