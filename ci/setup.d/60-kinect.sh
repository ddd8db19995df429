#!/usr/bin/env bash
# Builds the emulated Kinect's OpenNI2 driver plugin into a private OpenNI2 folder, build/openni2/:
#   libOpenNI2.so -> Debian's library; OpenNI2/Drivers/ holds our driver and Debian's ONI file player.
# libOpenNI2 looks for drivers in <folder it was loaded from>/OpenNI2/Drivers/lib*.so.0 without resolving
# symlinks, so this folder is a complete OpenNI2 of its own; no system file is changed. Safe to rerun.
set -euo pipefail
cd "$(dirname "$0")/../.."
LIB=/usr/lib/x86_64-linux-gnu
[ -e "$LIB/libOpenNI2.so.0" ] || LIB=$(dirname "$(ldconfig -p | awk '/libOpenNI2.so.0 /{print $NF; exit}')")
OUT=build/openni2
mkdir -p "$OUT/OpenNI2/Drivers"
# a temporary of this build's own (its pid): two builds at once (xdist workers that find the plugin out of
# date, hil/openni2_folder.py) would otherwise write one file together, and one could move it half-written
TMP="$OUT/OpenNI2/Drivers/libEmuKinect.so.0.tmp.$$"
g++ -std=c++11 -O2 -Wall -Wextra -fPIC -shared -I/usr/include/openni2 \
    firmware_emulators/openni2_driver/emu_kinect.cpp -o "$TMP" -lpthread
mv -f "$TMP" "$OUT/OpenNI2/Drivers/libEmuKinect.so.0"
ln -sfn "$LIB/libOpenNI2.so.0" "$OUT/libOpenNI2.so"
ln -sfn "$LIB/libOpenNI2.so.0" "$OUT/libOpenNI2.so.0"
ln -sfn "$LIB/OpenNI2/Drivers/libOniFile.so.0" "$OUT/OpenNI2/Drivers/libOniFile.so.0"
echo "OpenNI2 with the emulated Kinect: $OUT"
