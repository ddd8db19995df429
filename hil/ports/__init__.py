"""The device end of each transport: the one `Port` base and its pty, TCP and Unix-socket kinds."""
