"""The report as one self-contained HTML page (its figures beside it as PNGs): the run's facts, a banner
when the recording was cut short, each figure or why it is missing, and the metrics table."""

from __future__ import annotations

import math
from html import escape

from hil.report.metrics_table import Table
from hil.report.run_data import RunData
from hil.report.style import Figure
from hil.verdict import Metric

STYLE = """
body { font-family: sans-serif; margin: 2em auto; max-width: 1200px; color: #222; }
.cut { background: #fde2e1; border: 1px solid #c0392b; padding: 0.6em 1em; }
.absent { background: #fff4d6; border: 1px solid #d4a017; padding: 0.4em 1em; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; }
td, th { border: 1px solid #bbb; padding: 0.25em 0.7em; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.pass { color: #1e7e34; } .fail { color: #c0392b; font-weight: bold; }
figure { margin: 1.5em 0; } img { max-width: 100%; }
"""


def html(data: RunData, figures: list[Figure], table: Table) -> str:
    run = data.run
    title = f"lead-hil report: {run.get('scenario', '?')}, seed {run.get('seed', '?')}"
    parts = [f"<!DOCTYPE html>\n<html lang=en><head><meta charset=utf-8><title>{escape(title)}</title>",
             f"<style>{STYLE}</style></head><body>", f"<h1>{escape(title)}</h1>"]
    if data.cut_short:
        last = f" (the core's last cycle at {data.cycles[-1]['t']:.2f} s)" if data.cycles else ""
        parts.append(f"<p class=cut id=cut-short><b>This recording was cut short</b>: its run was killed "
                     f"before it finished the file. The page shows what it holds up to the cut{last}; "
                     f"<code>lead-hil recover {escape(str(data.path))}</code> saves that into a finished "
                     "file.</p>")
    facts = [("recording", str(data.path)), ("messages read", str(data.messages)), *sorted(run.items())]
    user = (data.scene or {}).get("user")
    if isinstance(user, dict):  # who the seed's user is (/truth/scene)
        facts.append(("user", ", ".join(f"{k} {v}" for k, v in sorted(user.items()))))
    parts.append(_rows("The run", [], [[f"<td>{escape(k)}</td>", f"<td>{escape(v)}</td>"] for k, v in facts]))
    for fig in figures:
        parts.append(f"<figure id={fig.name}><h2>{escape(fig.caption)}</h2>")
        if fig.png is not None:
            parts.append(f'<img src="{escape(fig.png.name)}" alt="{escape(fig.caption)}">')
        else:
            parts.append("<p class=absent>Not drawn: the recording holds nothing for it.</p>")
        parts.extend(f"<p class=absent>{escape(note)}</p>" for note in fig.notes)
        parts.append("</figure>")
    parts.append(_table(table))
    parts.append("</body></html>\n")
    return "\n".join(parts)


def _rows(heading: str, columns: list[str], rows: list[list[str]], attrs: str = "",
          heading_attrs: str = "") -> str:
    """A table under its heading; `rows` are cells already rendered (<td>...</td>)."""
    head = "<tr>" + "".join(f"<th>{c}</th>" for c in columns) + "</tr>" if columns else ""
    body = "".join("<tr>" + "".join(cells) + "</tr>" for cells in rows)
    return f"<h2{heading_attrs}>{escape(heading)}</h2><table{attrs}>{head}{body}</table>"


def _table(table: Table) -> str:
    rows = [[f"<td>{escape(m.name)}</td>", f"<td class=num>{_value(m)}</td>", f"<td>{escape(m.limit)}</td>",
             _judged(m), f"<td>{escape(m.note)}</td>"] for m in table.metrics]
    notes = "".join(f"<p class=absent>{escape(n)}</p>" for n in table.notes)
    verdict = "" if table.passed is None else " class=pass" if table.passed else " class=fail"
    return (_rows(table.heading, ["metric", "value", "limit", "passed", "note"], rows, " id=metrics",
                  verdict) + notes)


def _value(m: Metric) -> str:
    if m.value is None or not math.isfinite(m.value):
        return "—"
    return escape(f"{m.value:.4g} {m.unit}".strip())


def _judged(m: Metric) -> str:
    if m.passed is None:
        return "<td></td>"
    return "<td class=pass>pass</td>" if m.passed else "<td class=fail>FAIL</td>"
