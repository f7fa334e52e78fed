"""Pieces shared by the views: the export button, hillshade, image placement."""

from __future__ import annotations

import csv
import re
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

WIDTH_PX = 420
"""Default width of a figure [px]."""


def hillshade(elevation_m: np.ndarray, cell_size_m: float, *, azimuth_deg: float = 315.0,
              altitude_deg: float = 45.0) -> np.ndarray:
    """Lambertian hillshade in [0, 1] of a grid with row 0 north.

    .. math:: s = \\cos a \\cos\\phi + \\sin a \\sin\\phi \\cos(\\psi - \\alpha)

    with slope angle a, aspect α, sun altitude φ and azimuth ψ (clockwise from north).
    """
    z = np.asarray(elevation_m, dtype=float)
    dzdy_n, dzdx = np.gradient(z, cell_size_m)  # rows run south: d/d(row) = -d/dy
    dzdy = -dzdy_n
    slope = np.arctan(np.hypot(dzdx, dzdy))
    aspect = np.arctan2(-dzdx, -dzdy)  # direction of steepest descent, from north clockwise
    az = np.radians(azimuth_deg)
    alt = np.radians(altitude_deg)
    shade = np.cos(slope) * np.sin(alt) + np.sin(slope) * np.cos(alt) * np.cos(az - aspect)
    return np.clip(shade, 0.0, 1.0)


def image_frame(x_m: np.ndarray, y_m: np.ndarray) -> dict[str, float]:
    """Bokeh image placement (x, y, dw, dh) of a grid of cell centres (row 0 north)."""
    dx = abs(float(x_m[1] - x_m[0])) if x_m.size > 1 else 1.0
    dy = abs(float(y_m[1] - y_m[0])) if y_m.size > 1 else dx
    return {"x": float(x_m.min()) - dx / 2, "y": float(y_m.min()) - dy / 2,
            "dw": float(x_m.max() - x_m.min()) + dx, "dh": float(y_m.max() - y_m.min()) + dy}


def for_image(a: np.ndarray, *, zero_is_empty: bool = False) -> np.ndarray:
    """A north-up grid flipped for Bokeh's image glyph (its row 0 is drawn at the bottom)."""
    out = np.asarray(a, dtype=np.float32)[::-1]
    if zero_is_empty:
        out = np.where(out > 0, out, np.nan).astype(np.float32)
    return np.ascontiguousarray(out)


@contextmanager
def batched() -> Iterator[None]:
    """Send every change made inside as one message (``Document.hold("combine")``): the
    browser then lays out and paints once per callback, not once per changed property."""
    from bokeh.io import curdoc

    doc = curdoc()
    doc.hold("combine")
    try:
        yield
    finally:
        doc.unhold()


def safe_name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "view"


def write_csv(path: Path, columns: dict[str, Any]) -> Path:
    """Columns of equal length (arrays or lists) into a CSV file with a header."""
    names = list(columns)
    cols = [np.asarray(columns[n]).ravel() for n in names]
    n = max((c.size for c in cols), default=0)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for i in range(n):
            w.writerow([_cell(c, i) for c in cols])
    return path


def _cell(col: np.ndarray, i: int) -> str:
    if i >= col.size:
        return ""
    v = col[i]
    if isinstance(v, (float, np.floating)):
        return "" if not np.isfinite(v) else repr(float(v))
    return str(v)


def export_button(ctx: Any, view: str, collect: Callable[[], tuple[dict[str, Any], Any]]):
    """A button writing the view's numbers (CSV) and a matplotlib picture (PNG).

    ``collect()`` returns ``(columns, draw)``: the columns of the CSV and a function
    ``draw(fig)`` rendering the same data on a matplotlib figure. Files go into the
    explorer's ``--export-dir``; the paths written are shown beside the button and
    printed on stderr.
    """
    import sys

    from bokeh.layouts import row
    from bokeh.models import Button, Div

    button = Button(label="Export PNG + CSV", button_type="default", width=150,
                    name=f"{view}_export")
    status = Div(text="", name=f"{view}_export_status", width=520)

    def on_click() -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        out = Path(ctx.export_dir)
        out.mkdir(parents=True, exist_ok=True)
        stamp = time.strftime("%Y%m%d-%H%M%S")
        base = out / f"explore_{safe_name(view)}_{stamp}"
        columns, draw = collect()
        csv_path = write_csv(base.with_suffix(".csv"), columns)
        fig = plt.figure(figsize=(8, 5), dpi=110)
        try:
            draw(fig)
            fig.savefig(base.with_suffix(".png"))
        finally:
            plt.close(fig)
        status.text = f"wrote {csv_path} and {base.with_suffix('.png')}"
        print(f"pillarflow explore: exported {csv_path} and {base.with_suffix('.png')}",
              file=sys.stderr)

    button.on_click(on_click)
    return row(button, status)
