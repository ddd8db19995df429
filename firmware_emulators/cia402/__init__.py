"""An emulated CiA 301/402 servo drive for one wheel (see drive.py); its EDS is lead_drive.eds."""

from firmware_emulators.cia402.drive import Cia402Drive, WheelTruth
from firmware_emulators.cia402.motor import MotorParams
from firmware_emulators.cia402.od import EDS_PATH

__all__ = ["EDS_PATH", "Cia402Drive", "MotorParams", "WheelTruth"]
