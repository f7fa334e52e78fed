"""How many threads the numba kernels use: a default that never hurts, and ``--threads N``.

Why a policy at all: the parallel kernels (terrain, lab) enter a parallel region many times a
step and wait at its end for the slowest thread. On a machine whose cores run other work a
thread is often descheduled for a whole time slice (milliseconds) while the others wait; the
default of numba (one thread per core, GNU OpenMP spinning at barriers) was measured 8-14x
slower than one thread on 2 busy cores (issue 25). On free cores two threads pay off.

The default is therefore the number of cores *not busy*:

    threads = clamp(floor(cores - busy), 1, cores)

``cores``
    CPUs this process may run on: ``os.sched_getaffinity`` and a cgroup CPU quota
    (``/sys/fs/cgroup/cpu.max``), whichever is smaller.
``busy``
    other runnable tasks now: the median of :data:`SAMPLES` readings of the run-queue length
    in ``/proc/loadavg`` (4th field, ``running/total``), less this process, spread over
    :data:`SAMPLE_SPACING_S`, and scaled by ``cores / os.cpu_count()`` (the run queue counts
    every CPU). The run queue, not the 1-minute load average: competing work started seconds
    ago already counts, and a run of ours that ended seconds ago no longer does. Where
    ``/proc/loadavg`` cannot be read, ``os.getloadavg()[0]``.

A user's ``NUMBA_NUM_THREADS`` is kept as the default (capped at ``cores``): an explicit
choice. The wait policy: ``OMP_WAIT_POLICY=PASSIVE`` (threads sleep at barriers instead of
spinning) unless the user set it; it must be in the environment before numba loads its
threading layer (GNU OpenMP reads it once, when loaded), which happens at the first parallel
kernel: :func:`apply_threads` is called before any kernel runs. The layer itself is numba's
choice (``tbb``, else ``omp``, else ``workqueue``; ``NUMBA_THREADING_LAYER`` overrides it).
"""

from __future__ import annotations

import math
import os
import time

from .errors import ParameterError

SAMPLES = 5
"""Readings of the run queue for one decision."""

SAMPLE_SPACING_S = 0.005
"""Time between two readings [s] (the decision costs ~ 4 x this)."""

_APPLIED: dict[str, int] = {}


def available_cores() -> int:
    """CPUs this process may use: affinity mask and cgroup quota (at least 1)."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        n = os.cpu_count() or 1
    try:
        with open("/sys/fs/cgroup/cpu.max") as f:
            quota, period = f.read().split()[:2]
        if quota != "max":
            n = min(n, max(1, math.ceil(int(quota) / int(period))))
    except (OSError, ValueError):
        pass
    return max(1, n)


def _run_queue() -> int | None:
    """Runnable tasks now, this process included (``/proc/loadavg``), or None."""
    try:
        with open("/proc/loadavg") as f:
            return int(f.read().split()[3].split("/")[0])
    except (OSError, ValueError, IndexError):
        return None


def busy_cores(samples: int = SAMPLES, spacing_s: float = SAMPLE_SPACING_S) -> float:
    """Cores of this process's share that run other work now (see the module docstring)."""
    readings = []
    for k in range(samples):
        r = _run_queue()
        if r is None:
            break
        readings.append(r - 1)  # this process is running while it reads
        if k + 1 < samples:
            time.sleep(spacing_s)
    if readings:
        readings.sort()
        busy = float(readings[len(readings) // 2])
    else:
        try:
            busy = float(os.getloadavg()[0])
        except OSError:  # pragma: no cover
            busy = 0.0
    share = available_cores() / max(1, os.cpu_count() or 1)
    return max(0.0, busy * share)


def default_threads() -> int:
    """The default thread count: ``NUMBA_NUM_THREADS`` if the user set it, else the cores
    not busy (at least 1, at most :func:`available_cores`)."""
    cores = available_cores()
    env = os.environ.get("NUMBA_NUM_THREADS", "").strip()
    if env.isdigit() and int(env) >= 1:
        return min(int(env), cores)
    return max(1, min(cores, math.floor(cores - busy_cores() + 1e-9)))


def check_threads(n: object, what: str = "--threads") -> int:
    """``n`` as an int in ``1 <= n <= cores``; else ParameterError naming ``what``."""
    cores = available_cores()
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= cores:
        raise ParameterError(f"{what} = {n!r} is out of range; valid range: 1 <= {what} <= "
                             f"{cores} (the cores this process may use)")
    return n


def apply_threads(n: int | None = None) -> int:
    """Set the kernels' thread count (``None``: :func:`default_threads`); returns it.

    Before numba's pool starts: the pool is sized to ``n`` (no idle threads) and the wait
    policy is set; the pool itself starts at the first parallel kernel. After (a second call
    in one process): ``numba.set_num_threads`` in the calling thread, at most the pool's
    size.
    """
    n = default_threads() if n is None else check_threads(n)
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    import numba
    from numba.np.ufunc import parallel

    if not parallel._is_initialized:
        # the pool starts at the first parallel kernel, with n threads; it is not started
        # here: a process that forks workers first (reproduce --jobs) must not hold one
        parallel.NUM_THREADS = n
        numba.config.NUMBA_NUM_THREADS = n
    else:
        n = min(n, parallel.NUM_THREADS)
        numba.set_num_threads(n)
    _APPLIED["threads"] = n
    return n


def applied_threads() -> int | None:
    """The count set by the last :func:`apply_threads` in this process, or None."""
    return _APPLIED.get("threads")


__all__ = ["apply_threads", "applied_threads", "available_cores", "busy_cores",
           "check_threads", "default_threads"]
