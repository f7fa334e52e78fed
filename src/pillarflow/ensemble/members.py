"""Scenario adapters: what one ensemble member runs, from its inputs to its outputs.

A scenario is a small frozen, picklable object (it travels to dask workers) with

* ``name`` and ``parameters`` — the input names it accepts (``--vary`` and posterior
  names are checked against them before anything runs);
* ``scalar_names`` / ``field_names`` — what :meth:`run` returns;
* ``thresholds`` — for each field, (label, threshold) pairs of its probability maps
  (``probability_<label>`` is written);
* ``grid`` — georeferencing of the fields (:class:`FieldGrid`) or None;
* ``run(inputs) -> MemberOutput`` — one member; raising a :class:`PillarflowError`
  (or anything else) makes the member *failed*, recorded, and the ensemble goes on.

Scenarios here: :class:`SteadyScenario` (one point of the exact steady model,
:func:`pillarflow.predict`), :class:`LabScenario` (the virtual lab,
:func:`pillarflow.transient.scenarios.lab.run_lab`) and, in :mod:`.terrain_member`, the
terrain case. ``chi_scale`` multiplies the forest density (stem density scaling).
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ..errors import DataFormatError, ParameterError
from ..params import OVERRIDE_KEYS, PAPER, ModelParams, apply_overrides

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

FIELD_DTYPE = np.float32
"""Fields are kept (and cached) in float32: half the disk of float64, 7 digits."""


@dataclass(frozen=True)
class FieldGrid:
    """Cell-centred raster geometry of a scenario's fields.

    ``x0_m``, ``y0_m`` are the outer corner of the first row/column (west and north edges
    for a north-up raster: ``dy_m`` is then negative), ``crs`` an EPSG/WKT string or None.
    """

    nx: int
    ny: int
    x0_m: float = 0.0
    y0_m: float = 0.0
    dx_m: float = 1.0
    dy_m: float = 1.0
    crs: str | None = None

    @property
    def cell_area_m2(self) -> float:
        return abs(self.dx_m * self.dy_m)

    @property
    def x_m(self) -> np.ndarray:
        return self.x0_m + (np.arange(self.nx) + 0.5) * self.dx_m

    @property
    def y_m(self) -> np.ndarray:
        return self.y0_m + (np.arange(self.ny) + 0.5) * self.dy_m

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class MemberOutput:
    """What one member returns: scalars by name and fields (2-D, float32) by name."""

    scalars: dict[str, float]
    fields: dict[str, np.ndarray] = field(default_factory=dict)


class Scenario(Protocol):
    name: str

    @property
    def parameters(self) -> tuple[str, ...]: ...

    @property
    def scalar_names(self) -> tuple[str, ...]: ...

    @property
    def field_names(self) -> tuple[str, ...]: ...

    @property
    def thresholds(self) -> dict[str, tuple[tuple[str, float], ...]]: ...

    @property
    def grid(self) -> FieldGrid | None: ...

    def run(self, inputs: dict[str, Any]) -> MemberOutput: ...

    def describe(self) -> dict[str, Any]: ...


def _split(inputs: dict[str, Any], base: dict[str, Any]) -> tuple[dict, dict]:
    """(scenario values with inputs applied, model-parameter overrides)."""
    values = dict(base)
    overrides: dict[str, float] = {}
    for k, v in inputs.items():
        if k in OVERRIDE_KEYS:
            overrides[k] = float(v)
        else:
            values[k] = v
    return values, overrides


def check_names(scenario: Scenario, names: tuple[str, ...]) -> None:
    """Refuse input names the scenario does not know (one line, the valid names)."""
    bad = [n for n in names if n not in scenario.parameters]
    if bad:
        raise ParameterError(f"parameter {bad[0]!r} is not an input of the {scenario.name} "
                             f"scenario; valid names: {', '.join(scenario.parameters)}")


@dataclass(frozen=True)
class SteadyScenario:
    """One point (θ, h/d, χ) of the exact steady model per member.

    Outputs: ``Q_tilde``, ``U_m_s``, ``Fr``, ``flux_ratio`` = Q(χ)/Q(0) with the member's
    parameters, ``arrested`` (1 if the model has no flow). Accelerating states (C_d = 0
    above θ2) give non-finite outputs and are reported as failed members.
    """

    theta_deg: float = 29.5
    h_over_d: float = 10.0
    chi_per_cm2: float = 0.51
    chi_scale: float = 1.0
    params: ModelParams = PAPER
    name: str = "steady"
    member_cost_s = 2e-5

    POINT = ("theta_deg", "h_over_d", "chi_per_cm2", "chi_scale")

    @property
    def parameters(self) -> tuple[str, ...]:
        return self.POINT + OVERRIDE_KEYS

    scalar_names = ("Q_tilde", "U_m_s", "Fr", "flux_ratio", "arrested")
    field_names: tuple[str, ...] = ()
    thresholds: dict[str, tuple[tuple[str, float], ...]] = field(default_factory=dict)
    grid: FieldGrid | None = None

    def run(self, inputs: dict[str, Any]) -> MemberOutput:
        from ..steady import predict

        vals, ov = _split(inputs, {k: getattr(self, k) for k in self.POINT})
        p = apply_overrides(self.params, ov)
        chi = float(vals["chi_per_cm2"]) * float(vals["chi_scale"])
        pr = predict(float(vals["theta_deg"]), float(vals["h_over_d"]), [chi, 0.0], params=p)
        q, q0 = (float(v) for v in pr.Q_tilde)
        if str(pr.state[0]) == "accelerating" or not math.isfinite(q):
            raise ParameterError(f"no steady state: the flow accelerates at theta_deg = "
                                 f"{float(vals['theta_deg']):g} with these parameters")
        ratio = q / q0 if q0 > 0 else math.nan
        return MemberOutput({"Q_tilde": q, "U_m_s": float(pr.U_m_s[0]), "Fr": float(pr.Fr[0]),
                             "flux_ratio": ratio,
                             "arrested": float(str(pr.state[0]) == "arrested")})

    def run_batch(self, inputs: list[dict[str, Any]]) -> list[MemberOutput | Exception]:
        """Many members at once: the same numbers as :meth:`run`, ~50× faster.

        Each member's parameters are checked against the ranges of
        :data:`pillarflow.params.RANGES` (and 0 < θ1 < θ2 < 90°, the point's ranges) in
        bulk; a member outside goes through :meth:`run`, which raises the exact error.
        The others call the steady model's compiled kernel directly (the kernel
        :func:`pillarflow.steady.solve_steady` calls), without rebuilding parameter objects.
        """
        from .. import _cubic
        from ..params import PER_CM2, RANGES

        base = {k: getattr(self, k) for k in self.POINT} | self.params.to_dict()
        cols = {k: np.array([float(i.get(k, base[k])) for i in inputs]) for k in base}
        ok = np.ones(len(inputs), bool)
        for k, (lo, hi, lo_inc) in RANGES.items():
            if k in cols:
                v = cols[k]
                ok &= np.isfinite(v) & ((v >= lo) if lo_inc else (v > lo)) & (v <= hi)
        t1, t2 = cols["theta1_deg"], cols["theta2_deg"]
        chi = cols["chi_per_cm2"] * cols["chi_scale"]
        ok &= (t1 > 0) & (t1 < t2) & (t2 < 90) & (cols["theta_deg"] > 0)
        ok &= (cols["theta_deg"] < 90) & (cols["h_over_d"] > 0) & np.isfinite(chi)
        ok &= (chi >= 0) & (chi * PER_CM2 * cols["pillar_diameter_m"] ** 2 < 1)
        ok &= cols["h_over_d"] * cols["grain_diameter_m"] <= RANGES["h_m"][1]
        outs: list[MemberOutput | Exception] = []
        arrs = [np.empty(2) for _ in range(5)]
        code = np.empty(2, dtype=np.int8)
        # scalars as the parameter objects compute them (math.tan, not a SIMD np.tan, so
        # that every number equals pillarflow.predict's to the last bit)
        lst = {k: v.tolist() for k, v in cols.items()}
        mu1s = [math.tan(math.radians(x)) for x in lst["theta1_deg"]]
        mu2s = [math.tan(math.radians(x)) for x in lst["theta2_deg"]]
        rho_w = [p * r * w for p, r, w in zip(lst["phi"], lst["rho_grain_kg_m3"],
                                              lst["width_m"], strict=True)]
        theta2 = np.radians(np.repeat(cols["theta_deg"][:, None], 2, axis=1))
        h2 = np.repeat((cols["h_over_d"] * cols["grain_diameter_m"])[:, None], 2, axis=1)
        chi2 = np.column_stack([chi, np.zeros_like(chi)]) * PER_CM2
        i0, beta, cd = lst["i0"], lst["beta"], lst["cd"]
        big_d, d, phi, g = (lst[k] for k in ("pillar_diameter_m", "grain_diameter_m", "phi",
                                             "g_m_s2"))
        for j, inp in enumerate(inputs):
            if not ok[j]:
                try:
                    outs.append(self.run(inp))
                except Exception as exc:  # noqa: BLE001 - recorded by the executor
                    outs.append(exc)
                continue
            _cubic.solve_steady_kernel(
                theta2[j], h2[j], chi2[j], mu1s[j], mu2s[j] - mu1s[j], i0[j], beta[j], cd[j],
                big_d[j], d[j], phi[j], g[j], rho_w[j], *arrs, code)
            u, q, _, fr, _ = arrs
            if code[0] == _cubic.ACCELERATING or not math.isfinite(q[0]):
                outs.append(ParameterError(
                    f"no steady state: the flow accelerates at theta_deg = "
                    f"{lst['theta_deg'][j]:g} with these parameters"))
                continue
            q0 = float(q[1])
            outs.append(MemberOutput({"Q_tilde": float(q[0]), "U_m_s": float(u[0]),
                                      "Fr": float(fr[0]),
                                      "flux_ratio": float(q[0]) / q0 if q0 > 0 else math.nan,
                                      "arrested": float(code[0] == _cubic.ARRESTED)}))
        return outs

    def describe(self) -> dict[str, Any]:
        return {"scenario": self.name, **{k: getattr(self, k) for k in self.POINT},
                "params": self.params.to_dict()}


LAB_FIELDS = ("theta_deg", "chi_per_cm2", "gate_mm", "reservoir_kg", "tail_s", "nx", "order",
              "friction", "t_end_s", "dims", "ny", "cfl")


@dataclass(frozen=True)
class LabScenario:
    """The virtual lab experiment per member (:func:`~pillarflow.transient.scenarios.lab.run_lab`).

    ``config`` holds :class:`~pillarflow.transient.scenarios.lab.LabConfig` keywords
    (``theta_deg``, ``chi_per_cm2``, ``gate_mm``, ``reservoir_kg``, ``nx``, ``friction``,
    ...). Outputs: the plateau ``Q_tilde``, ``Q_plateau_kg_s``, ``h_center_over_d``, ``Fr``,
    ``deposit_kg`` (mass left on the plane), ``runout_m`` (the furthest cell with a deposit
    thicker than one grain); field ``peak_h_m``, the largest snapshot thickness of each
    cell, with thresholds of 1 and 5 grain diameters.
    """

    config: tuple[tuple[str, Any], ...] = (("theta_deg", 29.5), ("chi_per_cm2", 0.51))
    chi_scale: float = 1.0
    params: ModelParams = PAPER
    name: str = "lab"
    member_cost_s = 1.0

    @property
    def parameters(self) -> tuple[str, ...]:
        return LAB_FIELDS + ("chi_scale",) + OVERRIDE_KEYS

    scalar_names = ("Q_tilde", "Q_plateau_kg_s", "h_center_over_d", "Fr", "deposit_kg",
                    "runout_m")
    field_names = ("peak_h_m",)

    @property
    def thresholds(self) -> dict[str, tuple[tuple[str, float], ...]]:
        d = self.params.grains.diameter_m
        return {"peak_h_m": (("h_gt_1d", 1.0 * d), ("h_gt_5d", 5.0 * d))}

    @property
    def grid(self) -> FieldGrid:
        cfg = self._config({})
        solver_nx = cfg.nx
        ny = 1 if cfg.dims == 1 else (cfg.ny or max(4, round(cfg.nx * cfg.params.setup.width_m
                                                                 / cfg.params.setup.length_m)))
        s = cfg.params.setup
        return FieldGrid(nx=solver_nx, ny=int(ny), dx_m=s.length_m / solver_nx,
                         dy_m=s.width_m / int(ny))

    def _config(self, inputs: dict[str, Any]):
        from ..transient.scenarios.lab import LabConfig

        vals, ov = _split(inputs, dict(self.config) | {"chi_scale": self.chi_scale})
        p = apply_overrides(self.params, ov)
        scale = float(vals.pop("chi_scale"))
        vals["chi_per_cm2"] = float(vals.get("chi_per_cm2", 0.0)) * scale
        for k in ("nx", "order", "dims"):
            if k in vals:
                vals[k] = int(vals[k])
        return LabConfig(**vals, params=p)

    def run(self, inputs: dict[str, Any]) -> MemberOutput:
        from ..transient.scenarios.lab import run_lab

        cfg = self._config(inputs)
        run = run_lab(cfg, progress=None)
        s = run.summary
        h = run.dataset["h_m"].values  # (snapshot, y, x)
        peak = h.max(axis=0).astype(FIELD_DTYPE)
        final = h[-1].max(axis=0)
        d = cfg.params.grains.diameter_m
        x = run.dataset["x_m"].values
        wet = np.flatnonzero(final > d)
        runout = float(x[wet[-1]] + 0.5 * (x[1] - x[0])) if wet.size else 0.0
        return MemberOutput({"Q_tilde": s["Q_tilde"], "Q_plateau_kg_s": s["Q_plateau_kg_s"],
                             "h_center_over_d": s["h_center_over_d"], "Fr": s["Fr"],
                             "deposit_kg": s["deposit_kg"], "runout_m": runout},
                            {"peak_h_m": peak})

    def describe(self) -> dict[str, Any]:
        return {"scenario": self.name, "config": dict(self.config), "chi_scale": self.chi_scale,
                "params": self.params.to_dict()}


def _read_case(path: str | Path) -> dict[str, Any]:
    from .._fs import read_text

    p = Path(path)
    if not p.exists():
        raise ParameterError(f"--case = {str(p)!r} does not exist")
    try:
        text = read_text(p, "case file (TOML)")
    except DataFormatError as exc:
        raise DataFormatError(f"--case: {exc}") from None
    try:
        doc = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        raise DataFormatError(f"--case = {str(p)!r} is not valid TOML: "
                              f"{' '.join(str(exc).split()) or 'nested too deeply'}") from None
    return doc


def _number(key: str, v: Any) -> float:
    """A case value that must be a number (text and booleans refused, not converted)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise DataFormatError(f"case key {key} = {v!r:.40} must be a finite number")
    return float(v)


