"""The stored DEM campaign: plan, donors for continuation, status, and a tiny real run."""

import json
import math

import numpy as np
import pytest

from pillarflow.cli import main
from pillarflow.dem import campaign
from pillarflow.dem.campaign import CampaignRun
from pillarflow.dem.launch import cell_point, scaled_chunk_steps, scaled_time_step
from pillarflow.errors import DataFormatError, ParameterError


def _tiny(theta, group="t", kn=campaign.SOFT_KN, seed=1):
    return CampaignRun(group, theta, 2.0, 0.0, bare_cell_d=6.0, normal_stiffness=kn,
                       restitution=0.75, rolling_friction=0.1, seed=seed)


def _plan(tmp_path, runs, max_time=1.0):
    return campaign.make_plan(runs, results_dir=tmp_path / "results", max_time=max_time)


def _finish(cdir, name, *, stop_reason="steady", step=5000, restart=True):
    """A finished run as the driver leaves it: result.json and its final checkpoint."""
    d = cdir / name
    d.mkdir(parents=True, exist_ok=True)
    (d / "result.json").write_text(json.dumps({"stop_reason": stop_reason,
                                               "steady": stop_reason != "max_steps",
                                               "steps": step, "wall_s": 10.0,
                                               "atom_steps_per_s": 1.0e6}))
    if restart:
        (d / f"restart.{step:010d}").write_text("x")
        (d / f"restart.{step:010d}.json").write_text("{}")


def test_time_step_scales_with_the_contact_time():
    # t_c = π sqrt(m_eff/k_n): k_n four times softer -> dt twice as long, chunks half as
    # many steps (0.1 sqrt(d/g) each), settling and checkpoints the same duration
    assert scaled_time_step(2e5) == pytest.approx(1e-4)
    assert scaled_time_step(5e4) == pytest.approx(2e-4)
    t_c = math.pi * math.sqrt(0.5 / 5e4)
    assert t_c / scaled_time_step(5e4) == pytest.approx(50 * 0.9934, rel=1e-3)
    assert scaled_chunk_steps(2e-4) == 500
    kw = _tiny(30.0).cell() | {"max_steps": 200_000}
    cfg, ctl, _ = cell_point(**kw)
    assert cfg.dt == pytest.approx(2e-4) and cfg.contact.kn == 5e4
    assert ctl.chunk_steps == 500 and ctl.settle_steps == 30_000
    assert ctl.checkpoint_every == 50_000
    with pytest.raises(ParameterError, match="normal_stiffness"):
        scaled_time_step(-1.0)


def test_plan_is_stored_once_and_read_back(tmp_path):
    plan = _plan(tmp_path, [_tiny(25.0), _tiny(30.0)])
    assert [e["cell"]["max_steps"] for e in plan["runs"]] == [5000, 5000]  # 1 sqrt(d/g)/dt
    campaign.write_plan(tmp_path / "c", plan)
    assert campaign.read_plan(tmp_path / "c")["runs"] == plan["runs"]
    with pytest.raises(ParameterError, match="already holds a plan"):
        campaign.write_plan(tmp_path / "c", plan)
    with pytest.raises(ParameterError, match="no campaign plan"):
        campaign.read_plan(tmp_path / "nothing")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**plan, "runs": [{"name": "x"}]}))
    with pytest.raises(DataFormatError, match="has no"):
        campaign.read_plan_file(bad)
    with pytest.raises(ParameterError, match="twice"):
        _plan(tmp_path, [_tiny(25.0), _tiny(25.0)])


def test_default_campaign_names_are_distinct_and_first_the_contacts():
    names = [r.name for r in campaign.DEFAULT_CAMPAIGN]
    assert len(set(names)) == len(names)
    first = campaign.DEFAULT_CAMPAIGN[:2]
    assert [(r.group, r.theta_deg, r.restitution) for r in first] == [
        ("contacts", 27.0, 0.75), ("contacts", 31.0, 0.75)]


