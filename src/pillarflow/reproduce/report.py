"""The self-contained HTML report of ``pillarflow reproduce``.

Figures are embedded as base64 PNG (the report opens from a single file, offline), and
also written beside it as PNG; tables are written as CSV and shown as HTML tables.
"""

from __future__ import annotations

import base64
import csv
import html
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._fs import atomic_write, atomic_write_text


@dataclass(frozen=True, slots=True)
class ParameterRow:
    """One line of the comparison table: published, recovered ± σ, and the truth.

    ``name`` is the machine key (JSON), ``label`` the name for people shown in the report,
    ``published_error`` the error the paper quotes (None: none quoted), ``note`` why the
    published value and the virtual truth differ (or why there is no truth).
    """

    name: str
    unit: str
    published: float | None
    recovered: float | None
    std: float | None
    truth: float | None
    ci95: tuple[float, float] | None = None
    label: str = ""
    published_error: float | None = None
    note: str = ""
    published_text: str | None = None
    """The published value as the paper writes it ("25.0", not "25"); default: ``%g``."""

    @property
    def z_score(self) -> float | None:
        """(recovered − truth)/σ, or None when undefined."""
        if None in (self.recovered, self.std, self.truth) or not self.std:
            return None
        return (self.recovered - self.truth) / self.std  # type: ignore[operator]

    @property
    def within_3_sigma(self) -> bool | None:
        z = self.z_score
        return None if z is None else abs(z) <= 3.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name, "unit": self.unit, "published": self.published,
            "recovered": self.recovered, "std": self.std, "truth": self.truth,
            "ci95": list(self.ci95) if self.ci95 else None, "z_score": self.z_score,
            "within_3_sigma": self.within_3_sigma, "label": self.label or self.name,
            "published_error": self.published_error, "note": self.note,
        }


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "–"
        return f"{v:.{digits}g}"
    return html.escape(str(v))


def decimals_for(std: float | None) -> int | None:
    """Decimal places that show σ with one significant digit (two when it starts with 1).

    The value and its interval are then printed to the same place: 23.3 ± 0.033 → "23.30 ±
    0.03", 0.3479 ± 0.0544 → "0.35 ± 0.05", 1.507 ± 0.0142 → "1.507 ± 0.014".
    """
    if std is None or not math.isfinite(std) or std <= 0:
        return None
    e = math.floor(math.log10(std))
    sig = 2 if std / 10.0**e < 2.0 else 1
    dec = sig - 1 - e
    # rounding may carry σ to the next power of ten (0.096 → 0.1)
    if round(std, dec) >= 10.0 ** (e + 1) and sig == 1:
        dec -= 1
    return max(dec, 0)


def fmt_fixed(v: float | None, dec: int | None, digits: int = 4) -> str:
    """``v`` with ``dec`` decimals (``digits`` significant ones when ``dec`` is None)."""
    if v is None or not math.isfinite(v):
        return "–"
    if dec is None:
        return f"{v:.{digits}g}"
    return f"{v:.{dec}f}"


def fmt_pm(v: float | None, std: float | None) -> str:
    """``'23.30 ± 0.03'``: the value to the place of its σ (:func:`decimals_for`)."""
    dec = decimals_for(std)
    if v is None:
        return "–"
    if dec is None:
        return fmt_fixed(v, None)
    return f"{fmt_fixed(v, dec)} ± {fmt_fixed(std, dec)}"


def write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> Path:
    """Write a list of flat dictionaries as CSV (columns from the first row)."""
    path = Path(path)
    cols: list[str] = []
    for row in rows:
        for k in row:
            if k not in cols:
                cols.append(k)
    with atomic_write(path, newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=cols, lineterminator="\n")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in cols})
    return path


#: columns of the tables shown in the report (the CSV beside it has them all), with headers
REPORT_COLUMNS: dict[str, str] = {
    "chi_per_cm2": "χ (cm⁻²)", "theta_deg": "θ (°)", "h_over_d": "h/d",
    "hstop_over_d": "h_stop/d", "true_hstop_over_d": "true h_stop/d",
    "Q_tilde": "Q̃", "Q_tilde_std": "σ(Q̃)", "n_repeats": "repeats", "gate_mm": "H (mm)",
    "U_m_s": "U (m/s)", "Fr": "Fr", "I_b": "I_b",
}


def _table_html(rows: Sequence[dict[str, Any]], max_rows: int = 400) -> str:
    if not rows:
        return "<p><em>(empty)</em></p>"
    cols = [c for c in REPORT_COLUMNS if c in rows[0]] or list(rows[0])
    head = "".join(f"<th>{html.escape(REPORT_COLUMNS.get(c, c))}</th>" for c in cols)
    body = "\n".join(
        "<tr>" + "".join(f"<td>{_fmt(r.get(c))}</td>" for c in cols) + "</tr>"
        for r in rows[:max_rows]
    )
    more = "" if len(rows) <= max_rows else f"<p>… {len(rows) - max_rows} more rows in CSV</p>"
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>{more}"


