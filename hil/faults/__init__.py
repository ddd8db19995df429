"""Faults as data: a kind, a target, a start, a duration and parameters (docs/safety.md).

A fault is declared in the rig file or on the command line, scheduled on the rig's clock, recorded on
/faults/schedule and acted out where it would happen in reality (the world, an emulator, a wire, the
bus), never inside the core. `kind` says what a fault kind is and reads its parameters, `fault` parses
and prints one fault, `schedule` orders them and says what starts and ends in a step of the clock."""
