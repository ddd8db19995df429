"""A page as a person sees it: Debian's headless Chromium (ci/setup.d/70-report.apt) loads it, a probe
script notes on each <img> whether it loaded and where it was laid out, and a screenshot shows what was
painted there."""

from __future__ import annotations

import json
import subprocess
from dataclasses import dataclass
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
from PIL import Image

CHROMIUM = Path("/usr/bin/chromium-headless-shell")
WIDTH = 1280
# After the load event (every image fetched and decoded, or failed): what the browser made of each.
PROBE = """<script>
window.addEventListener("load", () => {
  for (const img of document.images) {
    const r = img.getBoundingClientRect();
    img.setAttribute("data-probe", JSON.stringify({complete: img.complete, width: img.naturalWidth,
      height: img.naturalHeight, rect: [r.left + scrollX, r.top + scrollY, r.width, r.height]}));
  }
  document.body.setAttribute("data-height", document.documentElement.scrollHeight);
});
</script>"""


@dataclass(frozen=True)
class Shown:
    src: str
    complete: bool
    width: int  # natural size, px (0: not decoded)
    height: int
    rect: tuple[float, float, float, float]  # where it was laid out on the page: x, y, w, h (CSS px)


def _chromium(*args: str) -> str:
    done = subprocess.run([str(CHROMIUM), "--no-sandbox", "--disable-gpu", "--hide-scrollbars", *args],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


class _Images(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.images: list[Shown] = []
        self.height = 0

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag == "img":
            p = json.loads(a.get("data-probe") or "null") or {"complete": False, "width": 0, "height": 0,
                                                                "rect": [0, 0, 0, 0]}
            self.images.append(Shown(a.get("src") or "", p["complete"], p["width"], p["height"],
                                     tuple(p["rect"])))
        elif tag == "body":
            self.height = int(a.get("data-height") or 0)


def probe(page: Path) -> tuple[list[Shown], int]:
    """Each image of `page` as the browser loaded and laid it out, and the page's height (px)."""
    probed = page.with_name(f"probe-{page.name}")
    probed.write_text(page.read_text().replace("</body>", PROBE + "</body>"))
    try:
        dom = _chromium(f"--window-size={WIDTH},1000", "--virtual-time-budget=10000", "--dump-dom",
                        probed.as_uri())
    finally:
        probed.unlink()
    parser = _Images()
    parser.feed(dom)
    return parser.images, parser.height


def screenshot(page: Path, png: Path, height: int) -> np.ndarray:
    """The whole page (`height` px tall) as painted, RGB."""
    _chromium(f"--window-size={WIDTH},{height}", f"--screenshot={png}", page.as_uri())
    return np.asarray(Image.open(png).convert("RGB"))


def painted(shot: np.ndarray, rect: tuple[float, float, float, float]) -> float:
    """The share of the screenshot's pixels inside `rect` that are not the page's white."""
    x, y, w, h = (round(v) for v in rect)
    area = shot[y:y + h, x:x + w]
    return float((area < 245).any(axis=2).mean()) if area.size else 0.0