def test_continuation_picks_the_nearest_finished_steady_run_of_the_same_cell(tmp_path):
    runs = [_tiny(25.0), _tiny(29.0), _tiny(33.0), _tiny(31.0),
            _tiny(30.5, kn=campaign.STIFF_KN), _tiny(32.0, seed=2), _tiny(34.0)]
    plan = _plan(tmp_path, runs)
    cdir = tmp_path / "c"
    names = [e["name"] for e in plan["runs"]]
    assert campaign.pick_donor(plan, names[3], cdir) is None  # nothing finished
    _finish(cdir, names[0])                      # 25°
    _finish(cdir, names[1], stop_reason="max_steps")  # 29°, cut by the step limit
    _finish(cdir, names[4])                      # 30.5°, but stiff contacts
    _finish(cdir, names[5])                      # 32°, other seed (other grains)
    name, restart = campaign.pick_donor(plan, names[3], cdir)  # for 31°
    assert name == names[0] and restart.name == "restart.0000005000"
    _finish(cdir, names[2])                      # 33°: 2° away beats 25° (6° away)
    assert campaign.pick_donor(plan, names[3], cdir)[0] == names[2]
    _finish(cdir, names[6], restart=False)       # 34° without its restart: unusable
    assert campaign.pick_donor(plan, names[6], cdir)[0] == names[2]
    _finish(cdir, names[3], stop_reason="arrested")  # an arrested layer is no donor
    assert campaign.pick_donor(plan, names[2], cdir)[0] == names[0]


