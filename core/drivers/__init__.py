"""Production device drivers: written for the real devices, configured as their manuals say."""
