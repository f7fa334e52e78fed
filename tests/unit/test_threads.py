"""The kernels' thread policy (:mod:`pillarflow._threads`) and ``--threads`` (issue 25)."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

from pillarflow import _threads
from pillarflow.errors import ParameterError


def _fake_queue(monkeypatch, readings, cores=2, cpu_count=2):
    it = iter(readings)
    monkeypatch.setattr(_threads, "_run_queue", lambda: next(it))
    monkeypatch.setattr(_threads, "available_cores", lambda: cores)
    monkeypatch.setattr(_threads.os, "cpu_count", lambda: cpu_count)
    monkeypatch.setattr(_threads.time, "sleep", lambda s: None)
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)


@pytest.mark.parametrize(("readings", "busy", "threads"), [
    ([1, 1, 1, 1, 1], 0.0, 2),     # only this process runs: both cores
    ([2, 1, 2, 2, 1], 1.0, 1),     # one other task: one core left
    ([3, 9, 3, 1, 3], 2.0, 1),     # two competitors (a spike and a dip do not count)
    ([15, 14, 16, 15, 15], 14.0, 1),
])
def test_default_is_the_cores_not_busy(monkeypatch, readings, busy, threads):
    _fake_queue(monkeypatch, readings)
    assert _threads.busy_cores() == busy
    _fake_queue(monkeypatch, readings)
    assert _threads.default_threads() == threads


def test_run_queue_scaled_to_this_process_share(monkeypatch):
    # 4 other tasks on a 16-CPU machine, 4 of them ours: about one of our cores is busy
    _fake_queue(monkeypatch, [5] * 5, cores=4, cpu_count=16)
    assert _threads.busy_cores() == pytest.approx(1.0)
    _fake_queue(monkeypatch, [5] * 5, cores=4, cpu_count=16)
    assert _threads.default_threads() == 3


def test_no_proc_loadavg_falls_back_to_load_average(monkeypatch):
    monkeypatch.setattr(_threads, "_run_queue", lambda: None)
    monkeypatch.setattr(_threads, "available_cores", lambda: 2)
    monkeypatch.setattr(_threads.os, "cpu_count", lambda: 2)
    monkeypatch.setattr(_threads.os, "getloadavg", lambda: (0.6, 0.0, 0.0))
    assert _threads.busy_cores() == pytest.approx(0.6)


def test_user_numba_num_threads_is_the_default(monkeypatch):
    _fake_queue(monkeypatch, [1] * 5)
    monkeypatch.setenv("NUMBA_NUM_THREADS", "1")
    assert _threads.default_threads() == 1
    monkeypatch.setenv("NUMBA_NUM_THREADS", "64")  # capped at the cores
    assert _threads.default_threads() == 2


@pytest.mark.parametrize("bad", [0, -1, 10**6, True, 1.5, "2"])
def test_check_threads_refuses_with_the_range(bad):
    with pytest.raises(ParameterError, match=r"--threads = .* valid range: 1 <= --threads"):
        _threads.check_threads(bad)


def test_check_threads_accepts_every_core():
    cores = _threads.available_cores()
    assert _threads.check_threads(1) == 1
    assert _threads.check_threads(cores) == cores


def test_real_competitors_make_the_default_one_thread(monkeypatch):
    """As many CPU-bound processes as cores: the run queue sees them at once."""
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    cores = _threads.available_cores()
    spin = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
            for _ in range(cores)]
    try:
        time.sleep(0.5)
        assert _threads.busy_cores() >= cores - 0.5
        assert _threads.default_threads() == 1
    finally:
        for p in spin:
            p.kill()
            p.wait()


def test_apply_threads_sizes_the_pool_and_sets_the_wait_policy():
    code = (
        "import os\n"
        "os.environ.pop('OMP_WAIT_POLICY', None)\n"
        "from pillarflow._threads import apply_threads\n"
        "n = apply_threads(1)\n"
        "import numba, numpy as np\n"
        "@numba.njit(parallel=True)\n"
        "def f(a):\n"
        "    s = 0.0\n"
        "    for i in numba.prange(a.size):\n"
        "        s += a[i]\n"
        "    return s\n"
        "assert f(np.ones(1000)) == 1000.0\n"
        "from numba.np.ufunc import parallel\n"
        "print(n, numba.get_num_threads(), parallel.NUM_THREADS, os.environ['OMP_WAIT_POLICY'])\n"
    )
    env = {k: v for k, v in __import__("os").environ.items() if k != "NUMBA_NUM_THREADS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["1", "1", "1", "PASSIVE"]


KERNEL_COMMANDS = [
    ["simulate", "lab", "--theta-deg", "29.5"],
    ["simulate", "terrain", "--demo", "--out", "unused"],
    ["reproduce", "--quick", "--out", "unused"],
    ["ensemble", "--scenario", "steady", "--members", "4", "--seed", "1", "--out", "unused"],
    ["design", "map", "--dem", "unused.asc", "--out", "unused", "--h-m", "1",
     "--target-ratio", "0.5"],
]


@pytest.mark.parametrize("argv", KERNEL_COMMANDS, ids=lambda a: " ".join(a[:2]))
def test_every_kernel_command_has_threads(argv):
    from pillarflow.cli import build_parser

    args, extra = build_parser().parse_known_args([*argv, "--threads", "2"])
    assert not extra and args.threads == 2


def test_cli_threads_out_of_range_is_one_line(tmp_path):
    out = subprocess.run([sys.executable, "-m", "pillarflow.cli", "simulate", "lab",
                          "--theta-deg", "29.5", "--threads", "0"],
                         capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "--threads = 0 is out of range" in lines[0], out.stderr


def test_cli_reports_the_threads_in_json(tmp_path, monkeypatch, capsys):
    """--threads reaches the policy and the JSON; the run itself is a stand-in (a terrain
    run compiles for minutes on a loaded machine; the pool's size is checked above)."""
    import types

    from pillarflow.cli import main

    asked = []

    def fake_apply(n=None):
        asked.append(n)
        return _threads.check_threads(n) if n is not None else 1

    def fake_run_case(case, out, **kw):
        return types.SimpleNamespace(summary={"runout_m": 1.0})

    monkeypatch.setattr(_threads, "apply_threads", fake_apply)
    monkeypatch.setattr("pillarflow.terrain.pipeline.run_case", fake_run_case)
    argv = ["simulate", "terrain", "--demo", "--out", str(tmp_path / "run"), "--json"]
    assert main([*argv, "--threads", "1"]) == 0
    assert json.loads(capsys.readouterr().out)["threads"] == 1
    assert main(argv) == 0  # the default policy's count, applied and reported
    assert len(asked) == 2 and 1 <= asked[1] <= _threads.available_cores()
    assert json.loads(capsys.readouterr().out)["threads"] == asked[1]