def test_status_counts_and_estimates(tmp_path, capsys):
    plan = _plan(tmp_path, [_tiny(25.0), _tiny(29.0), _tiny(33.0)], max_time=100.0)
    cdir = tmp_path / "c"
    campaign.write_plan(cdir, plan)
    names = [e["name"] for e in plan["runs"]]
    _finish(cdir, names[0])
    part = cdir / names[1]
    part.mkdir()
    (part / "restart.0000100000").write_text("x")
    (part / "restart.0000100000.json").write_text("{}")
    st = campaign.campaign_status(cdir)
    assert st["counts"] == {"done": 1, "running": 0, "partial": 1, "pending": 1}
    by = {r["name"]: r for r in st["runs"]}
    assert by[names[1]]["steps"] == 100_000
    # speed from the finished run (1e6 atom-steps/s); continued runs are planned at 60 sqrt(d/g)
    n = plan["runs"][1]["n_grains"]
    assert by[names[1]]["remaining_wall_s"] == pytest.approx(n * (300_000 - 100_000) / 1e6)
    assert by[names[2]]["estimated_steps"] == 300_000
    # a run begun from rest (its config.json says no continued_from) is estimated as one,
    # 150 sqrt(d/g), here capped by its max_steps of 100 sqrt(d/g)
    (part / "config.json").write_text(json.dumps({"config": {}}))
    again = {r["name"]: r for r in campaign.campaign_status(cdir)["runs"]}
    assert again[names[1]]["estimated_steps"] == 500_000
    assert again[names[1]]["remaining_wall_s"] == pytest.approx(n * 400_000 / 1e6)
    (part / "config.json").unlink()
    assert st["remaining_wall_s"] == pytest.approx(
        (n * 200_000 + plan["runs"][2]["n_grains"] * 300_000) / 1e6)
    assert main(["dem", "campaign", "status", "--dir", str(cdir), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["counts"]["done"] == 1 and doc["driver"] is None
    assert main(["dem", "campaign", "status", "--dir", str(cdir)]) == 0
    text = capsys.readouterr().out
    assert "1 done, 0 running, 1 partial, 1 pending" in text and "core-hours" in text
    assert main(["dem", "campaign", "status", "--dir", str(tmp_path / "none")]) == 2


def test_status_sees_a_running_driver(tmp_path):
    from pillarflow._fs import DirectoryLock

    plan = _plan(tmp_path, [_tiny(25.0)])
    cdir = tmp_path / "c"
    campaign.write_plan(cdir, plan)
    (cdir / campaign.CURRENT_FILE).write_text(json.dumps({"name": plan["runs"][0]["name"],
                                                          "pid": 1}))
    with DirectoryLock(cdir):
        st = campaign.campaign_status(cdir)
    assert st["counts"]["running"] == 1 and st["driver"]["pid"] == 1
    st = campaign.campaign_status(cdir)
    assert st["counts"]["pending"] == 1  # lock released
    # nothing measured in this campaign: the first campaign's median, times the measured
    # soft/stiff ratio for these soft contacts
    from pillarflow.dem.calibrate import MEASURED_ATOM_STEPS_PER_S

    e = plan["runs"][0]
    speed = MEASURED_ATOM_STEPS_PER_S[0.1][1] * campaign.SOFT_SPEED_RATIO
    assert st["runs"][0]["remaining_wall_s"] == pytest.approx(
        e["n_grains"] * e["cell"]["max_steps"] / speed)


def test_tiny_campaign_runs_stores_and_resumes(tmp_path, capsys, needs_lammps):
    plan = _plan(tmp_path, [_tiny(25.0), _tiny(30.0)])
    pfile = tmp_path / "plan.json"
    pfile.write_text(json.dumps(plan))
    cdir, res = tmp_path / "c", tmp_path / "results"
    argv = ["dem", "campaign", "run", "--plan-file", str(pfile), "--dir", str(cdir),
            "--results-dir", str(res), "--max-runs", "1"]
    assert main(argv) == 0
    names = [e["name"] for e in plan["runs"]]
    assert (res / f"{names[0]}.json").exists() and not (res / f"{names[1]}.json").exists()
    assert main(argv) == 2  # a plan is stored: run refuses, resume goes on
    assert "resume" in capsys.readouterr().err
    assert main(["dem", "campaign", "resume", "--dir", str(cdir), "--results-dir",
                 str(res)]) == 0
    doc = json.loads((res / f"{names[1]}.json").read_text())
    assert doc["steps"] == 5000 and doc["campaign_run"] == names[1]
    assert doc["contact"]["kn"] == campaign.SOFT_KN
    assert {"U_reduced_stderr", "forest_share", "h_over_d_stderr"} <= set(doc)
    # neither tiny run is steady (far too short): the second started from rest
    assert "continued_from" not in doc
    st = campaign.campaign_status(cdir)
    assert st["counts"]["done"] == 2 and st["remaining_wall_s"] == 0
    assert not (cdir / campaign.CURRENT_FILE).exists()


def test_continuation_starts_from_the_donors_state(tmp_path, needs_lammps):
    from pillarflow.dem.runner import DemRun, RunControl, latest_restart

    ctl = RunControl(chunk_steps=500, settle_steps=1000, window_chunks=5, min_chunks=5,
                     sample_chunks=100, max_steps=2000, checkpoint_every=1000,
                     progress_every=0)
    cfg25, _, _ = cell_point(**(_tiny(25.0).cell() | {"max_steps": 2000}))
    cfg30, _, _ = cell_point(**(_tiny(30.0).cell() | {"max_steps": 2000}))
    donor = DemRun(cfg25, ctl, tmp_path / "a", progress=None)
    donor.start()
    donor.run()
    x_end = donor.positions()
    donor.close()
    run = DemRun(cfg30, ctl, tmp_path / "b", progress=None)
    run.continue_from(latest_restart(tmp_path / "a"), donor="a")
    try:
        assert run.steps == 0 and run.history.step == [] and run.history.tilted
        assert run.lmp.extract_global("nghost") > 0
        np.testing.assert_allclose(run.positions(), x_end, atol=1e-12)
        assert f"{math.sin(math.radians(30.0)):.12g} 0" in (tmp_path / "b" / "in.lmp"
                                                            ).read_text()
        res = run.run()
    finally:
        run.close()
    assert res["steps"] == 2000 and res["continued_from"] == "a"
    assert res["theta_deg"] == 30.0
    assert json.loads((tmp_path / "b" / "config.json").read_text())["continued_from"] == "a"


def test_compare_stiffness_pairs_runs_that_differ_only_in_kn(tmp_path, capsys):
    contact = {"normal_model": "hooke", "restitution": 0.75, "friction": 0.5,
               "rolling_friction": 0.1}
    base = {"theta_deg": 29.0, "chi_per_cm2": 0.0, "n_pillars": 0, "n_grains": 1633,
            "cell_x_over_d": 12.0, "steady": True}
    stiff = dict(base, contact=dict(contact, kn=2e5), U_reduced=2.0, h_over_d=11.0)
    soft = dict(base, contact=dict(contact, kn=5e4), U_reduced=2.1, U_reduced_stderr=0.05,
                h_over_d=11.5, h_over_d_stderr=0.1)
    other = dict(soft, theta_deg=31.0)                     # another slope: no pair
    other_e = dict(soft, contact=dict(contact, kn=5e4, restitution=0.6))  # other contacts
    rows = campaign.compare_stiffness([stiff, soft, other, other_e], ["a", "b", "c", "d"])
    assert len(rows) == 1 and (rows[0]["stiff"], rows[0]["soft"]) == ("a", "b")
    q = rows[0]["quantities"]
    # the stiff run has no stored error: the soft run's is assumed for both
    assert q["U_reduced"]["bound95"] == pytest.approx(1.96 * math.hypot(0.05, 0.05))
    assert q["U_reduced"]["agree"] and q["U_reduced"]["assumed_error"]
    assert q["U_reduced"]["rel_diff"] == pytest.approx(0.05)
    assert not q["h_over_d"]["agree"]  # 0.5 d apart, bound 0.28 d
    files = []
    for name, r in (("a", stiff), ("b", soft)):
        files.append(tmp_path / f"{name}.json")
        files[-1].write_text(json.dumps(r))
    assert main(["dem", "campaign", "compare", "--runs", *map(str, files)]) == 0
    out = capsys.readouterr().out
    assert "agree" in out and "DIFFER" in out


def test_bad_campaign_input_is_one_line_and_exit_2(tmp_path, capsys):
    argv = ["dem", "run", "--theta-deg", "28", "--h-over-d", "2", "--chi-per-cm2", "0",
            "--normal-stiffness", "-1", "--out", str(tmp_path / "unused")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "normal_stiffness = -1.0" in err and "0 < normal_stiffness" in err
    assert main(["dem", "campaign", "resume", "--dir", str(tmp_path / "none")]) == 2
    assert "no campaign plan" in capsys.readouterr().err
    assert main(["dem", "campaign", "run", "--dir", str(tmp_path), "--max-runs", "0"]) == 2
    assert "--max-runs = 0" in capsys.readouterr().err


def test_a_run_stored_in_an_earlier_session_is_not_redone(tmp_path):
    """A fresh checkout has the stored results (docs/data/dem_campaign/issue26) but no run
    directories: the run stored there counts as done and the driver skips it."""
    plan = _plan(tmp_path, [_tiny(25.0), _tiny(29.0)], max_time=100.0)
    cdir = tmp_path / "c"
    campaign.write_plan(cdir, plan)
    names = [e["name"] for e in plan["runs"]]
    results = tmp_path / "results"
    results.mkdir()
    (results / f"{names[0]}.json").write_text(json.dumps(
        {"stop_reason": "max_steps", "steady": False, "steps": 5000, "wall_s": 10.0,
         "atom_steps_per_s": 1.0e6}))
    st = campaign.campaign_status(cdir)
    assert st["counts"] == {"done": 1, "running": 0, "partial": 0, "pending": 1}
    assert campaign.run_campaign(cdir, max_runs=0) == []  # nothing worked on, nothing redone
    assert not (cdir / names[0]).exists()
