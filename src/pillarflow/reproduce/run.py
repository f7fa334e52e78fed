"""Orchestration of ``pillarflow reproduce``: directory, cache, campaign, report, summary."""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import sys
import time
import warnings
from pathlib import Path
from typing import Any, TextIO

from .. import __version__, published
from .._fs import DirectoryLock
from .._jsonio import write_json
from .._validate import check_int, check_seed
from ..errors import OutputError, ParameterError, ParameterTypeError, PillarflowWarning
from ..fitting.core import MAX_N_BOOT, check_n_boot  # one bound for a fit and a campaign
from ..lab import analyse_run
from ..params import PAPER, ModelParams
from ..physics import tan_theta1_of_chi
from . import cache, table
from .figures import write_figures
from .pipeline import (
    CampaignOutputs,
    Ticker,
    analyse_campaign,
    measure_stopping,
    simulate_flow_runs,
    total_std,
)
from .plan import Plan, paper_plan
from .report import ParameterRow, write_csv, write_html_report
from .virtual import VirtualLabSettings, run_gate

MANIFEST = "pillarflow_reproduce.json"


PUBLISHED = published.reproduce_table()
"""The paper's values of the parameter table (from :mod:`pillarflow.published`)."""


def plan_hash(plan: Plan) -> str:
    """Stable content hash of a plan (runs, seeds, truth): the cache key of a directory."""
    doc = {"flow": [(r.run_id, r.seed) for r in plan.flow_runs],
           "stop": [(r.run_id, r.seed) for r in plan.stop_runs],
           "gate": [(r.run_id, r.seed) for r in plan.gate_runs],
           "truth": plan.truth.to_dict(), "version": __version__}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


#: names a reproduce run writes at the top of its directory
LAYOUT = frozenset({"runs", "figures", "report.html", "stopping.csv", "flow.csv", "runs.csv",
                    "parameters.csv", "fits.json", MANIFEST, DirectoryLock.NAME})
TOOL = "pillarflow reproduce"


