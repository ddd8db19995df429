"""python-can log reader/writer for .mcap, so `can.Logger`, `can.LogReader`, `python -m can.logger` and
`python -m can.player` read and write the harness's recordings. Registered through the
can.io.message_writer / can.io.message_reader entry points in pyproject.toml."""

from __future__ import annotations

import base64
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any, BinaryIO

import can
from can.io.generic import MessageReader, MessageWriter
from mcap.reader import make_reader

from hil.recording.reader import check
from hil.recording.writer import Recorder


class McapCanWriter(MessageWriter):
    """Writes each received frame at its own timestamp (the writer reads no clock)."""

    def __init__(self, file: str | Path | BinaryIO, **kwargs: Any) -> None:
        self.channel = str(kwargs.get("channel", "can0"))
        self._recorder = Recorder(file)

    def on_message_received(self, msg: can.Message) -> None:
        self._recorder.can(msg.timestamp, msg.arbitration_id, bytes(msg.data),
                           channel=str(msg.channel) if msg.channel is not None else self.channel,
                           is_extended_id=msg.is_extended_id, is_remote_frame=msg.is_remote_frame,
                           is_error_frame=msg.is_error_frame, dlc=msg.dlc)

    def stop(self) -> None:
        self._recorder.finish()


class McapCanReader(MessageReader):
    """Yields the CAN frames of every /can/<channel> topic in log-time order."""

    def __init__(self, file: str | Path | BinaryIO, **kwargs: Any) -> None:
        self._own = isinstance(file, str | Path)
        if isinstance(file, str | Path):
            check(file)  # a file cut short: say so and name `lead-hil recover`, not RecordLengthLimitExceeded
        self._file: BinaryIO = Path(file).open("rb") if isinstance(file, str | Path) else file  # noqa: SIM115

    def __iter__(self) -> Iterator[can.Message]:
        reader = make_reader(self._file)
        for _schema, channel, message in reader.iter_messages(log_time_order=True):
            if not channel.topic.startswith("/can/"):
                continue
            r = json.loads(message.data)
            yield can.Message(timestamp=message.log_time / 1e9, arbitration_id=r["arbitration_id"],
                              is_extended_id=r["is_extended_id"], is_remote_frame=r["is_remote_frame"],
                              is_error_frame=r["is_error_frame"], dlc=r["dlc"],
                              data=base64.b64decode(r["data"]), channel=r["channel"])

    def stop(self) -> None:
        if self._own:
            self._file.close()
