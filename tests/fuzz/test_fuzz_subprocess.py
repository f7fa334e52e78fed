"""A few real processes: the console entry point, an unwritable home, a JSON pipe.

Most fuzz cases run in-process for speed; these check what only a real process shows: the
interpreter's own output on exit, import-time warnings, and numba's cache when neither the
package directory nor ``HOME`` is writable.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys


def _run(args, env=None, timeout=120):
    full = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    full.update(env or {})
    return subprocess.run([sys.executable, "-m", "pillarflow.cli", *args], env=full,
                          capture_output=True, text=True, timeout=timeout)


def test_refusal_is_one_line_from_a_real_process():
    p = _run(["simulate", "lab", "--theta-deg", "29_5", "--json"])
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and ": error: " in lines[0], p.stderr
    assert p.stdout == ""


def test_json_document_alone_on_stdout():
    p = _run(["predict", "--theta-deg", "29.5", "--h-over-d", "5,10", "--json"])
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    assert len(doc["Q_tilde"]) == 2


def test_unwritable_home_and_package_dir_fall_back_with_one_warning(tmp_path):
    # HOME under /proc cannot be created, even by root; the locator list leaves out the
    # cache beside the package, as for a read-only installation
    env = {"HOME": "/proc/pillarflow-no-home", "NUMBA_CACHE_LOCATOR_CLASSES":
           "UserWideCacheLocator"}
    p = _run(["predict", "--theta-deg", "29.5", "--h-over-d", "10", "--json"], env=env,
             timeout=300)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["state"] == "steady"
    warn = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(warn) == 1 and "numba" in warn[0] and "Warning" in warn[0], p.stderr
