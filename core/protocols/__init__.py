"""Pure wire codecs: bytes <-> typed frames. No I/O, no clock, no threads.

This is the only part of core/ that firmware emulators may import, so that the driver and the emulator
share one codec; golden byte vectors from the manuals keep that shared codec honest.
"""
