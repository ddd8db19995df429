"""The drivers' one error base (docs/core-app.md, "Readers")."""

from __future__ import annotations


class DeviceError(Exception):
    """A device refused its configuration, did not answer as its manual says, or its port failed. A
    reader reports it and tries again (or, while configuring, ends the start-up); anything else a
    driver raises is a programming error and ends the core through its last-resort handler."""
