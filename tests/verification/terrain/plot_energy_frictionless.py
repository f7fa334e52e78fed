"""Energy over time of frictionless runs over generated rough terrain (issue #19):
``docs/img/terrain_energy_frictionless.png``.

    NUMBA_NUM_THREADS=1 .venv/bin/python tests/verification/terrain/plot_energy_frictionless.py

Seed 1 of :mod:`terrain_generator` at 5 m, Coulomb δ = 0, 10 s: total energy change
E(t) − E(0) and kinetic energy, both over the peak kinetic energy, for orders 1 and 2 at
CFL 0.4 and 0.1, and with ``curvature = "none"`` (order 2, CFL 0.4) for comparison.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from terrain_generator import generate  # noqa: E402

from pillarflow.laws import make_law  # noqa: E402
from pillarflow.terrain.scenario import build_scenario  # noqa: E402
from pillarflow.terrain.solver import total_energy_J  # noqa: E402

OUT = HERE.parents[2] / "docs" / "img" / "terrain_energy_frictionless.png"


def history(t, order, cfl, curvature="full", t_end_s=10.0, every_s=0.1):
    sc = build_scenario(
        t.z_m, t.cell_size_m, t.release_m, friction=make_law("coulomb", delta_deg=0.0),
        forest_nd_per_m=None, forest_stems_per_m2=None, tree_diameter_m=None, drag="paper",
        density_kg_m3=200.0, breakage=None, detrainment=None, mu_raster=None, xi_raster=None,
        g_m_s2=9.81, h_dry_m=1e-6, cfl=cfl, arrival_thickness_m=0.01, order=order,
        curvature=curvature)
    e0 = total_energy_J(sc)
    ts, de, ke = [0.0], [0.0], [0.0]
    tt = 0.0
    while tt < t_end_s - 1e-9:
        tt = min(tt + every_s, t_end_s)
        _, _, rec = sc.advance(tt, t_end_s, 0.0, 1_000_000)
        ts.append(sc.time_s)
        de.append(total_energy_J(sc) - e0)
        ke.append(float(rec[1, -1]) * 0.5 * 200.0 * t.cell_size_m ** 2)
    return np.array(ts), np.array(de), np.array(ke)


def main() -> None:
    t = generate(1, 5.0)
    runs = [(1, 0.4, "full"), (1, 0.1, "full"), (2, 0.4, "full"), (2, 0.1, "full"),
            (2, 0.4, "none")]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    for order, cfl, curv in runs:
        ts, de, ke = history(t, order, cfl, curv)
        k = ke.max()
        lab = f"order {order}, CFL {cfl}" + ("" if curv == "full" else ", curvature none")
        ls = "--" if curv == "none" else "-"
        a.plot(ts, de / k, ls, label=lab)
        b.plot(ts, ke / k, ls, label=lab)
        print(lab, "max rise", (de.max() / k), "end", de[-1] / k)
    a.axhline(0.0, color="k", lw=0.6)
    a.set_xlabel("t [s]")
    a.set_ylabel("(E(t) − E(0)) / peak kinetic energy")
    a.set_title("total energy (kinetic + potential), frictionless")
    a.legend(fontsize=8)
    b.set_xlabel("t [s]")
    b.set_ylabel("kinetic energy / its peak")
    b.set_title(f"generated terrain seed 1, 5 m cells (max slope {t.max_slope_deg:.0f}°)")
    fig.tight_layout()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=110)
    print(OUT)


if __name__ == "__main__":
    main()
