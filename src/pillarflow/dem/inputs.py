"""The DEM set-up: configuration objects, the LAMMPS data file and the input deck as text.

Everything here is in reduced units (d = m = g = 1, see :mod:`pillarflow.dem.units`).

The cell (``boundary p p f``) holds three atom types, all spheres of density 6/π:

1. free grains of diameter uniform in [1 − w, 1 + w] (w = ``polydispersity``);
2. base grains, frozen: a jittered square grid of pitch ≈ 1 with heights uniform in
   [0, ``base_roughness``] (a rough, no-slip base, as the glass beads glued on the paper's
   plane);
3. pillar grains, frozen: each pillar is a vertical stack of overlapping spheres of
   diameter D with pitch ``pillar_pitch`` (0.5 d by default: the surface ripples are
   (pitch/2)²/D ≈ 0.014 d deep). Frozen grains are ≈ 2× cheaper than a ``wall/gran/region``
   cylinder and, unlike regions, wrap across the periodic boundaries.

Contacts: ``pair_style granular`` with a Hookean (or Hertzian) normal force whose damping is
set by a restitution coefficient (``damping coeff_restitution``), a tangential spring with
history (``linear_history``, Coulomb friction μ_p), and optional rolling resistance
(``rolling sds``, μ_r). Frozen–frozen pairs are excluded from the neighbour lists. Only one
``fix freeze`` is allowed with granular pairs, so each pillar and the base have a
``fix setforce 0 0 0`` of their own, defined before the freeze: its global vector is the
contact force of the free grains on that body (gravity acts on free grains only). Gravity
is tilted by θ: g = (sin θ, 0, −cos θ) in the frame of the incline.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from .._enums import parse_enum
from .._validate import check_range, scalar
from ..errors import ParameterError
from .geometry import PillarLayout, fill_sites, rough_base
from .units import RHO_GRAIN_REDUCED

TYPE_FREE, TYPE_BASE, TYPE_PILLAR = 1, 2, 3

#: height of the profile bins [d]
BIN_WIDTH = 0.5


class NormalModel(str, Enum):
    """Normal contact law of ``pair_style granular``."""

    HOOKE = "hooke"
    HERTZ = "hertz"

    @classmethod
    def parse(cls, value: str | NormalModel) -> NormalModel:
        return parse_enum(cls, value, "normal_model")


@dataclass(frozen=True, slots=True, kw_only=True)
class ContactModel:
    """Grain contact parameters (reduced units).

    Defaults are Silbert et al. (Phys. Rev. E 64, 051302, 2001) type: k_n = 2·10⁵ m g/d,
    k_t = 2/7 k_n, tangential damping half the normal one, μ_p = 0.5, here with a
    restitution coefficient e = 0.9 (glass). These flow faster than the paper's beads on
    the same slopes; μ_p and the rolling friction μ_r are the calibration knobs.
    """

    normal_model: NormalModel = NormalModel.HOOKE
    kn: float = 2.0e5
    restitution: float = 0.9
    kt_over_kn: float = 2.0 / 7.0
    tangential_damping_ratio: float = 0.5
    friction: float = 0.5
    rolling_friction: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "normal_model", NormalModel.parse(self.normal_model))
        object.__setattr__(self, "kn", float(check_range("kn", scalar("kn", self.kn), 0.0)))
        e = float(check_range("restitution", scalar("restitution", self.restitution), 0.0, 1.0,
                              high_inclusive=True))
        object.__setattr__(self, "restitution", e)
        for name in ("kt_over_kn", "tangential_damping_ratio", "friction", "rolling_friction"):
            v = float(check_range(name, scalar(name, getattr(self, name)), 0.0,
                                  low_inclusive=True))
            object.__setattr__(self, name, v)

    def pair_coeff(self) -> str:
        """The ``pair_coeff * * ...`` line of ``pair_style granular``."""
        kt = self.kt_over_kn * self.kn
        line = (f"pair_coeff * * {self.normal_model.value} {_g(self.kn)} {_g(self.restitution)} "
                f"damping coeff_restitution tangential linear_history {_g(kt)} "
                f"{_g(self.tangential_damping_ratio)} {_g(self.friction)}")
        if self.rolling_friction > 0:
            line += f" rolling sds {_g(kt)} 0 {_g(self.rolling_friction)}"
        return line


#: Contacts calibrated on the bare incline against the paper's glass beads (docs/dem.md,
#: campaign of December 2026): the Silbert-type defaults with rolling resistance μ_r = 0.1
#: (``rolling sds``). At h ≈ 10 d their steady U matches the paper's μ(I) within a few
#: per cent at 27–29°; they stop more readily near 25° and run faster above 30°.
GLASS_BEADS = ContactModel(rolling_friction=0.1)


@dataclass(frozen=True, slots=True, kw_only=True)
class DemConfig:
    """One DEM cell (reduced units: lengths in d, times in √(d/g)).

    Parameters
    ----------
    theta_deg : float
        Slope θ [deg].
    layout : PillarLayout
        Cell size and pillar axes (:mod:`pillarflow.dem.geometry`).
    h_target : float
        Target thickness h/d: the cell is filled with the grain volume φ_fill h A_free.
    polydispersity : float
        Half-width w of the uniform distribution of free-grain diameters [1 − w, 1 + w]
        (paper: “of order 10 %”; default 0.1).
    phi_fill : float
        Packing fraction assumed to convert h_target into a grain volume (paper: 0.60).
    rough_base : bool
        Whether to build the base of fixed grains (False only for conservation tests).
    gravity : float
        Magnitude of gravity in units of g (1; 0 for conservation tests).
    initial_speed : float
        Half-width of the uniform random initial velocity components [√(gd)].
    """

    theta_deg: float
    layout: PillarLayout
    h_target: float
    polydispersity: float = 0.1
    phi_fill: float = 0.60
    base_diameter: float = 1.0
    base_roughness: float = 0.5
    rough_base: bool = True
    pillar_pitch: float = 0.5
    contact: ContactModel = field(default_factory=ContactModel)
    dt: float = 1.0e-4
    gravity: float = 1.0
    initial_speed: float = 0.0
    seed: int = 1
    skin: float = 0.2

    def __post_init__(self) -> None:
        check_range("theta_deg", self.theta_deg, 0.0, 90.0, low_inclusive=True)
        check_range("h_target", self.h_target, 0.0)
        check_range("polydispersity", self.polydispersity, 0.0, 0.5, low_inclusive=True)
        check_range("phi_fill", self.phi_fill, 0.0, 0.75)
        check_range("dt", self.dt, 0.0, 0.01)
        check_range("gravity", self.gravity, 0.0, low_inclusive=True)
        check_range("initial_speed", self.initial_speed, 0.0, low_inclusive=True)
        check_range("pillar_pitch", self.pillar_pitch, 0.0, 1.0, high_inclusive=True)
        if int(self.seed) != self.seed or self.seed < 1:
            raise ParameterError(f"seed = {self.seed!r} must be an integer >= 1")

    @property
    def theta_rad(self) -> float:
        return math.radians(self.theta_deg)

    @property
    def z_top(self) -> float:
        """Height of the reflecting lid (far above the free surface)."""
        return self.base_roughness + 3.0 * self.h_target + 10.0

    def to_dict(self) -> dict:
        """JSON-able description (used for run directories and resume checks)."""
        return {
            "theta_deg": self.theta_deg, "lx": self.layout.lx, "ly": self.layout.ly,
            "pillars_xy": self.layout.xy.tolist(), "pillar_diameter": self.layout.diameter,
            "h_target": self.h_target, "polydispersity": self.polydispersity,
            "phi_fill": self.phi_fill, "base_diameter": self.base_diameter,
            "base_roughness": self.base_roughness, "rough_base": self.rough_base,
            "pillar_pitch": self.pillar_pitch, "dt": self.dt, "gravity": self.gravity,
            "initial_speed": self.initial_speed, "seed": self.seed, "skin": self.skin,
            "contact": {"normal_model": self.contact.normal_model.value, "kn": self.contact.kn,
                        "restitution": self.contact.restitution,
                        "kt_over_kn": self.contact.kt_over_kn,
                        "tangential_damping_ratio": self.contact.tangential_damping_ratio,
                        "friction": self.contact.friction,
                        "rolling_friction": self.contact.rolling_friction},
        }

    @classmethod
    def from_dict(cls, doc: dict) -> DemConfig:
        """Inverse of :meth:`to_dict`."""
        doc = dict(doc)
        layout = PillarLayout(doc.pop("lx"), doc.pop("ly"),
                              np.asarray(doc.pop("pillars_xy"), dtype=float).reshape(-1, 2),
                              doc.pop("pillar_diameter"))
        contact = ContactModel(**doc.pop("contact"))
        return cls(layout=layout, contact=contact, **doc)


@dataclass(frozen=True)
class SystemData:
    """Atoms of the cell: positions (n, 3), diameters, types, velocities, pillar id ranges."""

    xyz: np.ndarray
    diameter: np.ndarray
    types: np.ndarray
    velocity: np.ndarray
    pillar_ids: tuple[tuple[int, int], ...]
    box: tuple[float, float, float, float, float, float]

    @property
    def n_free(self) -> int:
        return int(np.count_nonzero(self.types == TYPE_FREE))

    @property
    def free_mass(self) -> float:
        """Total mass of the free grains (reduced units, grains of diameter 1 have mass 1)."""
        d = self.diameter[self.types == TYPE_FREE]
        return float(np.sum(d**3))

    @property
    def free_volume(self) -> float:
        d = self.diameter[self.types == TYPE_FREE]
        return float(np.sum(math.pi / 6 * d**3))


def build_system(cfg: DemConfig) -> SystemData:
    """Place the base, pillar and free grains of ``cfg`` (deterministic for its seed)."""
    rng = np.random.default_rng(cfg.seed)
    lay = cfg.layout
    w = cfg.polydispersity
    target_volume = cfg.phi_fill * cfg.h_target * lay.free_area
    diam: list[float] = []
    vol = 0.0
    chunk = rng.uniform(1 - w, 1 + w, size=max(16, int(target_volume / 0.4)))
    for dd in chunk:
        if vol >= target_volume:
            break
        diam.append(float(dd))
        vol += math.pi / 6 * dd**3
    d_free = np.array(diam)
    base_top = cfg.base_roughness + cfg.base_diameter / 2 if cfg.rough_base else 0.0
    sites = fill_sites(lay, n_grains=d_free.size, z_start=base_top + 0.5 + w + 0.1,
                       pitch=1.02 * (1 + w), rng=rng)
    parts_xyz = [sites]
    parts_d = [d_free]
    parts_t = [np.full(d_free.size, TYPE_FREE)]
    if cfg.rough_base:
        base = rough_base(lay.lx, lay.ly, diameter=cfg.base_diameter,
                          roughness=cfg.base_roughness, rng=rng)
        parts_xyz.append(base)
        parts_d.append(np.full(base.shape[0], cfg.base_diameter))
        parts_t.append(np.full(base.shape[0], TYPE_BASE))
    z_top = cfg.z_top
    if sites[:, 2].max() + 1 >= z_top:
        raise ParameterError("the initial packing does not fit under the lid; "
                             "lower h_target or phi_fill")
    pillar_ids = []
    next_id = sum(p.shape[0] for p in parts_xyz) + 1
    zs = np.arange(cfg.base_roughness, z_top - 0.5 + 1e-9, cfg.pillar_pitch)
    for x, y in lay.xy:
        stack = np.column_stack([np.full(zs.size, x), np.full(zs.size, y), zs])
        parts_xyz.append(stack)
        parts_d.append(np.full(zs.size, lay.diameter))
        parts_t.append(np.full(zs.size, TYPE_PILLAR))
        pillar_ids.append((next_id, next_id + zs.size - 1))
        next_id += zs.size
    xyz = np.concatenate(parts_xyz)
    vel = np.zeros_like(xyz)
    if cfg.initial_speed > 0:
        vel[: d_free.size] = rng.uniform(-cfg.initial_speed, cfg.initial_speed,
                                         size=(d_free.size, 3))
    box = (0.0, lay.lx, 0.0, lay.ly, -1.0, z_top)
    return SystemData(xyz, np.concatenate(parts_d), np.concatenate(parts_t), vel,
                      tuple(pillar_ids), box)


def data_text(system: SystemData) -> str:
    """The LAMMPS data file (``atom_style sphere``) of ``system``."""
    n = system.xyz.shape[0]
    b = system.box
    lines = ["pillarflow DEM cell (reduced units: d = m = g = 1)", "",
             f"{n} atoms", "3 atom types", "",
             f"{_f(b[0])} {_f(b[1])} xlo xhi", f"{_f(b[2])} {_f(b[3])} ylo yhi",
             f"{_f(b[4])} {_f(b[5])} zlo zhi", "", "Atoms # sphere", ""]
    rho = _f(RHO_GRAIN_REDUCED)
    for i in range(n):
        x, y, z = system.xyz[i]
        lines.append(f"{i + 1} {int(system.types[i])} {_f(system.diameter[i])} {rho} "
                     f"{_f(x)} {_f(y)} {_f(z)}")
    lines += ["", "Velocities", ""]
    for i in range(n):
        vx, vy, vz = system.velocity[i]
        lines.append(f"{i + 1} {_f(vx)} {_f(vy)} {_f(vz)} 0 0 0")
    return "\n".join(lines) + "\n"


def system_commands(cfg: DemConfig, system: SystemData, data_file: str, *,
                    restart_file: str | None = None) -> list[str]:
    """Commands that create the system: from the data file, or from a restart file."""
    cmds = ["units lj", "atom_style sphere", "atom_modify map array", "boundary p p f",
            "processors * * 1"]
    if restart_file is None:
        cmds += [f"read_data {data_file}",
                 f"group free type {TYPE_FREE}", f"group base type {TYPE_BASE}",
                 f"group pillars type {TYPE_PILLAR}",
                 f"group frozen type {TYPE_BASE} {TYPE_PILLAR}"]
        cmds += [f"group p{k} id {a}:{b}" for k, (a, b) in enumerate(system.pillar_ids)]
        cmds += ["pair_style granular", cfg.contact.pair_coeff()]
    else:
        # groups, pair coefficients and contact history are stored in the restart; the pair
        # style is declared again all the same: without it LAMMPS (22 Jul 2025) restarts a
        # cell with no pillar with a communication cutoff of 0 — no ghost atoms, no contacts
        # across the periodic sides, grains blown apart within 10³ steps
        cmds += [f"read_restart {restart_file}", "pair_style granular",
                 cfg.contact.pair_coeff()]
    return cmds


def averaged_quantities(system: SystemData) -> list[str]:
    """Names of the chunk-averaged values, in the order of ``fix avg``."""
    names = ["mvx", "ke", "base_fx", "base_fy", "base_fz"]
    for k in range(len(system.pillar_ids)):
        names += [f"p{k}_fx", f"p{k}_fy"]
    return names


SETTLE_DAMPING = 0.3
"""Viscous damping γ [m/√(d/g)] of ``fix settle`` while the layer settles under normal
gravity (terminal velocity g/γ ≈ 3 √(gd)): the packing is prepared, not measured."""


def gravity_commands(cfg: DemConfig, *, tilted: bool) -> list[str]:
    """Gravity of the free grains: normal to the bed while settling, then tilted by θ."""
    if cfg.gravity <= 0:
        return []
    if not tilted:
        return [f"fix gravity free gravity {_g(cfg.gravity)} vector 0 0 -1",
                f"fix settle free viscous {_g(SETTLE_DAMPING)}"]
    th = cfg.theta_rad
    return [f"fix gravity free gravity {_g(cfg.gravity)} vector {_f(math.sin(th))} 0 "
            f"{_f(-math.cos(th))}"]


def tilt_commands(cfg: DemConfig) -> list[str]:
    """End the settling: remove the damping and tilt gravity by θ (same fix ID)."""
    if cfg.gravity <= 0:
        return []
    return ["unfix settle"] + gravity_commands(cfg, tilted=True)


def dynamics_commands(cfg: DemConfig, system: SystemData, *, chunk_steps: int,
                      tilted: bool = False, bin_width: float = BIN_WIDTH) -> list[str]:
    """Neighbour lists, integration, gravity, force probes and averages (after the system).

    ``fix avg`` averages every step over each chunk of ``chunk_steps`` steps:
    Σ m vₓ, kinetic energy, the force on the base and on each pillar. Untilted, gravity is
    normal to the bed and ``fix settle`` damps the grains (:func:`gravity_commands`).
    """
    if chunk_steps % 10:
        raise ParameterError(f"chunk_steps = {chunk_steps} must be a multiple of 10")
    cmds = [f"neighbor {_g(cfg.skin)} multi",
            "neigh_modify delay 0 every 1 check yes collection/type 2 1,2 3 "
            "exclude type 2 2 exclude type 2 3 exclude type 3 3",
            "comm_modify mode multi vel yes reduce/multi",
            f"timestep {_g(cfg.dt)}",
            "fix integrate free nve/sphere"]
    cmds += gravity_commands(cfg, tilted=tilted)
    cmds.append("fix lid free wall/reflect zlo EDGE zhi EDGE")
    probes = []
    if cfg.rough_base:
        cmds.append("fix fbase base setforce 0.0 0.0 0.0")
        probes += ["f_fbase[1]", "f_fbase[2]", "f_fbase[3]"]
    else:
        probes += ["0", "0", "0"]
    for k in range(len(system.pillar_ids)):
        cmds.append(f"fix fp{k} p{k} setforce 0.0 0.0 0.0")
        probes += [f"f_fp{k}[1]", f"f_fp{k}[2]"]
    if cfg.rough_base or system.pillar_ids:
        cmds.append("fix freeze frozen freeze")
    cmds += ["variable mvx atom mass*vx",
             "compute mvx free reduce sum v_mvx",
             "compute ke free ke"]
    # constants cannot be averaged: replace them with an equal-style zero variable
    if not cfg.rough_base:
        cmds.append("variable zero equal 0.0")
        probes = ["v_zero" if p == "0" else p for p in probes]
    n = chunk_steps
    cmds.append(f"fix avg all ave/time 1 {n} {n} c_mvx c_ke {' '.join(probes)}")
    zlo = cfg.base_roughness if cfg.rough_base else 0.0
    cmds += [f"compute bins free chunk/atom bin/1d z {_f(zlo)} {_g(bin_width)} units box "
             f"bound z {_f(zlo)} {_f(cfg.z_top)}",
             f"fix prof free ave/chunk 10 {n // 10} {n} bins density/mass vx",
             "thermo_style custom step atoms c_mvx c_ke",
             f"thermo {n}",
             "thermo_modify lost error norm no"]
    return cmds


def deck_text(cfg: DemConfig, system: SystemData, data_file: str, *, chunk_steps: int,
              restart_file: str | None = None, tilted: bool = False) -> str:
    """The whole LAMMPS input deck as text (what :mod:`pillarflow.dem.runner` executes)."""
    head = [f"# pillarflow DEM cell: theta = {_g(cfg.theta_deg)} deg, "
            f"h_target = {_g(cfg.h_target)} d, {len(system.pillar_ids)} pillar(s), "
            f"{system.n_free} free grains, seed {cfg.seed}"]
    body = (system_commands(cfg, system, data_file, restart_file=restart_file)
            + dynamics_commands(cfg, system, chunk_steps=chunk_steps, tilted=tilted))
    return "\n".join(head + body) + "\n"


def _g(v: float) -> str:
    return f"{float(v):.10g}"


def _f(v: float) -> str:
    return f"{float(v):.12g}"
