"""Ctrl-C: one line on stderr, exit status 130, no child left behind (issue 21).

Before, Ctrl-C on an ensemble printed a KeyboardInterrupt traceback from every dask worker
(~50 lines) before "interrupted": the terminal sends SIGINT to the whole foreground
process group, workers included. The test does what the terminal does (``killpg``).
"""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import time

import pytest

ENV = {**os.environ, "NUMBA_NUM_THREADS": "1"}


def _interrupt_group(cmd: list[str], ready, timeout_s: float = 240.0
                     ) -> subprocess.CompletedProcess:
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=ENV, start_new_session=True)
    deadline = time.time() + timeout_s
    while time.time() < deadline and proc.poll() is None and not ready():
        time.sleep(0.2)
    assert proc.poll() is None, proc.communicate()[1][-2000:]
    assert ready(), "the run did not start its work in time"
    os.killpg(proc.pid, signal.SIGINT)  # as the terminal does on Ctrl-C
    out, err = proc.communicate(timeout=120)
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


@pytest.mark.skipif(importlib.util.find_spec("distributed") is None,
                    reason="needs dask.distributed (the dist extra)")
def test_ctrl_c_on_an_ensemble_prints_one_line(tmp_path):
    out = tmp_path / "ens"
    cmd = [sys.executable, "-m", "pillarflow.cli", "ensemble", "--scenario", "steady",
           "--vary", "theta_deg=28:31", "--vary", "beta=1.3:1.7", "--members", "400000",
           "--chunk-size", "200", "--workers", "2", "--seed", "1", "--no-report",
           "--out", str(out)]

    def ready() -> bool:  # the workers run: the first chunks are cached
        members = out / "members"
        return members.is_dir() and len(list(members.iterdir())) >= 2

    res = _interrupt_group(cmd, ready)
    assert res.returncode == 130, res.stderr[-3000:]
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert lines == ["pillarflow ensemble: interrupted"], res.stderr[-3000:]
