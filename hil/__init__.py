"""The harness: rigs, the one clock, virtual ports, the CAN hub, faults, recording, scenarios, CLI."""
