"""MCAP recording: the writer, the writer in a child process, the reader, python-can's `.mcap` logs."""
