"""The DEM campaign of issues #15 and #26: its runs, a stored plan, and a resumable driver.

Groups of runs, each answering one question (``docs/dem.md``, "Campaign"):

* ``contacts`` — bare incline (12 d cell, h ≈ 10 d, the stiff reference contacts):
  restitution e = 0.75 beside the rolling resistance μ_r = 0.1 at 27° and 31°, the two
  slopes the criterion of ``docs/dem.md`` still needs for e = 0.75 (29° is stored);
* ``validate`` — the cheaper contacts, k_n = 5·10⁴ m g/d with dt scaled to the contact
  time, against the stiff ones: bare incline at 27° and 29°, and the χ = 1 cm⁻² cell at 33°
  (stiff and soft);
* ``drag`` — steady forest runs with the soft contacts at χ = 1 and 0.51 cm⁻², h/d = 8,
  spanning Fr ≈ 0.3–0.9, for a β + C_d Fr² fit with ≥ 4 degrees of freedom;
* ``arrangement`` — at matched χ = 1 cm⁻², h/d = 8, θ = 33° and 36° (two Froude numbers):
  the aligned lattice (the drag group's runs), the lattice at 45° (the centred square seen
  along the slope) and random arrangements of two pillars per cell with three seeds.

A campaign lives in a directory (``pillarflow dem campaign run --dir DIR``): ``plan.json``
(written once, by ``run``), one run directory per planned run with its restart files, and
``current.json`` naming the run in progress. Every finished run is copied atomically to the
results directory (``docs/data/dem_campaign/issue26/<name>.json``: a subdirectory, so that
the first campaign's files and the constants measured from them stay as they are) as soon as
it ends. ``resume`` continues: finished runs are skipped, a run with a restart file resumes
from it, and a run not started yet begins from the final state of the nearest-slope finished
*steady* run of the same cell (same layout, grains, contacts and seed; :func:`pick_donor`),
or from rest when there is none. The steadiness of a continued run is judged by the same
rule as a run from rest (:class:`~pillarflow.dem.runner.RunControl`: same window, sample and
minimum number of chunks, counted from the continuation).
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import published
from .._fs import DirectoryLock, atomic_write_text
from ..errors import DataFormatError, OutputError, ParameterError

#: the cheaper contacts (issue #26): k_n/(P d) ≈ 5·10³ at the base of an h = 10 d layer
SOFT_KN = 5.0e4
#: the stiff reference contacts of the first campaign
STIFF_KN = 2.0e5
#: the longest run, in √(d/g): 2.5·10⁶ steps at the reference dt = 10⁻⁴
MAX_TIME = 250.0
#: assumed length of a run from rest (what the flowing runs of the first campaign needed,
#: 1.4–1.5·10⁶ steps at dt = 10⁻⁴) and of a continuation (the window and the sample alone
#: take 30 √(d/g); a guess until continued runs are measured) [√(d/g)]
TYPICAL_TIME_FROM_REST = 150.0
TYPICAL_TIME_CONTINUED = 60.0
#: atom-steps/s of the soft contacts over that of the stiff ones, measured side by side on
#: this VM (23 Dec 2026, one rank each, nice 19, bare 12 d cell and χ = 1 cell: 0.62–0.72,
#: median 0.69): a soft step costs more, so the time step's factor 2 gains only ≈ 1.4
SOFT_SPEED_RATIO = 0.69
PLAN_FORMAT = "pillarflow-dem-campaign/1"
PLAN_FILE, CURRENT_FILE = "plan.json", "current.json"

#: defaults of the cell parameters (those of ``pillarflow dem run``)
CELL_DEFAULTS: dict[str, Any] = {
    "cells": 1, "orientation_deg": 0.0, "arrangement": "lattice", "random_pillars": 2,
    "grain_diameter_m": published.GRAIN_DIAMETER_M.value,
    "pillar_diameter_m": published.PILLAR_DIAMETER_M.value, "bare_cell_d": 12.0, "seed": 1,
    "friction": 0.5, "rolling_friction": 0.1, "restitution": 0.75,
    "normal_stiffness": SOFT_KN}


@dataclass(frozen=True, slots=True)
class CampaignRun:
    """One planned ``pillarflow dem run`` (flags of that command, in its units)."""

    group: str
    theta_deg: float
    h_over_d: float
    chi_per_cm2: float
    arrangement: str = "lattice"
    orientation_deg: float = 0.0
    random_pillars: int = 2
    seed: int = 1
    restitution: float | None = None
    bare_cell_d: float = 12.0
    normal_stiffness: float | None = None
    rolling_friction: float | None = None

    @property
    def name(self) -> str:
        tag = (f"random_s{self.seed}" if self.arrangement == "random"
               else f"lattice{self.orientation_deg:g}")
        e = "" if self.restitution is None else f"_e{self.restitution:g}"
        kn = "" if self.normal_stiffness is None else f"_kn{self.normal_stiffness:.0e}"
        return (f"{self.group}_th{self.theta_deg:g}_h{self.h_over_d:g}_chi{self.chi_per_cm2:g}"
                f"_{tag}{e}{kn.replace('+0', '')}")

    def flags(self) -> list[str]:
        out = ["--theta-deg", f"{self.theta_deg:g}", "--h-over-d", f"{self.h_over_d:g}",
               "--chi-per-cm2", f"{self.chi_per_cm2:g}"]
        if self.chi_per_cm2 == 0:
            out += ["--bare-cell-d", f"{self.bare_cell_d:g}"]
        elif self.arrangement == "random":
            out += ["--arrangement", "random", "--random-pillars", str(self.random_pillars),
                    "--seed", str(self.seed)]
        elif self.orientation_deg:
            out += ["--orientation-deg", f"{self.orientation_deg:g}"]
        if self.restitution is not None:
            out += ["--restitution", f"{self.restitution:g}"]
        if self.normal_stiffness is not None:
            out += ["--normal-stiffness", f"{self.normal_stiffness:g}"]
        if self.rolling_friction is not None:
            out += ["--rolling-friction", f"{self.rolling_friction:g}"]
        return out

    def cell(self) -> dict[str, Any]:
        """Keyword arguments of :func:`~pillarflow.dem.launch.cell_point` (but
        ``max_steps``, set by the plan from :data:`MAX_TIME`)."""
        doc = dict(CELL_DEFAULTS)
        doc.update(theta_deg=float(self.theta_deg), h_over_d=float(self.h_over_d),
                   chi_per_cm2=float(self.chi_per_cm2), arrangement=self.arrangement,
                   orientation_deg=float(self.orientation_deg),
                   random_pillars=int(self.random_pillars), seed=int(self.seed),
                   bare_cell_d=float(self.bare_cell_d))
        for key in ("restitution", "normal_stiffness", "rolling_friction"):
            if getattr(self, key) is not None:
                doc[key] = float(getattr(self, key))
        return doc


def _bare(group: str, theta: float, kn: float) -> CampaignRun:
    return CampaignRun(group, theta, 10.0, 0.0, restitution=0.75, normal_stiffness=kn,
                       rolling_friction=0.1)


def _forest(group: str, theta: float, chi: float, kn: float = SOFT_KN, **kw: Any
            ) -> CampaignRun:
    return CampaignRun(group, theta, 8.0, chi, restitution=0.75, normal_stiffness=kn,
                       rolling_friction=0.1, **kw)


#: the campaign of issue #26, in the order it runs (``pillarflow dem campaign run``):
#: each run continues from the nearest finished steady run of the same cell before it
DEFAULT_CAMPAIGN: tuple[CampaignRun, ...] = (
    _bare("contacts", 27.0, STIFF_KN),
    _bare("contacts", 31.0, STIFF_KN),
    _bare("validate", 29.0, SOFT_KN),
    _bare("validate", 27.0, SOFT_KN),
    _forest("drag", 33.0, 1.0),
    _forest("validate", 33.0, 1.0, STIFF_KN),
    _forest("drag", 34.5, 1.0),
    _forest("drag", 36.0, 1.0),
    _forest("drag", 31.0, 1.0),
    _forest("drag", 32.0, 0.51),
    _forest("drag", 29.0, 0.51),
    _forest("arrangement", 33.0, 1.0, orientation_deg=45.0),
    *(_forest("arrangement", 33.0, 1.0, arrangement="random", seed=s) for s in (1, 2, 3)),
    _forest("arrangement", 36.0, 1.0, orientation_deg=45.0),
    *(_forest("arrangement", 36.0, 1.0, arrangement="random", seed=s) for s in (1, 2, 3)),
)


# ------------------------------------------------------------------------------ the plan
def continuation_key(cell: Mapping[str, Any]) -> str:
    """What two runs must share for one to continue from the other: every cell parameter
    but the slope and the step limit."""
    return json.dumps({k: v for k, v in sorted(cell.items())
                       if k not in ("theta_deg", "max_steps")}, sort_keys=True)


def make_plan(runs: Sequence[CampaignRun] = DEFAULT_CAMPAIGN, *, results_dir: Path,
              max_time: float = MAX_TIME) -> dict[str, Any]:
    """The plan document of ``runs`` (what ``plan.json`` holds).

    Each entry has the run's ``name``, ``group``, ``cell`` (the keyword arguments of
    :func:`~pillarflow.dem.launch.cell_point`, ``max_steps`` = ``max_time``/dt) and
    ``n_grains`` (free grains of its cell, for the cost estimate).
    """
    from .inputs import build_system
    from .launch import cell_point, scaled_time_step

    if not max_time > 0:
        raise ParameterError(f"max_time = {max_time!r} must be > 0 (in sqrt(d/g))")
    entries = []
    names = set()
    for r in runs:
        if r.name in names:
            raise ParameterError(f"the plan names run {r.name!r} twice")
        names.add(r.name)
        cell = r.cell()
        dt = scaled_time_step(cell["normal_stiffness"])
        cell["max_steps"] = int(round(max_time / dt / 1000.0)) * 1000
        cfg, _, _ = cell_point(**cell)
        entries.append({"name": r.name, "group": r.group, "cell": cell, "dt": dt,
                        "n_grains": build_system(cfg).n_free,
                        "command": " ".join(["pillarflow dem run", *r.flags(),
                                             "--max-steps", str(cell["max_steps"])])})
    return {"format": PLAN_FORMAT, "created_utc": _utc(), "results_dir": str(results_dir),
            "max_time_sqrt_d_over_g": float(max_time), "runs": entries}


def write_plan(campaign_dir: Path, plan: Mapping[str, Any]) -> Path:
    """Store ``plan`` as ``campaign_dir/plan.json`` (atomically); refuse to replace one."""
    campaign_dir.mkdir(parents=True, exist_ok=True)
    path = campaign_dir / PLAN_FILE
    if path.exists():
        raise ParameterError(f"--dir = {str(campaign_dir)!r} already holds a plan; continue "
                             "it with 'pillarflow dem campaign resume'")
    # keep the run directories (restarts, large) out of git if the directory is in a repo
    ignore = campaign_dir / ".gitignore"
    if not ignore.exists():
        atomic_write_text(ignore, "*\n", what="--dir")
    return atomic_write_text(path, json.dumps(plan, indent=1), what="--dir")


def read_plan_file(path: Path) -> dict[str, Any]:
    """A plan document (as written by :func:`make_plan`) from a JSON file, checked."""
    try:
        plan = json.loads(Path(path).read_text())
        if not isinstance(plan, dict) or plan.get("format") != PLAN_FORMAT \
                or not isinstance(plan.get("runs"), list):
            raise ValueError(f"not a {PLAN_FORMAT} document")
        for e in plan["runs"]:
            for key in ("name", "group", "cell", "dt", "n_grains"):
                if key not in e:
                    raise ValueError(f"a run has no {key!r}")
            for key in ("theta_deg", "max_steps", "normal_stiffness"):
                if key not in e["cell"]:
                    raise ValueError(f"run {e['name']!r} has no cell {key!r}")
        names = [e["name"] for e in plan["runs"]]
        if len(set(names)) != len(names):
            raise ValueError("a run name is used twice")
    except (OSError, ValueError, TypeError) as exc:
        raise DataFormatError(f"cannot read the campaign plan {str(path)!r}: {exc}") from None
    return plan


def read_plan(campaign_dir: Path) -> dict[str, Any]:
    """The stored plan of a campaign directory."""
    path = campaign_dir / PLAN_FILE
    if not path.exists():
        raise ParameterError(f"--dir = {str(campaign_dir)!r} holds no campaign plan "
                             f"({PLAN_FILE}); start one with 'pillarflow dem campaign run'")
    return read_plan_file(path)


# ----------------------------------------------------------------------- state of runs
def _result(campaign_dir: Path, name: str) -> dict[str, Any] | None:
    """A finished run's result: from its run directory, else the copy stored in the plan's
    results directory (a fresh checkout has no run directories, only the stored results: a
    run finished in an earlier session is not redone)."""
    paths = [campaign_dir / name / "result.json"]
    try:
        stored = json.loads((campaign_dir / PLAN_FILE).read_text()).get("results_dir")
        if isinstance(stored, str) and stored:
            paths.append(Path(stored) / f"{name}.json")
    except (OSError, json.JSONDecodeError, AttributeError):
        pass
    for path in paths:
        if not path.is_file():
            continue
        try:
            return json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            continue
    return None


def pick_donor(plan: Mapping[str, Any], name: str, campaign_dir: Path
               ) -> tuple[str, Path] | None:
    """The run that ``name`` continues from: (its name, its final restart file), or None.

    Candidates are the finished runs of the plan with the same :func:`continuation_key`
    whose result is steady and flowing (``stop_reason = "steady"``: not arrested, not cut
    by the step limit) and that kept a restart file; the nearest in slope wins (ties: the
    lower slope, then the earlier in the plan).
    """
    from .runner import latest_restart

    entries = {e["name"]: e for e in plan["runs"]}
    me = entries[name]
    key = continuation_key(me["cell"])
    theta = float(me["cell"]["theta_deg"])
    best: tuple[float, float, int, str, Path] | None = None
    for order, e in enumerate(plan["runs"]):
        if e["name"] == name or continuation_key(e["cell"]) != key:
            continue
        res = _result(campaign_dir, e["name"])
        if res is None or res.get("stop_reason") != "steady":
            continue
        restart = latest_restart(campaign_dir / e["name"])
        if restart is None:
            continue
        th = float(e["cell"]["theta_deg"])
        cand = (abs(th - theta), th, order, e["name"], restart)
        if best is None or cand[:3] < best[:3]:
            best = cand
    return None if best is None else (best[3], best[4])


def _running(campaign_dir: Path) -> dict[str, Any] | None:
    """``current.json`` when a driver holds the campaign's lock, else None."""
    if not campaign_dir.exists():
        return None
    try:
        DirectoryLock(campaign_dir, what="--dir").acquire().release()
    except OutputError:  # held by a running driver
        try:
            return json.loads((campaign_dir / CURRENT_FILE).read_text())
        except (OSError, json.JSONDecodeError):
            return {"name": None}
    return None