def _flat_case(doc: dict[str, Any], allowed: tuple[str, ...], what: str) -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for k, v in doc.items():
        if isinstance(v, dict):
            flat.update(v)
        else:
            flat[k] = v
    for k in flat:
        if k not in allowed:
            raise DataFormatError(f"case key {k!r} is not a parameter of the {what} scenario; "
                                  f"valid keys: {', '.join(allowed)}")
    return flat


def make_scenario(name: str, case: str | Path | None = None) -> Scenario:
    """The scenario ``steady``, ``lab`` or ``terrain``; ``case`` a TOML file of its values.

    For ``steady`` and ``lab`` the case is a flat TOML table of the scenario's parameter
    names (``theta_deg = 29.5``, ``beta = 1.4``, ...; sub-tables are flattened); for
    ``terrain`` it is the terrain case file of :mod:`pillarflow.terrain`.
    """
    if name == "terrain":
        from .terrain_member import TerrainScenario

        if case is None:
            raise ParameterError("--scenario terrain needs --case CASE.toml (a terrain case "
                                 "file, docs/terrain.md; the line `demo = true` is the "
                                 "embedded demo case)")
        return TerrainScenario.from_case(case)
    if name not in ("steady", "lab"):
        raise ParameterError(f"scenario = {name!r}; valid choices: steady, lab, terrain")
    base: SteadyScenario | LabScenario = SteadyScenario() if name == "steady" else LabScenario()
    if case is None:
        return base
    flat = _flat_case(_read_case(case), base.parameters, name)
    ov = {k: _number(k, v) for k, v in flat.items() if k in OVERRIDE_KEYS}
    rest = {k: v for k, v in flat.items() if k not in OVERRIDE_KEYS}
    params = apply_overrides(PAPER, ov)
    if name == "steady":
        return dataclasses.replace(base, params=params,
                                   **{k: _number(k, v) for k, v in rest.items()})
    scale = _number("chi_scale", rest.pop("chi_scale", 1.0))
    cfg = dict(LabScenario().config) | rest
    return LabScenario(config=tuple(sorted(cfg.items())), chi_scale=scale, params=params)


__all__ = ["FIELD_DTYPE", "FieldGrid", "LabScenario", "MemberOutput", "Scenario",
           "SteadyScenario", "check_names", "make_scenario"]
