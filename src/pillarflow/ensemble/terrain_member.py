"""The terrain case as an ensemble member (:mod:`pillarflow.terrain`).

The case file (:func:`pillarflow.terrain.case.read_case`) gives the terrain, release,
forest and parameters; its rasters are read once per worker process and reused. A member
may vary:

* any numeric field of the case (``flow_density_kg_m3``, ``t_end_s``,
  ``ke_stop_fraction``, ``breakage_modulus_of_rupture_pa``, ``detrainment_k_pa``);
* ``release_thickness_m`` (every release cell set to it) or ``release_scale`` (the release
  raster multiplied by it);
* ``forest_scale`` (the stem density n D multiplied by it: stem density scaling);
* the friction law's parameters by name (``mu``, ``xi_m_s2``, ... of the case's law) and
  ``friction`` (another law by name, e.g. a list ``friction=voellmy,coulomb``);
* ``forest_drag`` (a preset name) or ``beta`` and ``cd`` (the drag law
  τ_f/ρ = n_b D (β g cos θ h² + C_d h |u|²), e.g. from a fit's posterior).

Outputs: fields ``peak_pressure_kPa`` (thresholds 1 kPa and 30 kPa:
``probability_pressure_gt_1kPa``, ``probability_pressure_gt_30kPa``) and
``peak_thickness_m`` (0.5 m); scalars ``runout_m`` (along the thalweg or the case's path
line, of the cells above the case's pressure threshold, as ``pillarflow simulate terrain``
reports it), ``affected_area_m2``, ``max_speed_m_s``, ``max_pressure_kPa``,
``deposit_volume_m3``, ``t_stop_s``, ``mass_balance_rel_error``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError, PillarflowError
from .members import FIELD_DTYPE, FieldGrid, MemberOutput

CASE_NUMBERS = ("flow_density_kg_m3", "t_end_s", "ke_stop_fraction",
                "breakage_modulus_of_rupture_pa", "detrainment_k_pa")
MEMBER_KNOBS = ("release_thickness_m", "release_scale", "forest_scale", "friction",
                "forest_drag", "beta", "cd")
FRICTION_PARAMS = ("mu", "xi_m_s2", "delta_deg", "theta1_deg", "theta2_deg", "i0",
                   "beta_pf")

_LOADED: dict[str, Any] = {}
"""Per-process cache of the case's arrays and path (keyed by the case's TOML)."""


def _loaded(case: Any) -> tuple[Any, Any]:
    key = case.to_toml()
    if key not in _LOADED:
        from ..terrain.pipeline import load_checked
        from ..terrain.products import read_path_line, thalweg

        inputs, _ = load_checked(case)
        track = (read_path_line(case.path_line) if case.path_line else
                 thalweg(inputs.elevation_m, inputs.grid, inputs.release_thickness_m))
        _LOADED.clear()
        _LOADED[key] = (inputs, track)
    return _LOADED[key]


def input_digests(case: Any) -> dict[str, str]:
    """SHA-256 of each file the case reads, by its key."""
    import hashlib

    from ..terrain.pipeline import case_input_paths

    out = {}
    for flag, path in case_input_paths(case):
        h = hashlib.sha256()
        try:
            with open(path, "rb") as fh:
                for block in iter(lambda: fh.read(2**20), b""):
                    h.update(block)
        except OSError:
            continue
        out[flag.lstrip("-")] = h.hexdigest()
    return out


@dataclass(frozen=True)
class TerrainScenario:
    """A terrain case file run once per member (see the module docstring)."""

    case: Any
    name: str = "terrain"
    member_cost_s = 10.0

    @classmethod
    def from_case(cls, path: str | Path) -> TerrainScenario:
        from ..terrain.case import read_case
        from ..terrain.pipeline import check_case_inputs, friction_params_with_defaults

        case = read_case(path)
        case = dataclasses.replace(case, friction_params=friction_params_with_defaults(case))
        scen = cls(case.check())
        inputs, _ = _loaded(scen.case)
        check_case_inputs(scen.case, inputs)
        return scen

    @property
    def parameters(self) -> tuple[str, ...]:
        """Case numbers, member knobs and the parameters of the case's friction law."""
        try:
            from ..laws import get_law

            law = tuple(get_law(self.case.friction).param_names())
        except (ImportError, PillarflowError):
            law = FRICTION_PARAMS
        return CASE_NUMBERS + MEMBER_KNOBS + law

    scalar_names = ("runout_m", "affected_area_m2", "max_speed_m_s", "max_pressure_kPa",
                    "deposit_volume_m3", "t_stop_s", "mass_balance_rel_error")
    field_names = ("peak_pressure_kPa", "peak_thickness_m")
    thresholds = {"peak_pressure_kPa": (("pressure_gt_1kPa", 1.0), ("pressure_gt_30kPa", 30.0)),
                  "peak_thickness_m": (("thickness_gt_50cm", 0.5),)}

    @property
    def grid(self) -> FieldGrid:
        inputs, _ = _loaded(self.case)
        g = inputs.grid
        return FieldGrid(nx=g.ncols, ny=g.nrows, x0_m=g.x_west_m, y0_m=g.y_north_m,
                         dx_m=g.cell_size_m, dy_m=-g.cell_size_m, crs=g.crs_wkt)

    def map_background(self) -> dict[str, Any]:
        """Terrain, forest and path under the probability maps (``outputs.probability_figure``)."""
        inputs, track = _loaded(self.case)
        forest = inputs.forest
        return {"elevation_m": inputs.elevation_m, "grid": inputs.grid,
                "forest_mask": None if forest is None else forest.mask,
                "path_xy": (track.x_m, track.y_m)}

    def describe(self) -> dict[str, Any]:
        """The case and the SHA-256 of every file it reads: a resume after an input raster
        changed is another ensemble (its cache is not mixed in)."""
        return {"scenario": self.name, "case_toml": self.case.to_toml(),
                "input_sha256": input_digests(self.case)}

    def member_case(self, inputs: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
        """The case of a member (its numbers and friction applied) and the changes the
        case cannot hold (release, forest scale, drag), for
        :func:`pillarflow.terrain.pipeline.solver_arguments`."""
        from ..terrain.forest import ForestDrag, parse_drag

        case = self.case
        base, _ = _loaded(case)
        v = dict(inputs)
        changes: dict[str, Any] = {k: float(v.pop(k)) for k in CASE_NUMBERS if k in v}
        law = str(v.pop("friction", case.friction))
        # the case's own parameters go with its own law; another law starts from its defaults
        fparams = dict(case.friction_params) if law == case.friction else {}
        for k in [k for k in v if k not in CASE_NUMBERS + MEMBER_KNOBS]:
            fparams[k] = float(v.pop(k))
        changes["friction"] = law
        changes["friction_params"] = fparams
        case = dataclasses.replace(case, **changes)
        extra: dict[str, Any] = {}
        if "release_thickness_m" in v or "release_scale" in v:
            release = np.array(base.release_thickness_m, dtype=float)
            if "release_thickness_m" in v:
                release = np.where(release > 0, float(v.pop("release_thickness_m")), 0.0)
            extra["release_thickness_m"] = release * float(v.pop("release_scale", 1.0))
        if "forest_drag" in v or "beta" in v or "cd" in v:
            drag = parse_drag(str(v.pop("forest_drag", case.forest_drag)))
            if "beta" in v or "cd" in v:
                drag = ForestDrag(beta=float(v.pop("beta", drag.beta)),
                                  cd=float(v.pop("cd", drag.cd)), h_cap_m=drag.h_cap_m,
                                  name="member")
            extra["drag"] = drag
        scale = float(v.pop("forest_scale", 1.0))
        if not scale >= 0:
            raise ParameterError(f"forest_scale = {scale!r} is out of range; valid: >= 0")
        extra["forest_scale"] = scale
        return case, extra

    def run(self, inputs: dict[str, Any]) -> MemberOutput:
        """The case's own run (:func:`pillarflow.terrain.pipeline.solver_arguments`, the
        mapping ``simulate terrain`` uses) with the member's changes applied, its outside
        cells masked and its numbers those of ``simulate terrain``'s summary."""
        from ..terrain.pipeline import mask_outside, solver_arguments
        from ..terrain.products import summary
        from ..terrain.solver import run_terrain

        base, track = _loaded(self.case)
        case, extra = self.member_case(inputs)
        res = run_terrain(**solver_arguments(case, base, **extra))
        res = mask_outside(res, base.outside_mask)
        doc = summary(res, base.grid, track, base.forest,
                      threshold_kPa=float(case.pressure_threshold_kPa),
                      half_width_m=case.path_half_width_m)
        scal = {k: (0.0 if doc[k] is None else float(doc[k])) for k in self.scalar_names}
        ppr = np.asarray(res.peak_pressure_kPa, dtype=float)
        return MemberOutput(scal, {"peak_pressure_kPa": ppr.astype(FIELD_DTYPE),
                                   "peak_thickness_m": np.asarray(res.peak_thickness_m,
                                                                  dtype=FIELD_DTYPE)})


__all__ = ["TerrainScenario"]
