"""Execution: serial = 1 worker = 2 workers; kill and resume; failures; bad backends."""

import json
import time

import numpy as np
import pytest
from ensemble_synthetic import NX, SyntheticField

from pillarflow.ensemble import run_ensemble
from pillarflow.ensemble.execute import chunk_size_for, open_backend
from pillarflow.ensemble.members import SteadyScenario
from pillarflow.errors import OutputError, ParameterError

VARY = ["a=0.5:60", "w=20:60", "x_c=40:120"]


class Stop(Exception):
    pass


def _maps(res):
    return {k: v.copy() for k, v in res.probability.items()}, res.values


def _same(r1, r2):
    p1, v1 = _maps(r1)
    p2, v2 = _maps(r2)
    assert p1.keys() == p2.keys()
    for k in p1:
        assert np.array_equal(p1[k], p2[k])
    assert v1 == v2


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial") / "ens"
    return run_ensemble(SyntheticField(), members=24, seed=5, vary=VARY, out=out, workers=0,
                        progress=None, report=False), out


def test_one_and_two_workers_give_the_serial_maps(serial, tmp_path):
    ref, _ = serial
    assert ref.members_done == 24 and ref.members_failed == 0
    for w in (1, 2):
        res = run_ensemble(SyntheticField(), members=24, seed=5, vary=VARY,
                           out=tmp_path / f"w{w}", workers=w, processes=False, progress=None,
                           report=False)
        assert res.workers == w
        _same(ref, res)
    other = run_ensemble(SyntheticField(), members=24, seed=6, vary=VARY, workers=0,
                         progress=None)
    assert not np.array_equal(other.probability["pressure_gt_1kPa"],
                              ref.probability["pressure_gt_1kPa"])


def test_killed_ensemble_resumes_to_identical_results(serial, tmp_path):
    ref, ref_out = serial
    out = tmp_path / "killed"

    def stop_after_9(done, failed, total):
        if done >= 9:
            raise Stop

    with pytest.raises(Stop):
        run_ensemble(SyntheticField(), members=24, seed=5, vary=VARY, out=out, workers=2,
                     processes=False, progress=None, on_progress=stop_after_9)
    cached = sorted(p.name for p in (out / "members").iterdir() if p.name.startswith("chunk"))
    assert 9 <= len(cached) < 24
    ran = []
    res = run_ensemble(SyntheticField(), members=24, seed=5, vary=VARY, out=out, workers=1,
                       processes=False, progress=None, report=False,
                       on_progress=lambda d, f, t: ran.append(d))
    _same(ref, res)
    assert (out / "members.csv").read_text() == (ref_out / "members.csv").read_text()
    for name in ("probability_pressure_gt_1kPa.asc",):
        assert (out / name).read_text() == (ref_out / name).read_text()


def test_failed_member_is_recorded_and_the_ensemble_goes_on(tmp_path):
    res = run_ensemble(SyntheticField(fail_above_a=45.0), members=30, seed=2, vary=VARY,
                       out=tmp_path / "f", workers=0, progress=None, report=False)
    assert res.members_failed > 0 and res.members_done + res.members_failed == 30
    fails = json.loads((tmp_path / "f" / "failures.json").read_text())
    assert len(fails) == res.members_failed
    assert all(f["inputs"]["a"] > 45.0 and "too large" in f["error"] for f in fails)
    # the maps use the done members only
    assert res.scalars["runout_m"]["n"] == res.members_done


def test_probability_map_matches_the_closed_form(tmp_path):
    # a ~ U(lo, hi), field a g(x) with g fixed: P(a g > t) = (hi - t/g)/(hi - lo) clipped
    lo, hi, n = 0.5, 60.0, 400
    res = run_ensemble(SyntheticField(), members=n, seed=9, vary=[f"a={lo}:{hi}"],
                       workers=0, progress=None)
    x = (np.arange(NX) + 0.5) * 10.0
    g = np.exp(-((x - 80.0) / 40.0) ** 2)
    for lab, t in (("pressure_gt_1kPa", 1.0), ("pressure_gt_30kPa", 30.0)):
        exact = np.clip((hi - t / g) / (hi - lo), 0, 1)
        p = res.probability[lab][0]
        se = np.sqrt(exact * (1 - exact) / n)
        assert np.all(np.abs(p - exact) <= 4 * se + 1e-12)
        assert np.allclose(res.standard_error[lab][0], np.sqrt(p * (1 - p) / n))


