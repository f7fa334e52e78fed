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
    # progress lines ("ensemble: 200/400000 members ...") may precede the interrupt; what
    # Ctrl-C adds must be one line, and nothing from the workers (no traceback)
    lines = [ln for ln in res.stderr.splitlines()
             if ln.strip() and not ln.startswith("ensemble: ")]
    assert lines == ["pillarflow ensemble: interrupted"], res.stderr[-3000:]
    assert "Traceback" not in res.stderr, res.stderr[-3000:]


# the child takes a second to end after SIGINT, as mpiexec does while it stops its ranks
# (subprocess.run waited 0.25 s, then left it unreaped)
CHILD_SCRIPT = """
import sys, warnings
warnings.simplefilter("always")  # a ResourceWarning at exit would be printed
from pillarflow.dem.launch import run_child
pidfile = sys.argv[1]
try:
    run_child([sys.executable, "-c",
               "import os, signal, sys, time; "
               "signal.signal(signal.SIGINT, lambda *a: (time.sleep(1.0), os._exit(1))); "
               "open(sys.argv[1], 'w').write(str(os.getpid())); time.sleep(120)", pidfile],
              grace_s=5.0)
except KeyboardInterrupt:
    print("interrupted", file=sys.stderr)
    sys.exit(130)
"""


def test_ctrl_c_stops_and_reaps_the_mpi_child(tmp_path):
    """dem run --np N: mpiexec is a child; Ctrl-C must not leave it running (it did:
    ``ResourceWarning: subprocess ... is still running``)."""
    pidfile = tmp_path / "child.pid"
    cmd = [sys.executable, "-X", "dev", "-c", CHILD_SCRIPT, str(pidfile)]
    res = _interrupt_group(cmd, lambda: pidfile.is_file() and pidfile.read_text() != "",
                           timeout_s=60)
    assert res.returncode == 130, res.stderr
    assert "ResourceWarning" not in res.stderr and "still running" not in res.stderr
    assert res.stderr.strip().splitlines() == ["interrupted"], res.stderr
    child = int(pidfile.read_text())
    with pytest.raises(ProcessLookupError):  # reaped, not a zombie nor alive
        os.kill(child, 0)


def test_a_child_ignoring_sigint_and_sigterm_is_killed_after_the_grace(tmp_path):
    pidfile = tmp_path / "child.pid"
    stubborn = ("import os, signal, sys, time; signal.signal(signal.SIGINT, signal.SIG_IGN); "
                "signal.signal(signal.SIGTERM, signal.SIG_IGN); "
                "open(sys.argv[1], 'w').write(str(os.getpid())); time.sleep(120)")
    script = CHILD_SCRIPT.replace('''"import os, signal, sys, time; "
               "signal.signal(signal.SIGINT, lambda *a: (time.sleep(1.0), os._exit(1))); "
               "open(sys.argv[1], 'w').write(str(os.getpid())); time.sleep(120)"''',
                                  repr(stubborn)).replace("grace_s=5.0", "grace_s=1.0")
    assert repr(stubborn) in script
    t0 = time.time()
    res = _interrupt_group([sys.executable, "-X", "dev", "-c", script, str(pidfile)],
                           lambda: pidfile.is_file() and pidfile.read_text() != "",
                           timeout_s=60)
    assert res.returncode == 130 and time.time() - t0 < 60, res.stderr
    assert "ResourceWarning" not in res.stderr
    with pytest.raises(ProcessLookupError):
        os.kill(int(pidfile.read_text()), 0)
