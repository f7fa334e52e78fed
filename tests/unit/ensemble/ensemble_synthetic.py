"""A synthetic field scenario for the ensemble tests: an analytic peak-pressure raster.

Member field: p(x, y) = a · exp(−(x − x_c)²/w²) [kPa] on a 12 × 16 grid of 10 m cells, so
P(p(x) > t) has a closed form for a uniform amplitude a, independent of the code.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from pillarflow.ensemble.members import FieldGrid, MemberOutput

NY, NX, DX = 12, 16, 10.0


@dataclass(frozen=True)
class SyntheticField:
    name: str = "synthetic"
    sleep_s: float = 0.0
    fail_above_a: float = math.inf
    member_cost_s = 1.0
    parameters = ("a", "w", "x_c")
    scalar_names = ("runout_m",)
    field_names = ("peak_pressure_kPa",)
    thresholds = {"peak_pressure_kPa": (("pressure_gt_1kPa", 1.0), ("pressure_gt_30kPa", 30.0))}

    @property
    def grid(self) -> FieldGrid:
        return FieldGrid(nx=NX, ny=NY, x0_m=1000.0, y0_m=5000.0, dx_m=DX, dy_m=-DX,
                         crs="EPSG:2056")

    def describe(self) -> dict:
        return {"scenario": self.name, "fail_above_a": self.fail_above_a}

    def run(self, inputs: dict) -> MemberOutput:
        a = float(inputs.get("a", 50.0))
        if a > self.fail_above_a:
            raise ValueError(f"a = {a} is too large for this member")
        w = float(inputs.get("w", 40.0))
        xc = float(inputs.get("x_c", 80.0))
        if self.sleep_s:
            time.sleep(self.sleep_s)
        x = (np.arange(NX) + 0.5) * DX
        p = a * np.exp(-((x - xc) / w) ** 2)
        field = np.broadcast_to(p, (NY, NX)).astype(np.float32)
        hit = x[p > 1.0]
        return MemberOutput({"runout_m": float(hit.max()) if hit.size else 0.0},
                            {"peak_pressure_kPa": field})