def test_another_ensemble_in_out_is_refused_and_kept(serial, tmp_path):
    _, out = serial
    before = (out / "members.csv").read_text()
    with pytest.raises(OutputError, match="another ensemble"):
        run_ensemble(SyntheticField(), members=25, seed=5, vary=VARY, out=out, workers=0,
                     progress=None)
    assert (out / "members.csv").read_text() == before
    (tmp_path / "user.txt").write_text("mine")
    with pytest.raises(OutputError, match="not empty"):
        run_ensemble(SyntheticField(), members=3, seed=5, vary=VARY, out=tmp_path,
                     workers=0, progress=None)
    assert (tmp_path / "user.txt").read_text() == "mine"
    assert not (tmp_path / "manifest.json").exists()


def test_unreachable_scheduler_fails_fast_with_one_line():
    t0 = time.perf_counter()
    with pytest.raises(ParameterError) as exc:
        open_backend(scheduler="tcp://127.0.0.1:9", connect_timeout_s=1.0)
    assert time.perf_counter() - t0 < 8.0
    assert "no dask scheduler answered" in str(exc.value) and "\n" not in str(exc.value)
    with pytest.raises(ParameterError, match="neither an address"):
        open_backend(scheduler="/no/such/scheduler.json")
    with pytest.raises(ParameterError, match="workers"):
        open_backend(workers=-1)


def test_unknown_input_name_refused_before_running():
    with pytest.raises(ParameterError, match="not an input of the steady scenario"):
        run_ensemble("steady", members=3, seed=1, vary=["mu=0.1:0.2"], workers=0,
                     progress=None)


def test_small_members_are_batched():
    from pillarflow.ensemble.execute import TASK_MIN_S, TASK_TARGET_S

    cost = SteadyScenario.member_cost_s
    # a task holds at least TASK_MIN_S of work (dask's ~1-3 ms per task <= 2 %), at most
    # TASK_TARGET_S; a small ensemble is one task, not 8 tasks of 2 members
    assert TASK_MIN_S / cost <= chunk_size_for(SteadyScenario(), 100000) <= TASK_TARGET_S / cost
    assert chunk_size_for(SteadyScenario(), 16) >= 16
    assert chunk_size_for(SyntheticField(), 1000) == 1


def test_steady_ensemble_quantiles_match_a_direct_loop():
    from pillarflow import predict

    res = run_ensemble("steady", members=40, seed=4, vary=["theta_deg=28:31", "beta=1.3:1.7"],
                       workers=0, progress=None)
    s = res.run.sample
    q = [float(predict(s.values["theta_deg"][i], 10.0, 0.51, beta=s.values["beta"][i]).Q_tilde)
         for i in range(40)]
    assert res.values["Q_tilde"] == q
    assert res.scalars["Q_tilde"]["p50"] == pytest.approx(float(np.median(q)), rel=1e-12)


def test_probability_rasters_read_back_with_their_georeference(serial):
    import rasterio
    import xarray as xr

    res, out = serial
    p = res.probability["pressure_gt_1kPa"]
    with rasterio.open(out / "probability_pressure_gt_1kPa.tif") as src:
        assert np.allclose(src.read(1), p)
        assert src.transform.c == 1000.0 and src.transform.f == 5000.0
        assert src.transform.a == 10.0 and src.transform.e == -10.0
        assert src.crs.to_epsg() == 2056
    with rasterio.open(out / "probability_pressure_gt_1kPa.asc") as src:
        assert np.allclose(src.read(1), p, atol=1e-6)
    with xr.open_dataset(out / "ensemble_maps.nc", engine="h5netcdf") as ds:
        assert np.allclose(ds["probability_pressure_gt_30kPa"].values,
                           res.probability["pressure_gt_30kPa"])
        assert ds["peak_pressure_kPa_p50"].shape == p.shape
        assert ds.attrs["members_done"] == 24
    assert (out / "runout_m_cdf.csv").read_text().startswith("runout_m,cdf")


