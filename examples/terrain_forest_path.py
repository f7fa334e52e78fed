"""A forested avalanche path in Norway, with and without its forest (bundled, coarsened data).

Runs the bundled 20 m copy of MoT-Voellmy's Norwegian example (NGI, EUPL 1.2) twice with
Voellmy friction (AvaFrame's snow values μ = 0.155, ξ = 4000 m/s²): once with the mapped
forest (stems/ha and diameters in cm, NODATA outside the forest) and the paper's drag law,
once bare; prints runout, affected area and the forest's share of the dissipation, and
leaves the rasters, maps and report.html of each run in OUT_DIR.

Run: python examples/terrain_forest_path.py [OUT_DIR]
"""

import sys
from pathlib import Path

from pillarflow.terrain import TerrainCase, run_case
from pillarflow.terrain.bundled import field_data_path

out = Path(sys.argv[1] if len(sys.argv) > 1 else "terrain_forest_path")
d = field_data_path("norway_forest_20m")
common = dict(dem=str(d / "dem.asc"), release=str(d / "release.asc"), friction="voellmy",
              friction_params={"mu": 0.155, "xi_m_s2": 4000.0}, t_end_s=200.0)
forest = TerrainCase(**common, forest_stems_per_ha=str(d / "stems_per_ha.asc"),
                     tree_diameter_cm=str(d / "diameter_cm.asc"), forest_drag="paper")
bare = TerrainCase(**common)
rows = []
for name, case in (("forest", forest), ("bare", bare)):
    run = run_case(case, out / name, force=True, progress=None)
    s = run.summary
    rows.append((name, s["runout_m"], s["affected_area_m2"], s["max_speed_m_s"],
                 s["forest_energy_fraction"]))
print(f"{'case':8s} {'runout [m]':>11s} {'area [ha]':>10s} {'max speed [m/s]':>16s} "
      f"{'forest share':>13s}")
for name, runout, area, speed, share in rows:
    share_txt = "-" if share is None or name == "bare" else f"{share:.2f}"
    print(f"{name:8s} {runout:11.0f} {area / 1e4:10.1f} {speed:16.1f} {share_txt:>13s}")
print(f"files in {out.resolve()}")
