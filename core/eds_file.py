"""The drives' EDS read as configuration: a regular UTF-8 file that canopen parses, whose CAN bit rate,
where it names one, is one a CAN bus can run at. Checked once when the configuration is loaded, so a bad
EDS is a configuration error naming the key, not a failure when the drives are set up."""

from __future__ import annotations

import io

import canopen.objectdictionary as cod

from core.config import Section, read_text

CAN_BITRATES = (10_000, 1_000_000)  # bit/s: classic CAN's range (ISO 11898)


def checked_path(sec: Section, name: str) -> str:
    """The EDS path at key `name`, checked; a ConfigError names the file, the key and the EDS."""
    path = sec.text(name)
    text = read_text(path, sec.file, sec.key(name))
    source = io.StringIO(text)
    source.name = path  # canopen picks the parser by the name's suffix
    try:
        od = cod.import_od(source, 1)
    except Exception as exc:  # canopen raises whatever its parsers do (configparser, ValueError, KeyError)
        raise sec.error(name, f"{path}: not an EDS canopen can read: {type(exc).__name__}: {exc}") from None
    low, high = CAN_BITRATES
    if od.bitrate is not None and not low <= od.bitrate <= high:
        raise sec.error(name, f"{path}: [DeviceComissioning] Baudrate: {od.bitrate // 1000} kbit/s is "
                              f"outside CAN's {low // 1000}..{high // 1000}")
    return path
