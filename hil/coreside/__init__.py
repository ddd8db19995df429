"""The core as the rig's child: its process (and the guard that ends it with the rig), the lockstep gate
and the wait for its cycles, the start-up rule, whether it is idle, its telemetry."""
