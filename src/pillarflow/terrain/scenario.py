"""The terrain case as a scenario: grid, metric, friction, forest and initial state, ready
for the time loop (:func:`pillarflow.terrain.solver.run_terrain`).

A :class:`TerrainScenario` owns every array the kernel reads or writes; the loop only asks
it to advance, to record and to checkpoint, so that the same object can be handed to the
run controller of ``pillarflow.transient.controller`` (issue #12) when that lands.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._fs import open_npz
from .._validate import check_range, scalar
from ..errors import DataFormatError, ParameterError
from . import kernel_numba as kn
from ._laws import LawPieces, law_pieces, voellmy_coulomb_values
from .forest import Breakage, Detrainment, ForestDrag, forest_nd, parse_drag
from .geometry import BedGeometry, bed_geometry

_STATE_KEYS = ("H", "MX", "MY", "hmax", "smax", "tarr", "detr", "broken", "nbd", "acc",
               "rowred")


@dataclass(slots=True)
class TerrainScenario:
    """Every input and state array of one terrain run (SI units, see ``run_terrain``)."""

    geo: BedGeometry
    law: LawPieces
    drag: ForestDrag
    density_kg_m3: float
    g_m_s2: float
    h_dry_m: float
    cfl: float
    arrival_thickness_m: float
    order: int
    breakage: Breakage | None
    detrainment: Detrainment | None
    use_raster: bool
    mu_r: np.ndarray
    xi_r: np.ndarray
    diam: np.ndarray
    nbd: np.ndarray
    H: np.ndarray
    MX: np.ndarray
    MY: np.ndarray
    released_volume_m3: float
    curvature: str = "full"
    earth_pressure_coefficient: float = 1.0
    hmax: np.ndarray = field(init=False)
    smax: np.ndarray = field(init=False)
    tarr: np.ndarray = field(init=False)
    detr: np.ndarray = field(init=False)
    broken: np.ndarray = field(init=False)
    work: dict = field(init=False)
    fp: np.ndarray = field(init=False)
    acc: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        shape = self.H.shape
        h0 = self.H * self.geo.cos
        self.hmax = h0.copy()  # the release counts: a pile at rest has its own peak
        self.smax = np.zeros(shape)
        self.tarr = np.where(h0 > self.arrival_thickness_m, 0.0, np.nan)
        self.detr = np.zeros(shape)
        self.broken = np.zeros(shape, dtype=np.bool_)
        self.work = kn.work_arrays(shape)
        fp = np.zeros(kn.N_FPAR)
        fp[kn.F_DX] = self.geo.dx
        fp[kn.F_G] = self.g_m_s2
        fp[kn.F_HDRY] = self.h_dry_m
        fp[kn.F_BETA] = self.drag.beta
        fp[kn.F_CD] = self.drag.cd
        fp[kn.F_HCAP] = self.drag.h_cap_m
        fp[kn.F_RHO] = self.density_kg_m3
        fp[kn.F_MOR] = 0.0 if self.breakage is None else self.breakage.modulus_of_rupture_pa
        fp[kn.F_KDET] = 0.0 if self.detrainment is None else self.detrainment.k_pa
        fp[kn.F_HARR] = self.arrival_thickness_m
        fp[kn.F_CFL] = self.cfl
        fp[kn.F_HTHIN] = kn.H_THIN_M
        kep = self.earth_pressure_coefficient
        fp[kn.F_KEP] = kep
        fp[kn.F_SKEP] = np.sqrt(kep)
        fp[kn.F_CRATE] = max(1.0, float(np.sqrt(kep)))
        fp[kn.F_CURV] = 1.0 if self.curvature == "full" else 0.0
        self.fp = fp
        self.acc = np.zeros(8)
        cr = fp[kn.F_CRATE]
        self.acc[1] = kn.initial_rate(self.H, self.MX, self.MY, cr * self.geo.sgx,
                                      cr * self.geo.sgy, self.geo.dx, self.h_dry_m)
        kn.wet_bounds(self.H, self.h_dry_m, self.work["rowred"])

    # -- the time loop's interface ---------------------------------------------------
    @property
    def time_s(self) -> float:
        return float(self.acc[0])

    def advance(self, t_chunk: float, t_end: float, ke_frac: float, max_steps: int
                ) -> tuple[int, int, np.ndarray]:
        """Step until past ``t_chunk`` (or a stop); returns (steps, stop code, records)."""
        g, w, law = self.geo, self.work, self.law
        rec = np.zeros((5, max_steps))
        n, code = kn.advance(
            self.H, self.MX, self.MY, w["U"], w["V"], w["P"], w["CX"], w["CY"], w["INERT"],
            w["FX"], w["FY"],
            g.cos, g.px, g.py, g.txx, g.txy, g.tyy, g.fx_txx, g.fx_txy, g.fy_tyy, g.fy_txy,
            g.gc3, g.sgx, g.sgy, self.nbd, self.diam, self.mu_r, self.xi_r, self.hmax, self.smax,
            self.tarr, self.detr, self.broken, w["lo"], w["hi"], w["plo"], w["phi"],
            w["rowred"], self.fp, self.acc, rec, float(t_chunk), float(t_end),
            float(ke_frac), int(max_steps), law.prefactor, law.mu_dmu, law.mu_static,
            law.solve_fast, law.solve, law.params, self.use_raster, self.order, w["H0"],
            w["MX0"], w["MY0"], w["SX"], w["SY"], g.dpf)
        return int(n), int(code), rec[:, :n]

    def thickness_m(self) -> np.ndarray:
        """Bed-normal thickness h = H cos θ [m]."""
        return self.H * self.geo.cos

    def speed_m_s(self) -> np.ndarray:
        """Tangent speed |u| [m/s] (0 where dry)."""
        wet = self.H > self.h_dry_m
        hs = np.where(wet, self.H, 1.0)
        ux = np.where(wet, self.MX / hs, 0.0)
        uy = np.where(wet, self.MY / hs, 0.0)
        uz = self.geo.px * ux + self.geo.py * uy
        return np.sqrt(ux * ux + uy * uy + uz * uz)

    def volume_m3(self) -> float:
        """Σ H dx² [m³] on the grid."""
        return float(np.sum(self.H)) * self.geo.dx ** 2

    # -- checkpoints -----------------------------------------------------------------
    def state_dict(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k) if k != "rowred" else self.work["rowred"]
                for k in _STATE_KEYS}

    def save(self, path: Path, extra: dict[str, np.ndarray]) -> None:
        """Write the state atomically (temporary file, then rename)."""
        path = Path(path)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
        os.close(fd)
        try:
            with open(tmp, "wb") as fh:
                np.savez(fh, **self.state_dict(), **extra)
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)

    def load(self, path: Path, fingerprint: np.ndarray) -> dict[str, np.ndarray]:
        """Restore the state from a checkpoint of the same case; returns its extras."""
        with open_npz(path, "checkpoint_path") as data:  # damaged: one DataFormatError
            stored = {k: data[k] for k in data.files}
        if "fingerprint" not in stored or not np.array_equal(stored["fingerprint"],
                                                              fingerprint):
            raise DataFormatError(f"checkpoint_path = {str(path)!r} belongs to another case "
                                  "(inputs differ); remove it or run without resume")
        for k in _STATE_KEYS:
            target = self.work["rowred"] if k == "rowred" else getattr(self, k)
            target[...] = stored[k]
        return {k: v for k, v in stored.items() if k not in _STATE_KEYS}


def build_scenario(elevation_m, cell_size_m, release_thickness_m, *, friction, forest_nd_per_m,
                   forest_stems_per_m2, tree_diameter_m, drag, density_kg_m3, breakage,
                   detrainment, mu_raster, xi_raster, g_m_s2, h_dry_m, cfl,
                   arrival_thickness_m, order=1, curvature="full",
                   earth_pressure_coefficient=1.0) -> TerrainScenario:
    """Check the inputs and build the scenario (see ``run_terrain`` for the parameters)."""
    if curvature not in ("full", "none"):
        raise ParameterError(f"curvature = {curvature!r}; valid choices: full, none")
    kep = float(check_range("earth_pressure_coefficient",
                            scalar("earth_pressure_coefficient", earth_pressure_coefficient),
                            0.0, 10.0, low_inclusive=True, high_inclusive=True))
    geo = bed_geometry(elevation_m, cell_size_m, g_m_s2)
    shape = geo.z.shape
    rho = float(check_range("density_kg_m3", scalar("density_kg_m3", density_kg_m3), 0.0))
    check_range("cfl", scalar("cfl", cfl), 0.0, 0.5, high_inclusive=True)
    check_range("h_dry_m", scalar("h_dry_m", h_dry_m), 0.0)
    check_range("arrival_thickness_m", scalar("arrival_thickness_m", arrival_thickness_m),
                0.0, low_inclusive=True)
    h0 = np.asarray(release_thickness_m, dtype=float)
    if h0.shape != shape:
        raise ParameterError(f"release_thickness_m has shape {h0.shape}; expected the "
                             f"terrain's {shape}")
    h0 = np.where(np.isnan(h0), 0.0, h0)
    if not np.all(np.isfinite(h0)) or np.any(h0 < 0):
        bad = h0[~(np.isfinite(h0) & (h0 >= 0))][0]
        raise ParameterError(f"release_thickness_m contains {bad!r}; valid: finite values "
                             ">= 0 m (NaN = no release)")
    if not np.any(h0 > h_dry_m):
        raise ParameterError("release_thickness_m is empty (no cell thicker than "
                             f"h_dry_m = {h_dry_m:g} m)")
    drag = parse_drag(drag)
    nd_map, diam = forest_nd(shape, nd_per_m=forest_nd_per_m, stems_per_m2=forest_stems_per_m2,
                             tree_diameter_m=tree_diameter_m)
    if breakage is not None:
        if not isinstance(breakage, Breakage):
            raise ParameterError(f"breakage = {breakage!r}; expected a Breakage or None")
        if diam is None:
            raise ParameterError("breakage needs the trunk diameter (tree_diameter_m)")
    if detrainment is not None and not isinstance(detrainment, Detrainment):
        raise ParameterError(f"detrainment = {detrainment!r}; expected a Detrainment or None")
    law = law_pieces(friction)
    use_raster = mu_raster is not None or xi_raster is not None
    mu_r = np.zeros(shape)
    xi_r = np.ones(shape)
    if use_raster:
        base = voellmy_coulomb_values(friction)
        if base is None:
            raise ParameterError(f"mu_raster / xi_raster need friction voellmy or coulomb; "
                                 f"got {law.name!r}")
        mu_r = _raster("mu_raster", mu_raster, base[0], shape, 0.0)
        xi_r = _raster("xi_raster", xi_raster, base[1], shape, 0.0)
    c = geo.cos
    H = np.ascontiguousarray(h0 / c)
    return TerrainScenario(
        geo=geo, law=law, drag=drag, density_kg_m3=rho, g_m_s2=float(g_m_s2),
        h_dry_m=float(h_dry_m), cfl=float(cfl), arrival_thickness_m=float(arrival_thickness_m),
        order=int(order),
        breakage=breakage, detrainment=detrainment, use_raster=use_raster, mu_r=mu_r, xi_r=xi_r,
        diam=np.ascontiguousarray(np.zeros(shape) if diam is None else diam),
        nbd=np.ascontiguousarray(nd_map * c), H=H, MX=np.zeros(shape), MY=np.zeros(shape),
        released_volume_m3=float(np.sum(H)) * geo.dx ** 2, curvature=curvature,
        earth_pressure_coefficient=kep)


def _raster(name, value, default, shape, low):
    if value is None:
        return np.full(shape, default)
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(shape, float(a))
    if a.shape != shape:
        raise ParameterError(f"{name} has shape {a.shape}; expected the terrain's {shape}")
    a = np.where(np.isnan(a), default, a)
    ok = np.isfinite(a) | (np.isinf(a) & (a > 0))
    if not np.all(ok & (a > low)):
        bad = a[~(ok & (a > low))][0]
        raise ParameterError(f"{name} contains {bad!r}; valid: values > {low:g}")
    return np.ascontiguousarray(a)


def fingerprint(sc: TerrainScenario, extra: tuple[float, ...]) -> np.ndarray:
    """A digest of the case's inputs (checkpoints are only resumed into the same case)."""
    import hashlib

    h = hashlib.sha256()
    for a in (sc.geo.z, sc.H if sc.time_s == 0 else np.zeros(1), sc.nbd, sc.diam, sc.mu_r,
              sc.xi_r, sc.law.params, sc.fp):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(repr((sc.law.name, extra)).encode())
    return np.frombuffer(h.digest(), dtype=np.uint8).copy()
