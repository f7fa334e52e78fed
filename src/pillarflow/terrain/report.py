"""The self-contained HTML report of a terrain run (``report.html`` in ``--out``).

One file that opens offline: the summary (runout, areas, volumes, the forest's braking,
cost), the inputs and parameters of the case, the maps and plots embedded as base64 PNG
(also written beside it), and the list of the files of the run. Styled like
``pillarflow reproduce``'s report (its CSS is reused).
"""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path
from typing import Any

from ..reproduce.report import _CSS

SUMMARY_ROWS: tuple[tuple[str, str, str], ...] = (
    ("runout_m", "runout along the path (peak pressure above the threshold)", "m"),
    ("runout_elevation_m", "terrain elevation at the runout point", "m"),
    ("lowest_elevation_m", "lowest elevation reached (above the threshold)", "m"),
    ("affected_area_m2", "affected area (map area above the threshold)", "m²"),
    ("max_speed_m_s", "largest peak speed", "m/s"),
    ("max_thickness_m", "largest peak thickness (normal to the bed)", "m"),
    ("max_pressure_kPa", "largest peak pressure ρ|u|²", "kPa"),
    ("released_volume_m3", "released volume", "m³"),
    ("deposit_volume_m3", "volume on the grid at the end", "m³"),
    ("volume_out_m3", "volume that left the grid", "m³"),
    ("mass_balance_rel_error", "relative mass-balance error", "–"),
    ("energy_forest_J", "energy dissipated by the forest", "J"),
    ("energy_bed_J", "energy dissipated by the bed (basal friction)", "J"),
    ("forest_energy_fraction", "forest's share of the dissipation", "–"),
    ("broken_stems_count", "stems broken", "stems"),
    ("detrained_volume_m3", "volume detrained by the forest", "m³"),
    ("energy_bound_ratio_max", "largest peak speed over its free-fall bound √(2 g (z_top − z))",
     "–"),
    ("energy_bound_ratio_max_far", "the same, cells more than 30 m below the release top",
     "–"),
    ("t_stop_s", "simulated time at the stop", "s"),
    ("stop_reason", "why it stopped", ""),
    ("n_steps", "time steps", ""),
    ("wall_s", "solver wall-clock time (the time loop; compilation excluded)", "s"),
    ("compile_s", "loading or compiling the numba kernels before the loop (cold cache: "
     "up to a minute)", "s"),
    ("cell_updates_per_s", "cell updates per second", "1/s"),
)


def _fmt(v: Any) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "–"
        if 1e4 <= abs(v) < 1e9:
            return f"{v:,.0f}".replace(",", "\u2009")   # thin space between thousands
        return f"{v:.5g}"
    return html.escape(str(v))


def _table(rows: list[tuple[str, str, str]]) -> str:
    body = "".join(f"<tr><td>{html.escape(a)}</td><td>{b}</td><td>{html.escape(c)}</td></tr>"
                   for a, b, c in rows)
    return ("<table><thead><tr><th>quantity</th><th>value</th><th>unit</th></tr></thead>"
            f"<tbody>{body}</tbody></table>")


def _figure(caption: str, png: Path) -> str:
    data = base64.b64encode(Path(png).read_bytes()).decode("ascii")
    return (f"<figure><img alt='{html.escape(caption)}' src='data:image/png;base64,{data}'>"
            f"<figcaption>{html.escape(caption)} (<code>{html.escape(Path(png).name)}</code>)"
            "</figcaption></figure>")


def write_report(path: Path, *, summary_doc: dict[str, Any], case_toml: str,
                 figures: dict[str, Path], files: list[Path], notes: list[str],
                 title: str = "pillarflow terrain run") -> Path:
    """Write ``report.html``; ``figures`` maps a name (see :mod:`.maps`) to its PNG."""
    thr = _fmt(summary_doc.get("pressure_threshold_kPa", 1.0))
    common = (f"Over the hillshade (contours every 10–100 m); the black line encloses the "
              f"cells whose peak pressure exceeds {thr} kPa (the runout's threshold), the "
              "dashed line the release, the hatched green outline the forest; the path is "
              "dashed red, the runout point a red cross; scale bar, north arrow and the "
              "CRS on the map.")
    captions = {
        "peak_pressure_kPa": f"Peak pressure ρ|u|² in classes 1–3–10–30–100 kPa; cells at or "
                             f"below {thr} kPa are left clear. {common} Cells whose stems "
                             "broke are cross-hatched brown.",
        "peak_thickness_m": "Peak thickness, normal to the bed (cells below 1 cm left clear). "
                            + common,
        "peak_speed_m_s": "Peak speed. " + common,
        "travel_time_s": "Travel time: first arrival of the flow (thickness above the arrival "
                         "thickness), 0 s in the release. " + common,
        "front_position": f"Front position along the path against time: the farthest cell "
                          f"reached by t among those above {thr} kPa (the cells that define "
                          "the runout), so the front ends at the runout.",
        "path_profile": "Long profile along the path: terrain, and the largest peak pressure "
                        "and thickness across the path at each distance (dotted: threshold).",
        "mass_budget": "Mass budget: volume on and off the grid; kinetic energy (dotted).",
    }
    s = summary_doc
    rows = [(label, _fmt(s.get(key)), unit) for key, label, unit in SUMMARY_ROWS
            if key in s]
    g = s.get("grid", {})
    intro = (f"<p>Grid {g.get('ncols')} × {g.get('nrows')} cells of {_fmt(g.get('cell_size_m'))}"
             f" m; path: {html.escape(str(s.get('path_source', '')))} "
             f"({_fmt(s.get('path_length_m'))} m long); pressure threshold "
             f"{_fmt(s.get('pressure_threshold_kPa'))} kPa (as AvaFrame's AIMEC).</p>")
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
             f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>", intro]
    if notes:
        parts.append("<div class='note'>" + "<br>".join(html.escape(n) for n in notes)
                     + "</div>")
    parts.append("<h2>Summary</h2>" + _table(rows))
    parts.append("<h2>Maps</h2>")
    for name in ("peak_pressure_kPa", "peak_thickness_m", "peak_speed_m_s", "travel_time_s"):
        if name in figures:
            parts.append(_figure(captions[name], figures[name]))
    parts.append("<h2>Along the path and over time</h2>")
    for name in ("path_profile", "front_position", "mass_budget"):
        if name in figures:
            parts.append(_figure(captions[name], figures[name]))
    parts.append("<h2>Case (<code>case.toml</code>: re-run with <code>pillarflow simulate "
                 "terrain --case case.toml --out NEW_DIR</code>)</h2>"
                 f"<pre>{html.escape(case_toml)}</pre>")
    parts.append("<h2>Files</h2><ul>" + "".join(
        f"<li><code>{html.escape(Path(f).name)}</code></li>" for f in files) + "</ul>")
    parts.append("</body></html>")
    path = Path(path)
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
