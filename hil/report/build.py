"""A recording made into its report: DIR/index.html and a PNG per figure (docs/report.md)."""

from __future__ import annotations

from pathlib import Path

from hil.report import distance, outputs, track
from hil.report.metrics_table import table
from hil.report.page import html
from hil.report.run_data import RunData, load

DRAW = (track.draw, outputs.draw, distance.draw)  # the page's figures, in its order


def default_out(recording: Path) -> Path:
    """Beside the recording: RUN.report/ for RUN.mcap."""
    return recording.with_name(f"{recording.stem}.report")


def write(recording: Path, out: Path) -> tuple[Path, RunData]:
    """Write the report of `recording` into `out` (made if need be); its page's path and the data drawn.
    Raises hil.recording.reader.RecordingError for a file that is not a recording, OSError if unreadable."""
    data = load(recording)
    metrics = table(data)
    out.mkdir(parents=True, exist_ok=True)
    figures = [draw(data, out) for draw in DRAW]
    page = out / "index.html"
    page.write_text(html(data, figures, metrics), encoding="utf-8")
    return page, data