def test_steady_batch_equals_member_by_member_runs_and_failures():
    from pillarflow.ensemble.distributions import build_space

    s = SteadyScenario()
    smp = build_space(["theta_deg=20:40", "h_over_d=-1:30", "beta=-0.2:2", "cd=0:4",
                       "i0=0.1:1", "theta2_deg=21:40", "chi_scale=0:3"]).sample(400, 1)
    inputs = [smp.member(i) for i in range(400)]
    batch = s.run_batch(inputs)
    n_fail = 0
    for inp, got in zip(inputs, batch, strict=True):
        try:
            ref = s.run(inp)
        except Exception as exc:  # noqa: BLE001
            n_fail += 1
            assert isinstance(got, Exception) and str(got) == str(exc)
            continue
        assert not isinstance(got, Exception)
        assert np.array_equal(np.array(list(got.scalars.values())),
                              np.array(list(ref.scalars.values())), equal_nan=True)
    assert 20 < n_fail < 380  # both paths exercised


def test_existing_scheduler_by_address_and_by_file_gives_the_same_maps(serial, tmp_path):
    import logging

    from distributed import LocalCluster

    ref, _ = serial
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=None, silence_logs=logging.ERROR) as cluster:
        res = run_ensemble(SyntheticField(), members=24, seed=5, vary=VARY,
                           scheduler=cluster.scheduler_address, progress=None)
        _same(ref, res)
        assert res.workers == 2
        sched = tmp_path / "scheduler.json"
        sched.write_text(json.dumps({"address": cluster.scheduler_address}))
        res = run_ensemble(SyntheticField(), members=24, seed=5, vary=VARY,
                           scheduler=str(sched), progress=None)
        _same(ref, res)


def test_report_has_inputs_convergence_maps_and_failures(tmp_path):
    run_ensemble(SyntheticField(fail_above_a=55.0), members=40, seed=3, vary=VARY,
                 out=tmp_path / "r", workers=0, progress=None)
    html = (tmp_path / "r" / "report.html").read_text()
    for part in ("<h2>Inputs</h2>", "Convergence with N", "Probability maps",
                 "Failed members", "MC s.e. of mean", "uniform"):
        assert part in html
    assert html.count("data:image/png;base64,") == 4


def test_a_process_cluster_leaves_the_callers_environment_alone():
    """dask's nanny writes OMP_NUM_THREADS=1 (and more) into the parent's os.environ; numba
    then launched this process's pool with one thread and every later parallel kernel failed
    ("Cannot set NUMBA_NUM_THREADS ... once the threads have been launched"). The thread caps
    must reach the workers only."""
    import os

    from pillarflow.ensemble.execute import WORKER_THREAD_CAPS, open_backend

    before = dict(os.environ)
    backend = open_backend(workers=1, processes=True)
    try:
        assert dict(os.environ) == before
        env = backend.client.run(lambda: {k: os.environ.get(k) for k in WORKER_THREAD_CAPS})
        assert all(v == "1" for caps in env.values() for v in caps.values())
    finally:
        backend.close()
    assert dict(os.environ) == before


def test_packed_chunks_give_the_same_members_after_pickling():
    """What a dask worker receives (ChunkItems, pickled) unpacks to the very (index,
    inputs) pairs of the serial path, in order, values bit for bit."""
    import pickle

    from pillarflow.ensemble.distributions import build_space
    from pillarflow.ensemble.execute import chunks_of

    space = build_space(["theta_deg=28:31", "beta=1.3:1.7"])
    sample = space.sample(23, 3, "lhs")
    chunks = chunks_of(sample, 5)
    for c in range(len(chunks)):
        got = list(pickle.loads(pickle.dumps(chunks.packed(c))))
        assert got == chunks[c]
        assert [type(v) for _, d in got for v in d.values()] == \
            [type(v) for _, d in chunks[c] for v in d.values()]
    assert sum(len(chunks.packed(c)) for c in range(len(chunks))) == 23
