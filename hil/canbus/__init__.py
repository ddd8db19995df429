"""The CAN bus of a run: the hub every CAN client joins, its wire, its socketcand and slcan faces, a real
bus joined as a listener. Named canbus to leave python-can's `can` alone."""