def parameter_table_html(rows: Sequence[ParameterRow]) -> str:
    """The comparison table: names for people, digits to the place of σ, the paper's error."""
    head = ("<tr><th>parameter</th><th>unit</th><th>published</th><th>paper's error</th>"
            "<th>recovered ± σ</th><th>95 % interval</th><th>virtual lab truth</th>"
            "<th>(rec − truth)/σ</th><th>note</th></tr>")
    lines = []
    for r in rows:
        dec = decimals_for(r.std)
        rec = "–" if r.recovered is None else fmt_pm(r.recovered, r.std)
        ci = "–" if not r.ci95 else (f"[{fmt_fixed(r.ci95[0], dec)}, "
                                     f"{fmt_fixed(r.ci95[1], dec)}]")
        err = "none" if r.published_error is None else f"± {r.published_error:g}"
        if r.published is None:
            err = "–"
        z = r.z_score
        cls = "" if z is None else (' class="ok"' if abs(z) <= 3 else ' class="bad"')
        truth = "–" if r.truth is None else fmt_fixed(
            r.truth, None if dec is None else max(dec, 0) + 1, 5)
        lines.append(
            f"<tr><td>{html.escape(r.label or r.name)}</td><td>{html.escape(r.unit)}</td>"
            f"<td>{r.published_text or _fmt(r.published)}</td><td>{err}</td><td>{rec}</td>"
            f"<td>{ci}</td>"
            f"<td>{truth}</td><td{cls}>{'–' if z is None else f'{round(z, 1) + 0.0:+.1f}'}</td>"
            f"<td class='txt'>{html.escape(r.note)}</td></tr>")
    return f"<table><thead>{head}</thead><tbody>{''.join(lines)}</tbody></table>"


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1100px;
margin:2em auto;padding:0 1em;color:#222;line-height:1.45}
h1{font-size:1.6em} h2{margin-top:1.8em;border-bottom:1px solid #ddd}
table{border-collapse:collapse;font-size:.88em;margin:.6em 0;max-width:100%}
td{white-space:nowrap} td.txt{white-space:normal;text-align:left;font-size:.85em;
color:#444;min-width:14em}
td,th{border:1px solid #ccc;padding:3px 7px;text-align:right} th{background:#f2f2f2}
td:first-child,th:first-child{text-align:left}
td.ok{background:#e6f4e6} td.bad{background:#fbe3e3}
figure{margin:1em 0} figure img{max-width:100%;border:1px solid #eee}
figcaption{font-size:.9em;color:#555}
.note{background:#fff8e1;border-left:4px solid #f0b400;padding:.6em 1em}
code{background:#f4f4f4;padding:0 3px}
"""


def write_html_report(
    path: Path,
    *,
    title: str,
    intro_html: str,
    parameter_rows: Sequence[ParameterRow],
    figures: Sequence[tuple[str, Path]],
    tables: Sequence[tuple[str, Path, Sequence[dict[str, Any]]]],
    sections_html: Sequence[tuple[str, str]] = (),
) -> Path:
    """Write the self-contained report.

    Parameters
    ----------
    path : Path
        Where to write ``report.html``.
    title, intro_html : str
        Heading and the opening paragraphs (HTML).
    parameter_rows : sequence of ParameterRow
        The comparison table.
    figures : sequence of (caption, png_path)
        Embedded as base64 so the file is self-contained.
    tables : sequence of (caption, csv_path, rows)
        Shown (first rows) with a link to the CSV written beside the report.
    sections_html : sequence of (heading, html)
        Extra sections (methods, warnings).
    """
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
             f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>", intro_html,
             "<h2>Parameters: published, recovered, truth</h2>",
             parameter_table_html(parameter_rows)]
    parts.append("<h2>Figures</h2>")
    for caption, png in figures:
        data = base64.b64encode(Path(png).read_bytes()).decode("ascii")
        parts.append(f"<figure><img alt='{html.escape(caption)}' "
                     f"src='data:image/png;base64,{data}'><figcaption>"
                     f"{html.escape(caption)} (<code>{html.escape(Path(png).name)}</code>)"
                     "</figcaption></figure>")
    for heading, body in sections_html:
        parts.append(f"<h2>{html.escape(heading)}</h2>{body}")
    parts.append("<h2>Tables</h2>")
    for caption, csv_path, rows in tables:
        parts.append(f"<h3>{html.escape(caption)} (<code>{html.escape(Path(csv_path).name)}"
                     f"</code>)</h3>{_table_html(rows, max_rows=60)}")
    parts.append("</body></html>")
    return atomic_write_text(Path(path), "\n".join(parts))
