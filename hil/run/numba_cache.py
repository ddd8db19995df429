"""Whether numba's on-disk cache holds a package's kernels yet: a fresh checkout's first run compiles
them (a minute or more on a loaded machine, with nothing to show), so a run can say that it is."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
# a kernel numba caches: njit(cache=True), or core.jit's jit / jit_nogil (which say cache=True)
_KERNEL = re.compile(r"^\s*@(?:numba\.)?(?:njit\(.*cache=True|jit\b|jit_nogil\b)", re.MULTILINE)


def uncached(package: str, root: Path = ROOT) -> list[Path]:
    """The modules of `package` (in this checkout) that define cached kernels but have no cache index
    (numba's __pycache__/MODULE.KERNEL-LINE.pyXY.nbi) at least as new as their source."""
    out = []
    for src in sorted((root / package).rglob("*.py")):
        if not _KERNEL.search(src.read_text(errors="replace")):
            continue
        newest = max((i.stat().st_mtime for i in (src.parent / "__pycache__").glob(f"{src.stem}.*.nbi")),
                     default=-1.0)
        if newest < src.stat().st_mtime:
            out.append(src)
    return out