def _read_manifest(out_dir: Path) -> dict[str, Any] | None:
    """The manifest of ``out_dir`` if it is a complete JSON document of this tool, else None."""
    try:
        doc = json.loads((out_dir / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or "plan_hash" not in doc:
        return None
    return doc


def _visible(out_dir: Path) -> list[str]:
    """Entries of ``out_dir`` apart from this tool's temporary files."""
    return [p.name for p in out_dir.iterdir()
            if not (p.name.startswith(".") and ".tmp" in p.name)]


def _inside(out_dir: Path, rel: str) -> Path | None:
    """``out_dir/rel`` if ``rel`` stays inside ``out_dir`` through real directories only."""
    parts = Path(rel).parts
    if not parts or Path(rel).is_absolute() or any(x in ("..", "") for x in parts):
        return None
    here = out_dir
    for part in parts[:-1]:
        here = here / part
        if here.is_symlink() or not here.is_dir():
            return None
    return here / parts[-1]


def expected_files(plan: Plan) -> list[str]:
    """Every file (relative to the directory) a run of ``plan`` writes."""
    records = [f"runs/{r.run_id}.csv" for r in plan.flow_runs]
    records += [f"runs/gate/{g.run_id}.csv" for g in plan.gate_runs]
    files = records + [r + cache.SEAL_SUFFIX for r in records]
    files += ["stopping.csv", "flow.csv", "runs.csv", "parameters.csv", "fits.json",
              "report.html"]
    files += [f"figures/{n}" for n in FIGURE_NAMES]
    return files


#: figures written by :func:`~pillarflow.reproduce.figures.write_figures`
FIGURE_NAMES = ("fig2_hstop.png", "fig3a_scale_records.png", "fig6_flow_rates.png",
                "fig4_slope_series.png", "fig5_scaling.png", "fig7_froude.png")


def _clear_previous(out_dir: Path, manifest: dict[str, Any] | None) -> None:
    """Delete the files a previous run listed in its manifest, and nothing else.

    Paths leaving the directory (absolute, ``..``, through a symbolic link) are skipped; a
    listed symbolic link is removed itself, never its target. Directories left empty are
    removed.
    """
    listed = manifest.get("files", []) if manifest else []
    for rel in listed if isinstance(listed, list) else []:
        path = _inside(out_dir, str(rel))
        if path is not None and (path.is_symlink() or path.is_file()):
            path.unlink()
    for sub in ("runs/gate", "runs", "figures"):
        d = _inside(out_dir, sub + "/x")
        if d is not None and d.parent.is_dir():
            for tmp in d.parent.glob(".*.tmp*"):
                if tmp.is_file() and not tmp.is_symlink():
                    tmp.unlink()
            with contextlib.suppress(OSError):
                d.parent.rmdir()


def _write_manifest(out_dir: Path, doc: dict[str, Any]) -> None:
    write_json(out_dir / MANIFEST, doc)


def prepare_directory(out_dir: Path, plan: Plan, *, force: bool,
                      lock: DirectoryLock | None = None) -> bool:
    """Create ``out_dir`` or check that it may be used; returns True when resuming.

    * new or empty: used (and locked);
    * holding the manifest of the same plan: resumed — sealed records are reused, damaged
      ones recomputed (``force``: the previous run's files are deleted and all is redone);
    * holding the manifest of another plan: refused, or with ``force`` the files listed in
      that manifest are deleted (nothing else) and the directory is reused;
    * holding only names a reproduce run writes but no readable manifest (a run killed
      while writing it): resumed, each record checked by its seal;
    * anything else — a directory this tool did not make — is refused, ``force`` or not.

    ``lock`` (taken here once the directory may be used) tells a second run at once.
    """
    key = plan_hash(plan)
    shown = f"--out = {str(out_dir)!r}"
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(f"{shown} exists and is not a directory")
    if not out_dir.exists() and not out_dir.parent.is_dir():
        raise OutputError(f"{shown}: directory {str(out_dir.parent)!r} does not exist")
    if out_dir.exists():
        entries = _visible(out_dir)
        manifest = _read_manifest(out_dir)
        if entries and manifest is None and not set(entries) <= LAYOUT:
            raise OutputError(
                f"{shown} is not empty and was not made by {TOOL} (no manifest "
                f"{MANIFEST!r}); nothing is deleted, --force included; choose a new or empty "
                "directory")
    try:
        out_dir.mkdir(exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{shown} cannot be created: {exc.strerror}") from None
    if lock is not None:
        lock.acquire()
    manifest = _read_manifest(out_dir)
    entries = [e for e in _visible(out_dir) if e != DirectoryLock.NAME]
    resumed = bool(entries)
    if manifest is not None and manifest.get("plan_hash") != key:
        if not force:
            raise OutputError(
                f"{shown} holds a {TOOL} run of another plan (quick, seed or version "
                "differ); choose another directory, or pass --force to delete the files that "
                "run wrote (listed in its manifest) and start again")
        _clear_previous(out_dir, manifest)
        resumed = False
    elif force and entries:
        _clear_previous(out_dir, manifest)
        resumed = False
    files = sorted(set(expected_files(plan)) | set((manifest or {}).get("files", []))
                   if manifest is not None and manifest.get("plan_hash") == key
                   else set(expected_files(plan)))
    _write_manifest(out_dir, {"tool": TOOL, "plan_hash": key, "quick": plan.quick,
                              "seed": plan.seed, "pillarflow_version": __version__,
                              "complete": False, "files": files})
    return resumed


def _estimate(fit: Any, name: str) -> tuple[float | None, float | None, tuple | None]:
    try:
        e = fit[name]
    except KeyError:
        return None, None, None
    return e.value, (e.std if math.isfinite(e.std) else None), e.ci95


def parameter_rows(out: CampaignOutputs) -> list[ParameterRow]:
    """The comparison table: published — recovered ± σ — truth."""
    truth = out.plan.truth
    rows: list[ParameterRow] = []
    per = out.stop_fit.per_density
    for name, unit, true in (("theta2_deg", "°", truth.friction.theta2_deg),
                             ("lambda", "–", truth.stopping.lambda_)):
        v, s, ci = _estimate(per, name)
        rows.append(ParameterRow(name, unit, PUBLISHED[name], v, s, true, ci))
    for item in out.stop_fit.theta1():
        chi = item["chi_per_cm2"]
        true = math.degrees(math.atan(float(tan_theta1_of_chi(
            chi * 1e4, tan_theta1_0=truth.friction.mu1, alpha=truth.stopping.alpha,
            pillar_diameter_m=truth.drag.pillar_diameter_m,
            grain_diameter_m=truth.grains.diameter_m))))
        ci = item.get("theta1_ci95_deg")
        rows.append(ParameterRow(f"theta1_deg (chi = {chi:g} cm^-2)", "°",
                                 PUBLISHED["theta1_deg"].get(chi), item["theta1_deg"],
                                 item["theta1_std_deg"], true, tuple(ci) if ci else None))
    law = out.stop_fit.linear_law
    if law is not None:
        for name, true in (("alpha", truth.stopping.alpha),
                           ("tan_theta1_0", truth.friction.mu1)):
            v, s, ci = _estimate(law, name)
            rows.append(ParameterRow(name, "–", PUBLISHED[name], v, s, true, ci))
    inert = out.flow_fit_inertial
    spread = out.propagated_std.get("inertial", {})
    for name, key, true in (("I0", "I0", truth.friction.i0), ("beta", "beta", truth.drag.beta),
                            ("cd", "cd", truth.drag.cd)):
        v, s, ci = _estimate(inert, key)
        if v is not None and s is not None:
            s = total_std(inert, spread, key)
        rows.append(ParameterRow(f"{name} (inertial fit)", "–", PUBLISHED[name], v, s, true, ci))
    non = out.flow_fit_noninertial
    v, s, ci = _estimate(non, "beta")
    if v is not None and s is not None:
        s = total_std(non, out.propagated_std.get("noninertial", {}), "beta")
    rows.append(ParameterRow("beta (C_d = 0 fit)", "–", PUBLISHED["beta"], v, s, None, ci))
    v, s, ci = _estimate(out.scaling_fit, "b")
    rows.append(ParameterRow("b (Pouliquen scaling, chi = 0)", "–", PUBLISHED["b"], v, s, None,
                             ci))
    return rows


def _intro(out: CampaignOutputs, wall_s: float) -> str:
    p = out.plan
    return (
        "<p class='note'><b>These data are virtual.</b> No experiment was run: the "
        "measurements below were made by pillarflow's virtual lab, the transient "
        "depth-averaged solver (<code>pillarflow.transient</code>) running the paper's chute "
        f"with the paper's published parameters as its truth (μ(I) with θ1 = "
        f"{p.truth.friction.theta1_deg:.3g}°, θ2 = {p.truth.friction.theta2_deg:.3g}°, I0 = "
        f"{p.truth.friction.i0:g}; forest drag β = {p.truth.drag.beta:g}, C_d = "
        f"{p.truth.drag.cd:g}; stopping law with λ = {p.truth.stopping.lambda_:g}, "
        f"α = {p.truth.stopping.alpha:g}). The scale records carry Gaussian reading noise "
        "(0.5 g) and rare spikes, "
        "the thickness is 'measured' at mid-plane with the paper's 0.1 mm accuracy, and the "
        "stopping thickness is the threshold found on layers released at rest with the "
        "Pouliquen–Forterre law. The virtual records then went through the pipeline a user "
        "runs on real data: <code>pillarflow process</code>, <code>fit hstop</code>, "
        "<code>fit flow</code> (C_d = 0 and inertial) and the Pouliquen scaling fit.</p>"
        f"<p>Campaign: {len(p.flow_runs)} flow runs ({'quick' if p.quick else 'full'} plan), "
        f"{len(p.stop_runs)} stopping measurements, {len(p.gate_runs)} gate runs for Fig. 3a; "
        f"{out.n_simulated} flow runs simulated in this call, the rest from the cache. "
        f"Wall time {wall_s:.1f} s. Seed {p.seed}.</p>"
        "<p>The paper's protocol is followed, with one exception forced by the model: at "
        "θ = 29.5° the averaged model arrests layers thicker than "
        "h_arrest = (tan θ − tan θ1)/(βχD) (11.7 d for χ = 1.00 cm⁻², 22.9 d for 0.51 cm⁻²), "
        "so those runs of the thickness series cannot be made in the virtual lab — the "
        "paper's real layers did flow there, which is the limitation of averaging the "
        "pillars' force that the paper discusses. Runs slower than 1.25 cm/s (that would take "
        "over 40 s to cross the plane) are left out as well.</p>"
        "<p>A second effect of the model shows in Fig. 4b: in the densest forest the steady "
        "flux Q(h) of the averaged model passes through a maximum before arrest, and a layer "
        "on the falling branch (dQ/dh &lt; 0) cannot be set from the gate, because its "
        "kinematic waves run upstream. The virtual chute then selects the thinner layer that "
        "carries the same flux, so at χ = 1.00 cm⁻² the measured h/d falls short of the "
        "target 10 at the lower slopes. The (h, Q) pairs stay on the steady curve and are "
        "fitted as measured, as the paper does with its own thicknesses.</p>")


def _methods(out: CampaignOutputs) -> str:
    dep = [r for r in out.stop_rows if "deposit_over_d" in r]
    rel = [abs(r["deposit_over_d"] / r["true_hstop_over_d"] - 1) for r in dep
           if r["true_hstop_over_d"] > 0]
    text = ("<p>Uncertainties: the flow fits use unweighted log residuals with the covariance "
            "scaled by the reduced χ² (the repeat errors of Q̃ do not include the 0.1 mm "
            "thickness error); θ1 and θ2 are fixed from the stopping fit as in the paper and "
            "their uncertainty is carried into I0, β and C_d by refitting for draws of "
            "(θ1, θ2) from the stopping bootstrap (added in quadrature). 95 % intervals are "
            "seeded case-bootstrap percentiles.</p>")
    if rel:
        text += (f"<p>Check of the dynamics: the deposit left after a layer of 1.5 h_stop "
                 f"drains with the supply closed lies within {100 * max(rel):.1f} % of the "
                 "static threshold (below it: the draining layer still moves when it "
                 "reaches h_stop).</p>")
    warns = list(out.stop_fit.warnings) + list(out.flow_fit_inertial.warnings) + list(
        out.flow_fit_noninertial.warnings)
    if warns:
        text += "<p>Fit warnings:</p><ul>" + "".join(f"<li>{w}</li>" for w in warns) + "</ul>"
    return text


def reproduce(out_dir: Path | str, *, quick: bool = False, jobs: int = 1, force: bool = False,
              n_boot: int | None = None, truth: ModelParams = PAPER, seed: int = 2023,
              progress: TextIO | None = sys.stderr) -> dict[str, Any]:
    """Replay the paper's study on the virtual lab and write the report into ``out_dir``.

    Returns the JSON summary: the parameter table and the paths written.
    """
    t0 = time.perf_counter()
    # every argument is checked before the first run (a bad --n-boot used to be refused
    # only after the whole virtual campaign)
    jobs = check_int("jobs", jobs, 1, max(1, 4 * (os.cpu_count() or 1)))
    seed = check_seed("seed", seed)
    if seed is None:
        raise ParameterError("seed = None: the campaign needs an integer seed >= 0")
    boots = n_boot if n_boot is not None else (200 if quick else 1000)
    check_n_boot(check_int("n_boot", boots, 0, MAX_N_BOOT))
    if not isinstance(truth, ModelParams):
        raise ParameterTypeError(f"truth = {truth!r:.40} is not a ModelParams")
    out_dir = Path(out_dir)
    plan = paper_plan(quick=quick, truth=truth, seed=seed)
    lock = DirectoryLock(out_dir, "--out")
    try:
        resumed = prepare_directory(out_dir, plan, force=force, lock=lock)
        return _reproduce_in(out_dir, plan, resumed=resumed, boots=boots, jobs=jobs,
                             quick=quick, truth=truth, progress=progress, t0=t0)
    finally:
        lock.release()


def _reproduce_in(out_dir: Path, plan: Plan, *, resumed: bool, boots: int, jobs: int,
                  quick: bool, truth: ModelParams, progress: TextIO | None,
                  t0: float) -> dict[str, Any]:
    """The campaign and its outputs, in a prepared and locked directory."""
    if resumed and progress is not None:
        print(f"resuming the campaign in {out_dir}", file=progress)
    settings = VirtualLabSettings()
    paths, n_sim = simulate_flow_runs(plan, out_dir / "runs", jobs=jobs, settings=settings,
                                      progress=progress)
    gate_dir = out_dir / "runs" / "gate"
    gate_dir.mkdir(parents=True, exist_ok=True)
    gate_results = []
    ticker = Ticker(progress, "virtual lab: gate runs (Fig. 3a)", len(plan.gate_runs)).start()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PillarflowWarning)
        for g in plan.gate_runs:
            path = gate_dir / f"{g.run_id}.csv"
            if not cache.is_valid(path):
                cache.seal(run_gate(g, truth, path, settings))
            gate_results.append(analyse_run(path, params=truth))
            ticker.tick()
    stop_rows = measure_stopping(plan, settings, progress=progress)
    out = analyse_campaign(plan, paths, stop_rows, n_boot=boots,
                           n_draws=40 if quick else 200, n_simulated=n_sim, progress=progress)
    if progress is not None:
        print(f"writing the tables, figures and report into {out_dir} ...", file=progress,
              flush=True)
    written: dict[str, str] = {}
    tables = [
        ("stopping thickness (virtual)", out_dir / "stopping.csv", list(out.stop_rows)),
        ("steady flow rates, repeat-averaged (the tidy table the fits read)",
         out_dir / "flow.csv", list(out.flow_table_rows)),
        ("every run", out_dir / "runs.csv", [r.to_dict() for r in out.runs]),
    ]
    for _, path, rows in tables:
        write_csv(path, rows)
        written[path.stem] = str(path)
    rows = table.parameter_rows(out)  # names for people, the paper's errors, notes
    write_csv(out_dir / "parameters.csv", [r.to_dict() for r in rows])
    written["parameters"] = str(out_dir / "parameters.csv")
    figures = write_figures(out, out_dir / "figures", gate_results)
    written.update({p.stem: str(p) for _, p in figures})
    wall = time.perf_counter() - t0
    report = write_html_report(
        out_dir / "report.html", title="pillarflow reproduce — Downslope granular flow "
        "through a forest of obstacles (virtual replay)", intro_html=_intro(out, wall),
        parameter_rows=rows, figures=figures,
        tables=[(c, p, r) for c, p, r in tables[:2]],
        sections_html=[("Method and checks", table.methods_html(out))])
    written["report"] = str(report)
    fits = {"hstop": out.stop_fit.to_dict(), "flow_inertial": out.flow_fit_inertial.to_dict(),
            "flow_noninertial": out.flow_fit_noninertial.to_dict(),
            "scaling": out.scaling_fit.to_dict()}
    write_json(out_dir / "fits.json", fits)
    written["fits"] = str(out_dir / "fits.json")
    manifest = _read_manifest(out_dir) or {}
    rel = {str(Path(p).relative_to(out_dir)) for p in written.values()
           if Path(p).is_relative_to(out_dir)}
    manifest.update({"complete": True, "wall_s": wall,
                     "files": sorted(set(manifest.get("files", [])) | rel)})
    _write_manifest(out_dir, manifest)
    return {
        "parameters": {r.name: r.to_dict() for r in rows},
        "parameter_table": [r.to_dict() for r in rows],
        "paths": written,
        "out_dir": str(out_dir),
        "quick": quick,
        "n_flow_runs": len(plan.flow_runs),
        "n_stop_runs": len(plan.stop_runs),
        "n_simulated": n_sim,
        "resumed": resumed,
        "wall_s": wall,
    }

