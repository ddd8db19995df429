"""What a run tells its user: the exit status, interrupts as an orderly end, every way out as one line,
the run's temporary folder, the recording's name."""
