"""What a request costs, estimated before it starts, and the limits one run may take.

A request whose memory exceeds a share of the machine's (:func:`check_memory`), or whose
work exceeds :data:`MAX_CELL_UPDATES`, is refused with the estimate in the message, instead
of exhausting the machine or never ending (issue 16). The estimates are deliberately
generous upper bounds: they decide between "runs" and "cannot run here", not run times.

Lab-run estimate (:func:`check_lab_request`): ``N`` cells of size ``Δx = L/n_x``; the
fastest wave is bounded by ``s = √(2 g L sin θ) + √(g H)`` (a grain falling the plane's
length, plus the gravity wave of a layer as thick as the gate ``H``); explicit steps are
``Δt = CFL Δx / s``, so the run takes ``t_end / Δt`` steps of ``N`` cell updates.
"""

from __future__ import annotations

import math
from typing import Any

from ._validate import check_int, check_memory, check_range, check_work, scalar
from .errors import ParameterError, ParameterTypeError

#: most cell updates one transient run may take (≈ 3 h at 10⁷ updates/s)
MAX_CELL_UPDATES = 1e11
#: memory per cell of a transient run: state, work rows, peaks, probes [bytes]
BYTES_PER_CELL = 600
#: memory per scale sample (time, masses, probes, a few series) [bytes]
BYTES_PER_SAMPLE = 200

#: physical ranges of the lab-run inputs: (low, high) exclusive low, inclusive high
LAB_RANGES: dict[str, tuple[float, float]] = {
    "gate_mm": (0.0, 1000.0),                 # gate aperture H: up to 1 m
    "discharge_coefficient": (0.0, 10.0),     # Beverloo C (measured 0.5 .. 0.7)
    "inflow_thickness_m": (0.0, 10.0),
    "inflow_velocity_m_s": (-1e-300, 1000.0),  # >= 0
    "reservoir_kg": (-1e-300, 1e7),            # >= 0, up to 10 000 t
    "t_end_s": (0.0, 1e7),
    "tail_s": (-1e-300, 1e7),
    "sample_hz": (0.0, 1e6),
    "snapshot_every_s": (0.0, 1e9),
    "cfl": (0.0, 1.0),                         # explicit scheme: CFL <= 1
}


def lab_range(name: str, value: Any) -> float:
    """``value`` checked against :data:`LAB_RANGES` ``[name]``; returns it as a float."""
    low, high = LAB_RANGES[name]
    inclusive_low = low < 0
    return float(check_range(name, scalar(name, value), 0.0 if inclusive_low else low, high,
                             low_inclusive=inclusive_low, high_inclusive=True))


def check_forest_range(x_range: Any, length_m: float, name: str = "forest_x_m") -> None:
    """A forest band ``(x0, x1)``: two finite numbers with ``0 <= x0 < x1``."""
    if x_range is None:
        return
    try:
        x0, x1 = (scalar(name, v) for v in x_range)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, ParameterError):
            raise
        raise ParameterError(f"{name} = {x_range!r} must be two numbers X0 X1") from None
    for v in (x0, x1):
        check_range(name, v, 0.0, 1e7, low_inclusive=True, high_inclusive=True)
    if not x0 < x1:
        raise ParameterError(f"{name} = ({x0!r}, {x1!r}) is reversed or empty; valid range: "
                             f"0 <= X0 < X1 (the plane is {length_m:g} m long)")


def check_lab_request(cfg: Any, *, t_end_s: float | None = None) -> None:
    """Refuse a lab run that would exhaust memory or never end (estimate in the message).

    Parameters
    ----------
    cfg : LabConfig
        The run (``nx``, ``ny``, ``dims``, ``sample_hz``, ``cfl``, ``gate_mm``, ...).
    t_end_s : float, optional
        The end time if known (else ``cfg.t_end_s``, else the reservoir's emptying time
        is not bounded here: the caller passes it).
    """
    p = cfg.params
    length, width, g = p.setup.length_m, p.setup.width_m, p.setup.g_m_s2
    nx = check_int("nx", cfg.nx, 4, 10**9)
    lab_range("cfl", cfg.cfl)
    if cfg.ny is not None:
        check_int("ny", cfg.ny, 1, 10**9)
    ny = 1 if cfg.dims == 1 else int(cfg.ny if cfg.ny is not None
                                     else max(4, round(nx * width / length)))
    cells = float(nx) * ny
    check_memory(f"a lab run of {cells:.3g} cells", cells * BYTES_PER_CELL,
                 hint="use fewer cells (--nx, --ny)")
    t_end = t_end_s if t_end_s is not None else cfg.t_end_s
    if not hasattr(cfg.discharge, "mass_flux_per_width_kg_m_s"):
        raise ParameterTypeError(f"discharge = {cfg.discharge!r:.40} is not a gate law "
                                 "(BeverlooDischarge)")
    if t_end is None and getattr(cfg, "inflow", None) is None:  # until the reservoir empties
        q_kg_s = cfg.discharge.mass_flux_per_width_kg_m_s(
            float(cfg.gate_mm) * 1e-3, rho_kg_m3=p.grains.rho_bulk_kg_m3, g_m_s2=g,
            grain_diameter_m=p.grains.diameter_m) * width
        if q_kg_s > 0:
            t_end = float(cfg.reservoir_kg) / q_kg_s + float(cfg.tail_s)
    if t_end is None:
        return
    samples = t_end * float(cfg.sample_hz)
    check_memory(f"{samples:.3g} scale samples ({t_end:g} s at {float(cfg.sample_hz):g} Hz)",
                 samples * BYTES_PER_SAMPLE, hint="lower --sample-hz or --t-end-s")
    snaps = t_end / float(cfg.snapshot_every_s)
    check_memory(f"{snaps:.3g} snapshots of {cells:.3g} cells", snaps * cells * 3 * 8,
                 hint="snapshot less often")
    theta = math.radians(float(cfg.theta_deg))
    speed = math.sqrt(2 * g * length * math.sin(theta)) + math.sqrt(
        g * float(cfg.gate_mm) * 1e-3)
    dx = min(length / nx, width / ny if cfg.dims == 2 else math.inf)
    steps = max(t_end / (float(cfg.cfl) * dx / speed), samples)  # a step per sample at least
    check_work(f"a lab run of {t_end:g} s on {cells:.3g} cells ({steps:.3g} steps)",
               steps * cells, MAX_CELL_UPDATES, "cell updates",
               hint="shorten --t-end-s or use fewer cells")
