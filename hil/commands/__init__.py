"""Subcommands of lead-hil. A module here defines `register(subparsers)`, which adds its parser and
sets `func` (args -> exit code) as the parser's default."""