def campaign_status(campaign_dir: Path, *,
                    atom_steps_per_s: float | None = None) -> dict[str, Any]:
    """Done / running / partial / pending for every planned run, with cost estimates.

    The throughput used for the estimates [atom-steps/s] is ``atom_steps_per_s`` if given,
    else the median of this campaign's finished runs, else the median measured in the first
    campaign for μ_r = 0.1 (``MEASURED_ATOM_STEPS_PER_S``). A pending run is estimated at
    :data:`TYPICAL_TIME_FROM_REST` (or :data:`TYPICAL_TIME_CONTINUED` when a donor of the
    same cell is in the plan) and at most its ``max_steps``; a partial one at that less the
    steps it has.
    """
    from .calibrate import MEASURED_ATOM_STEPS_PER_S
    from .runner import latest_restart

    plan = read_plan(campaign_dir)
    running = _running(campaign_dir)
    rows = []
    speeds: dict[float, list[float]] = {}
    for e in plan["runs"]:
        res = _result(campaign_dir, e["name"])
        if res is not None and res.get("atom_steps_per_s"):
            speeds.setdefault(float(e["cell"]["normal_stiffness"]), []).append(
                float(res["atom_steps_per_s"]))
    if atom_steps_per_s is not None:
        if not atom_steps_per_s > 0:
            raise ParameterError(f"--speed = {atom_steps_per_s!r} must be > 0 atom-steps/s")
        speed, basis = float(atom_steps_per_s), "--speed (stiff contacts)"
    elif speeds.get(STIFF_KN):
        v = sorted(speeds[STIFF_KN])
        speed, basis = float(v[len(v) // 2]), \
            f"the median of this campaign's {len(v)} finished stiff run(s)"
    else:
        speed, basis = MEASURED_ATOM_STEPS_PER_S[0.1][1], \
            "the median of the first campaign (mu_r = 0.1, docs/dem.md)"
    basis += f"; soft contacts at {SOFT_SPEED_RATIO:g} of it unless measured"

    def speed_for(kn: float) -> float:
        v = sorted(speeds.get(float(kn), []))
        if v and atom_steps_per_s is None:
            return float(v[len(v) // 2])
        return speed if float(kn) >= STIFF_KN else speed * SOFT_SPEED_RATIO
    keys = [continuation_key(e["cell"]) for e in plan["runs"]]
    for i, e in enumerate(plan["runs"]):
        name, cell = e["name"], e["cell"]
        res = _result(campaign_dir, name)
        restart = latest_restart(campaign_dir / name)
        steps_done = int(restart.name.split(".")[1]) if restart is not None else 0
        has_donor = any(k == keys[i] for j, k in enumerate(keys) if j < i)
        started = campaign_dir / name / "config.json"
        if started.exists():  # begun: from rest or continued, as its record says
            try:
                has_donor = bool(json.loads(started.read_text()).get("continued_from"))
            except (OSError, json.JSONDecodeError):
                pass
        typical = TYPICAL_TIME_CONTINUED if has_donor else TYPICAL_TIME_FROM_REST
        planned_steps = min(int(cell["max_steps"]), int(round(typical / e["dt"])))
        row: dict[str, Any] = {
            "name": name, "group": e["group"], "theta_deg": cell["theta_deg"],
            "chi_per_cm2": cell["chi_per_cm2"], "h_over_d": cell["h_over_d"],
            "normal_stiffness": cell["normal_stiffness"], "n_grains": e["n_grains"],
            "max_steps": cell["max_steps"], "steps": steps_done}
        if res is not None:
            row.update(state="done", steady=bool(res.get("steady")),
                       stop_reason=res.get("stop_reason"), steps=int(res.get("steps", 0)),
                       wall_s=res.get("wall_s"), atom_steps_per_s=res.get("atom_steps_per_s"),
                       continued_from=res.get("continued_from"), remaining_wall_s=0.0,
                       U_reduced=res.get("U_reduced"), h_over_d_measured=res.get("h_over_d"))
        else:
            is_running = running is not None and running.get("name") == name
            row["state"] = ("running" if is_running else
                            "partial" if restart is not None else "pending")
            left = max(planned_steps - steps_done, 0) if steps_done < planned_steps else \
                int(cell["max_steps"]) - steps_done
            row["estimated_steps"] = planned_steps
            row["remaining_wall_s"] = (e["n_grains"] * max(left, 0)
                                       / speed_for(cell["normal_stiffness"]))
        rows.append(row)
    counts = {s: sum(r["state"] == s for r in rows)
              for s in ("done", "running", "partial", "pending")}
    return {"dir": str(campaign_dir), "results_dir": plan.get("results_dir"),
            "counts": counts, "runs": rows, "atom_steps_per_s_assumed": speed,
            "basis": basis, "remaining_wall_s": sum(r["remaining_wall_s"] for r in rows),
            "driver": running}


def status_lines(st: Mapping[str, Any]) -> list[str]:
    """The text of :func:`campaign_status`: one line per run, then the totals."""
    c = st["counts"]
    lines = [f"campaign {st['dir']}: {c['done']} done, {c['running']} running, "
             f"{c['partial']} partial, {c['pending']} pending"]
    for r in st["runs"]:
        head = (f"{r['state']:8s} {r['name']:58s} {r['n_grains']:6d} grains  "
                f"kn {r['normal_stiffness']:.0e}")
        if r["state"] == "done":
            tail = (f"{'steady' if r['steady'] else 'NOT steady'} ({r['stop_reason']}), "
                    f"{r['steps']} steps, {_hm(r['wall_s'])}")
            if r.get("continued_from"):
                tail += f", from {r['continued_from']}"
        else:
            tail = (f"step {r['steps']} of ~{r['estimated_steps']} (max {r['max_steps']}), "
                    f"~{_hm(r['remaining_wall_s'])} left")
        lines.append(f"{head}  {tail}")
    lines.append(f"remaining ~ {st['remaining_wall_s'] / 3600:.1f} core-hours at "
                 f"{st['atom_steps_per_s_assumed']:.3g} atom-steps/s ({st['basis']})")
    if st.get("driver"):
        lines.append(f"driver running: pid {st['driver'].get('pid')}, on "
                     f"{st['driver'].get('name')}")
    return lines


# -------------------------------------------------------------------------- the driver
def store_result(results_dir: Path, name: str, result: Mapping[str, Any]) -> Path:
    """Write a finished run's result to ``results_dir/<name>.json`` (atomically)."""
    results_dir.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(results_dir / f"{name}.json", json.dumps(dict(result), indent=1),
                             what="--results-dir")


def run_campaign(campaign_dir: Path, *, results_dir: Path | None = None,
                 max_runs: int | None = None,
                 progress: Callable[[str], None] | None = None) -> list[str]:
    """Run (or go on with) every planned run of ``campaign_dir`` in order; one rank each.

    Finished runs are skipped (their result copied to the results directory if it is
    missing there), a run with a restart file resumes from it, a new run continues from
    :func:`pick_donor` or starts from rest. ``max_runs`` stops after that many runs were
    worked on (tests). SIGTERM stops the driver at the end of the chunk in progress; the
    last checkpoint is where ``resume`` goes on. Returns the names of the runs finished by
    this call.
    """
    from .launch import arrangement_labels, cell_point
    from .runner import DemRun, latest_restart

    say = progress or (lambda msg: print(msg, file=sys.stderr, flush=True))
    plan = read_plan(campaign_dir)
    results = Path(results_dir or plan["results_dir"])
    lock = DirectoryLock(campaign_dir, what="--dir").acquire()
    old = signal.getsignal(signal.SIGTERM)

    def _term(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    in_main = _is_main_thread()
    if in_main:
        signal.signal(signal.SIGTERM, _term)
    finished: list[str] = []
    worked = 0
    try:
        for e in plan["runs"]:
            name = e["name"]
            out = campaign_dir / name
            res = _result(campaign_dir, name)
            if res is not None:
                if not (results / f"{name}.json").exists():
                    store_result(results, name, res)
                continue
            if max_runs is not None and worked >= max_runs:
                break
            worked += 1
            cell = dict(e["cell"])
            cfg, control, units = cell_point(**cell)
            labels = {**arrangement_labels(cell["arrangement"], cell["orientation_deg"]),
                      "campaign_run": name, "campaign_group": e["group"],
                      "dt": e["dt"], "normal_stiffness": cell["normal_stiffness"]}
            atomic_write_text(campaign_dir / CURRENT_FILE, json.dumps(
                {"name": name, "pid": os.getpid(), "started_utc": _utc()}), what="--dir")
            dem = DemRun(cfg, control, out, units=units, labels=labels, progress=say)
            try:
                if latest_restart(out) is not None:
                    say(f"campaign: {name}: resuming from its last checkpoint")
                    dem.resume()
                else:
                    donor = pick_donor(plan, name, campaign_dir)
                    if donor is None:
                        say(f"campaign: {name}: starting from rest")
                        dem.start()
                    else:
                        say(f"campaign: {name}: continuing from the steady state of "
                            f"{donor[0]}")
                        dem.continue_from(donor[1], donor=donor[0])
                result = dem.run().to_dict()
            finally:
                dem.close()
            store_result(results, name, result)
            finished.append(name)
            say(f"campaign: {name} done ({'steady' if result['steady'] else 'not steady'}, "
                f"{result['stop_reason']}); stored in {results / (name + '.json')}")
    except KeyboardInterrupt:
        say(f"campaign: interrupted; go on with: pillarflow dem campaign resume --dir "
            f"{campaign_dir}")
        raise
    finally:
        (campaign_dir / CURRENT_FILE).unlink(missing_ok=True)
        if in_main:
            signal.signal(signal.SIGTERM, old)
        lock.release()
    return finished


def _is_main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _utc() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def _hm(seconds: float | None) -> str:
    if seconds is None or not math.isfinite(float(seconds)):
        return "?"
    s = float(seconds)
    return f"{int(s // 3600)} h {int(s % 3600 // 60):02d} min" if s >= 3600 else \
        f"{s / 60:.0f} min"


# ------------------------------------------------------------- stiff vs soft contacts
#: what a stiff–soft pair must share (result keys; the contacts but k_n)
_PAIR_KEYS = ("theta_deg", "chi_per_cm2", "n_pillars", "arrangement", "orientation_deg",
              "cell_x_over_d")
_COMPARED = (("U_reduced", "U_reduced_stderr"), ("h_over_d", "h_over_d_stderr"),
             ("F_pillar_N", "F_pillar_N_stderr"), ("forest_share", "forest_share_stderr"))


def _pair_key(r: Mapping[str, Any]) -> str:
    c = dict(r.get("contact") or {})
    c.pop("kn", None)
    doc = {k: r.get(k) for k in _PAIR_KEYS}
    doc["arrangement"] = doc["arrangement"] or "lattice"
    doc["orientation_deg"] = float(doc["orientation_deg"] or 0.0)
    doc["seed"] = r.get("seed", 1) if doc["arrangement"] == "random" else None
    doc["n_grains"] = r.get("n_grains")  # same cell and fill: the same grains
    return json.dumps({**doc, "contact": c}, sort_keys=True, default=str)


def compare_stiffness(results: Sequence[Mapping[str, Any]], names: Sequence[str]
                      ) -> list[dict[str, Any]]:
    """Stiff–soft pairs among ``results``: the same cell, slope and contacts but k_n.

    For each pair and quantity (U, h, force per pillar, forest share): both values, the
    difference soft − stiff and its 95 % bound 1.96 √(σ_stiff² + σ_soft²) from the runs'
    block standard errors (a run without one — stored before they existed — is given the
    other's: ``assumed_error``), and ``agree`` = |Δ| ≤ that bound. Pairs are reported
    whatever the runs' steadiness, which is listed (a comparison of unsteady runs tells
    little).
    """
    by: dict[str, list[int]] = {}
    for i, r in enumerate(results):
        if (r.get("contact") or {}).get("kn") is None:
            continue
        by.setdefault(_pair_key(r), []).append(i)
    rows = []
    for idx in by.values():
        kns = {float(results[i]["contact"]["kn"]) for i in idx}
        if len(kns) < 2:
            continue
        stiff = max(idx, key=lambda i: float(results[i]["contact"]["kn"]))
        for soft in (i for i in idx if float(results[i]["contact"]["kn"]) < max(kns)):
            a, b = results[stiff], results[soft]
            row: dict[str, Any] = {
                "stiff": names[stiff], "soft": names[soft], "theta_deg": a["theta_deg"],
                "chi_per_cm2": a["chi_per_cm2"], "kn_stiff": a["contact"]["kn"],
                "kn_soft": b["contact"]["kn"], "steady": [bool(a.get("steady")),
                                                          bool(b.get("steady"))],
                "quantities": {}}
            for key, err in _COMPARED:
                if a.get(key) is None or b.get(key) is None:
                    continue
                ea, eb = a.get(err), b.get(err)
                assumed = ea is None or eb is None
                ea = eb if ea is None else ea
                eb = ea if eb is None else eb
                diff = float(b[key]) - float(a[key])
                bound = (1.96 * math.hypot(float(ea), float(eb)) if ea is not None
                         else math.nan)
                row["quantities"][key] = {
                    "stiff": float(a[key]), "soft": float(b[key]), "diff": diff,
                    "rel_diff": diff / float(a[key]) if float(a[key]) else math.nan,
                    "bound95": bound, "agree": bool(abs(diff) <= bound),
                    "assumed_error": assumed}
            rows.append(row)
    return rows


def compare_lines(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The text of :func:`compare_stiffness`."""
    if not rows:
        return ["no stiff-soft pairs among the runs given"]
    lines = []
    for r in rows:
        lines.append(f"theta = {r['theta_deg']:g} deg, chi = {r['chi_per_cm2']:g}: "
                     f"{r['stiff']} (k_n {r['kn_stiff']:g}) vs {r['soft']} "
                     f"(k_n {r['kn_soft']:g}); steady: {r['steady'][0]}, {r['steady'][1]}")
        for key, q in r["quantities"].items():
            lines.append(f"  {key:14s} {q['stiff']:.4g} -> {q['soft']:.4g}: "
                         f"{100 * q['rel_diff']:+.1f} % (|diff| {abs(q['diff']):.3g} vs 95 % "
                         f"bound {q['bound95']:.3g}"
                         f"{', error assumed' if q['assumed_error'] else ''}"
                         f"): {'agree' if q['agree'] else 'DIFFER'}")
    return lines
