"""Device emulators that speak the exact wire protocols. Stepped state machines: the harness hands
them truth and time, they hand back bytes (or CAN frames). They never sleep, read a clock or open a
transport, and never import hil."""
