"""Run an ensemble's members on dask.distributed (or serially) and reduce them as they come.

Members are independent tasks. Small members (steady-model points, ~10 µs each) are
batched into *chunks* of consecutive members so that a task lasts ≳ 0.1-0.2 s and dask's
per-task cost (≈ 1-3 ms) stays ≲ 2 % of the work; members of a second or more run one per
task. The chunk size depends only on the scenario and N, never on the workers, so a cache
written with 2 workers resumes with 1.

Execution: a :class:`distributed.LocalCluster` with one single-threaded worker process per
core by default (``workers``), or an existing scheduler (``scheduler``: ``tcp://host:port``
or a scheduler file), or ``workers=0``: serially in this process, without dask. Results
stream back with :class:`distributed.as_completed`; each finished chunk is written to the
cache (:mod:`.cache`) at once and reduced (:mod:`.reduce`) in member order, chunks that
arrive early waiting in a buffer. At most ``4 × workers`` chunks are submitted or waiting
at a time, so memory does not grow with N.
"""

from __future__ import annotations

import logging
import math
import os
import re
import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from .._validate import human_bytes
from ..errors import DataFormatError, ParameterError
from .cache import MemberCache, MemberRecord
from .distributions import InputSpace, Sample, Sampling, check_members
from .members import FIELD_DTYPE, Scenario, check_names
from .reduce import Reducer

MAX_ERROR_CHARS = 2000
"""Longest error text kept for a failed member."""

TASK_TARGET_S = 0.2
"""Aimed-for duration of one task when members are small [s]."""

TASK_MIN_S = 0.1
"""Shortest task that small members are cut into to share workers [s]: dask's per-task
cost (~1-3 ms measured, bench_ensemble.py) is then <= 2 % of it. By the scenario's
``member_cost_s`` (the steady model's 2e-5 s is ~2x its measured 8.5 us, so its tasks last
~40 ms: still 1000s of members per task)."""


#: thread-pool sizes capped at 1 in each worker process (one core per worker)
WORKER_THREAD_CAPS = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                      "MKL_NUM_THREADS")


MAX_CONNECT_TIMEOUT_S = 600.0
"""Longest wait for a scheduler [s] (ten minutes; 1e308 s waited for ever)."""

WORKERS_PER_CORE = 4
"""Most local workers per core (more only queue for the cores)."""

WORKER_BYTES = 250 * 2**20
"""Memory of one local worker process (Python, NumPy, numba, dask) [bytes], measured ~200 MB."""

SCHEDULER_PROTOCOLS = ("tcp", "tls", "inproc", "ucx", "ws", "wss")
"""Address schemes of dask.distributed's comms (``http://`` is its dashboard, not these)."""


def max_local_workers() -> int:
    """Most local workers this machine takes: per core and by memory (at least 1)."""
    from .._validate import available_memory_bytes

    by_memory = int(0.5 * available_memory_bytes() // WORKER_BYTES)
    return max(1, min(WORKERS_PER_CORE * available_cores(), by_memory))


def check_scheduler_address(addr: str, what: str) -> str:
    """A dask comm address ``scheme://host:port`` with a scheme of dask's comms."""
    scheme = addr.split("://", 1)[0].lower()
    if scheme not in SCHEDULER_PROTOCOLS:
        raise ParameterError(f"{what} = {addr!r}: {scheme}:// is not a dask scheduler "
                             f"address; valid schemes: {', '.join(SCHEDULER_PROTOCOLS)} "
                             "(e.g. tcp://host:8786; http:// is the dashboard)")
    return addr


def read_scheduler_file(path: str) -> str:
    """The address in a dask scheduler file (JSON with ``address``), checked."""
    import json

    from .._fs import read_text

    try:
        text = read_text(path, "scheduler file", max_bytes=2**20)
        doc = json.loads(text)
    except (DataFormatError, ValueError, RecursionError) as exc:
        msg = str(exc) if isinstance(exc, DataFormatError) else "not JSON"
        raise ParameterError(f"--scheduler = {path!r} is not a dask scheduler file ({msg})"
                             ) from None
    addr = doc.get("address") if isinstance(doc, dict) else None
    if not isinstance(addr, str) or "://" not in addr:
        raise ParameterError(f"--scheduler = {path!r} is not a dask scheduler file: it has no "
                             "'address' (tcp://host:port)")
    return check_scheduler_address(addr, f"--scheduler = {path!r}: address")


def available_cores() -> int:
    """Cores this process may run on (the default number of local workers)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def chunk_size_for(scenario: Scenario, n_members: int) -> int:
    """Members per task: enough for ~:data:`TASK_TARGET_S` of work; 1 for members that are
    long already.

    Chunks are cut to N/8 (so that 8 tasks share the workers) only while a chunk keeps
    :data:`TASK_MIN_S` of work: below that dask's per-task cost (~1-3 ms: scheduling,
    pickling, the result's transfer) is more than 2 % of the task, and a small ensemble
    is better run as a few long tasks than shared. The size depends on the scenario's
    ``member_cost_s`` and N only (never on the workers), so a cache resumes with any
    number of workers.
    """
    cost = float(getattr(scenario, "member_cost_s", 1.0))
    if cost >= TASK_TARGET_S:
        return 1
    floor = math.ceil(TASK_MIN_S / cost)
    return max(1, floor, min(math.ceil(TASK_TARGET_S / cost), math.ceil(n_members / 8)))


def run_chunk(scenario: Scenario,
              items: list[tuple[int, dict[str, Any]]] | ChunkItems) -> list[MemberRecord]:
    """Run members one after another (or all at once with the scenario's ``run_batch``);
    a member that raises is recorded as failed."""
    items = list(items)  # a ChunkItems is unpacked once, on the worker
    if hasattr(scenario, "run_batch"):
        return _run_batch(scenario, items)
    out: list[MemberRecord] = []
    for i, inputs in items:
        t0 = time.perf_counter()
        try:
            res = scenario.run(inputs)
            fields = {k: np.asarray(v, dtype=FIELD_DTYPE) for k, v in res.fields.items()}
            scalars = {k: float(v) for k, v in res.scalars.items()}
            rec = MemberRecord(i, inputs, "done", scalars, fields, None)
        except Exception as exc:  # noqa: BLE001 - recorded with its inputs; ensemble goes on
            rec = MemberRecord(i, inputs, "failed",
                               error=f"{type(exc).__name__}: {exc}"[:MAX_ERROR_CHARS])
        rec.wall_s = time.perf_counter() - t0
        out.append(rec)
    return out


def _run_batch(scenario: Scenario, items: list[tuple[int, dict[str, Any]]]
               ) -> list[MemberRecord]:
    t0 = time.perf_counter()
    results = scenario.run_batch([inp for _, inp in items])
    each = (time.perf_counter() - t0) / max(len(items), 1)
    out = []
    for (i, inputs), res in zip(items, results, strict=True):
        if isinstance(res, Exception):
            rec = MemberRecord(i, inputs, "failed",
                               error=f"{type(res).__name__}: {res}"[:MAX_ERROR_CHARS])
        else:
            rec = MemberRecord(i, inputs, "done", {k: float(v) for k, v in res.scalars.items()},
                               {k: np.asarray(v, dtype=FIELD_DTYPE)
                                for k, v in res.fields.items()})
        rec.wall_s = each
        out.append(rec)
    return out


class Progress:
    """A progress line on stderr: members done / failed / total, rate and ETA."""

    def __init__(self, total: int, stream: TextIO | None, every_s: float = 1.0) -> None:
        self.total = total
        self.stream = stream
        self.every_s = every_s
        self.t0 = time.perf_counter()
        self.last = -math.inf
        self.start_done = None
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())

    def update(self, done: int, failed: int, *, final: bool = False) -> None:
        if self.stream is None:
            return
        now = time.perf_counter()
        if self.start_done is None:
            self.start_done = done + failed
        if not final and now - self.last < self.every_s:
            return
        self.last = now
        n = done + failed
        new = n - self.start_done
        el = now - self.t0
        rate = new / el if el > 0 and new > 0 else 0.0
        eta = (self.total - n) / rate if rate > 0 else math.inf
        eta_s = "—" if not math.isfinite(eta) else f"{eta:.0f} s"
        line = (f"ensemble: {n}/{self.total} members ({done} done, {failed} failed)  "
                f"{rate:.3g} members/s  ETA {eta_s}")
        end = "\n" if (final or not self.tty) else ""
        print(("\r" if self.tty else "") + line, end=end, file=self.stream, flush=True)


@dataclass
class Backend:
    """Where members run: ``client`` None means serially in this process."""

    client: Any = None
    cluster: Any = None
    workers: int = 0
    owns: bool = False

    def close(self) -> None:
        if self.owns:
            if self.client is not None:
                self.client.close()
            if self.cluster is not None:
                self.cluster.close()


def _ignore_sigint() -> Any:
    """Ignore SIGINT (main thread only); returns the handler to restore, or None."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGINT, signal.SIG_IGN)


def _restore_sigint(handler: Any) -> None:
    import signal

    if handler is not None:
        signal.signal(signal.SIGINT, handler)


def open_backend(*, workers: int | None = None, scheduler: str | None = None,
                 client: Any = None, processes: bool = True,
                 connect_timeout_s: float = 5.0) -> Backend:
    """A dask client on a new LocalCluster (default), an existing scheduler, or serial.

    Raises
    ------
    ParameterError
        ``workers`` < 0, both ``workers`` and ``scheduler``, an unreachable scheduler
        (after ``connect_timeout_s``) or one without workers.
    """
    if client is not None:
        n = len(client.scheduler_info().get("workers", {}))
        return Backend(client, None, max(n, 1), owns=False)
    if workers is not None and scheduler is not None:
        raise ParameterError("give --workers or --scheduler, not both")
    if isinstance(connect_timeout_s, bool) or not isinstance(connect_timeout_s, (int, float)) \
            or not 0 < connect_timeout_s <= MAX_CONNECT_TIMEOUT_S:
        raise ParameterError(f"connect_timeout_s = {connect_timeout_s!r} is out of range; "
                             f"valid range: 0 < connect_timeout_s <= {MAX_CONNECT_TIMEOUT_S:g}")
    if workers is not None:
        top = max_local_workers()
        if isinstance(workers, bool) or int(workers) != workers or not 0 <= workers <= top:
            raise ParameterError(f"workers = {workers!r} is out of range; valid range: "
                                 f"0 <= workers <= {top} (0: serially, without dask; at most "
                                 f"{WORKERS_PER_CORE} per core and {human_bytes(WORKER_BYTES)} "
                                 "of memory each on this machine)")
        if workers == 0:
            return Backend(None, None, 0)
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - dist extra missing
        raise ParameterError("dask.distributed is not installed; pip install "
                             "'pillarflow[dist]', or pass --workers 0 to run serially") from None
    if scheduler is not None:
        addr = str(scheduler)
        kw: dict[str, Any]
        if re.fullmatch(r"[A-Za-z0-9_.\-]+:\d+", addr) and not Path(addr).is_file():
            addr = f"tcp://{addr}"  # host:port, as dask writes it
        if "://" in addr:
            check_scheduler_address(addr, "--scheduler")
            kw = {"address": addr}
        elif Path(addr).is_file():
            read_scheduler_file(addr)
            kw = {"scheduler_file": addr}
        else:
            raise ParameterError(f"--scheduler = {addr!r} is neither an address "
                                 "(tcp://host:port) nor a scheduler file")
        try:
            with dask.config.set({"distributed.comm.timeouts.connect":
                                  f"{connect_timeout_s}s"}):
                cl = Client(**kw, timeout=connect_timeout_s, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ParameterError(f"--scheduler = {addr!r}: no dask scheduler answered within "
                                 f"{connect_timeout_s:g} s ({type(exc).__name__}); start one "
                                 "(`dask scheduler`) or leave --scheduler out for a local "
                                 "cluster") from None
        try:
            cl.wait_for_workers(1, timeout=connect_timeout_s)
        except (TimeoutError, OSError):
            cl.close()
            raise ParameterError(f"--scheduler = {addr!r} has no workers (none joined within "
                                 f"{connect_timeout_s:g} s)") from None
        n = len(cl.scheduler_info().get("workers", {}))
        return Backend(cl, None, n, owns=True)
    n = int(workers) if workers is not None else available_cores()
    extra: dict[str, Any] = {}
    if processes:  # one core per worker: no numba/BLAS thread pools fighting over cores
        extra["env"] = {k: "1" for k in WORKER_THREAD_CAPS}
    # dask's nanny writes its "pre-spawn" variables (OMP_NUM_THREADS=1, ...) into THIS
    # process's os.environ for good; numba then launches this process's thread pool with one
    # thread and refuses every later parallel kernel ("Cannot set NUMBA_NUM_THREADS to a
    # different value once the threads have been launched"). The caps go to the workers
    # only (``env`` above), and the caller's environment is left as it was.
    saved = dict(os.environ)
    # Ctrl-C belongs to this process only: the worker processes, spawned with SIGINT
    # ignored, inherit that (Python keeps an ignored SIGINT), so a Ctrl-C at the terminal
    # no longer prints a KeyboardInterrupt traceback from every worker; this process stops
    # with one line and closes the cluster, which ends the workers
    sigint = _ignore_sigint()
    try:
        with dask.config.set({"distributed.nanny.pre-spawn-environ": {}}):
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=processes,
                                   dashboard_address=None, silence_logs=logging.ERROR,
                                   **extra)
    finally:
        _restore_sigint(sigint)
        if dict(os.environ) != saved:
            os.environ.clear()
            os.environ.update(saved)
    cl = Client(cluster, set_as_default=False)
    return Backend(cl, cluster, n, owns=True)


@dataclass
class EnsembleRun:
    """What :func:`execute` leaves: the reducer (maps, distributions) and its bookkeeping."""

    reducer: Reducer
    sample: Sample
    chunk_size: int
    n_chunks: int
    workers: int
    wall_s: float
    cache: MemberCache | None
    member_wall_s: list[float] = field(default_factory=list)
    client_s: float = 0.0
    """Time the client spent reducing and caching results [s] (serial, in this process)."""


class Chunks:
    """Consecutive members' (index, inputs) in chunks of ``size``, built when asked for
    (plain Python values), so that no N dictionaries are held at once."""

    def __init__(self, sample: Sample, size: int) -> None:
        self.cols = {k: v.tolist() for k, v in sample.values.items()}
        self.n = sample.n
        self.size = int(size)

    def __len__(self) -> int:
        return -(-self.n // self.size)

    def __getitem__(self, c: int) -> list[tuple[int, dict[str, Any]]]:
        if not 0 <= c < len(self):
            raise IndexError(c)
        lo, hi = c * self.size, min((c + 1) * self.size, self.n)
        return [(i, {k: v[i] for k, v in self.cols.items()}) for i in range(lo, hi)]

    def __iter__(self):
        return (self[c] for c in range(len(self)))

    def packed(self, c: int) -> ChunkItems:
        """Chunk ``c`` as one :class:`ChunkItems` (what is sent to a dask worker)."""
        if not 0 <= c < len(self):
            raise IndexError(c)
        lo, hi = c * self.size, min((c + 1) * self.size, self.n)
        return ChunkItems(lo, {k: v[lo:hi] for k, v in self.cols.items()})


class ChunkItems:
    """One chunk's members as it travels to a dask worker: the first index and the inputs
    by column (lists of plain Python values).

    Iterating gives the same ``(index, inputs)`` pairs as ``Chunks[c]``, built on the
    worker. Sent as one object, dask does not walk it looking for futures: a list of 10⁴
    dictionaries took dask's ``parse_input`` ~0.1 ms CPU per member, 10x the steady
    member itself (measured with bench_ensemble.py, issue 25), and pickles slower.
    """

    __slots__ = ("cols", "lo", "n")

    def __init__(self, lo: int, cols: dict[str, list[Any]]) -> None:
        self.lo = int(lo)
        self.cols = cols
        self.n = len(next(iter(cols.values()))) if cols else 0

    def __len__(self) -> int:
        return self.n

    def __iter__(self):
        names = tuple(self.cols)
        for j, row in enumerate(zip(*self.cols.values(), strict=True)):
            yield self.lo + j, dict(zip(names, row, strict=True))


def chunks_of(sample: Sample, size: int) -> Chunks:
    """The members of ``sample`` in chunks of ``size`` (see :class:`Chunks`)."""
    return Chunks(sample, size)


def execute(scenario: Scenario, sample: Sample, *, cache: MemberCache | None = None,
            backend: Backend | None = None, chunk_size: int | None = None,
            progress: TextIO | None = sys.stderr,
            on_progress: Callable[[int, int, int], None] | None = None,
            history_every: int | None = None, retry_failed: bool = False) -> EnsembleRun:
    """Run every member of ``sample`` on ``scenario`` and reduce them (module docstring).

    ``on_progress(done, failed, total)`` is called after each chunk is reduced; an
    exception it raises stops the ensemble with the cache intact (tests use this to
    simulate a kill). Cached chunks are read, not run, unless ``retry_failed`` and they
    hold a failed member.
    """
    check_names(scenario, tuple(sample.values))
    backend = backend if backend is not None else Backend()
    size = chunk_size or chunk_size_for(scenario, sample.n)
    chunks = chunks_of(sample, size)
    grid = scenario.grid
    shape = (grid.ny, grid.nx) if grid is not None else None
    red = Reducer(scenario.scalar_names, dict(scenario.thresholds) if shape else {}, shape,
                  grid.cell_area_m2 if grid is not None else 1.0,
                  history_every or max(1, sample.n // 50))
    bar = Progress(sample.n, progress)
    walls: list[float] = []
    fields = tuple(scenario.field_names) if shape else ()

    client_s = [0.0]

    def feed(recs: list[MemberRecord]) -> None:
        t = time.perf_counter()
        for r in recs:
            red.add(r)
            walls.append(r.wall_s)
        bar.update(red.n_done, red.n_failed)
        client_s[0] += time.perf_counter() - t
        if on_progress is not None:
            on_progress(red.n_done, red.n_failed, sample.n)

    def store(c: int, recs: list[MemberRecord]) -> None:
        if cache is not None:
            t = time.perf_counter()
            cache.save(c, recs, fields, shape)
            client_s[0] += time.perf_counter() - t

    cached = {c for c in range(len(chunks)) if cache is not None and cache.has(c)
              and cache.intact(c, fields, list(range(c * size, min((c + 1) * size, sample.n))),
                                  shape, progress)
              and not (retry_failed and cache.has_failures(c))}
    if cached and progress is not None:
        n_cached = sum(min(size, sample.n - c * size) for c in cached)
        print(f"ensemble: resuming, {n_cached} of {sample.n} members read from the cache",
              file=progress)
    t0 = time.perf_counter()
    if backend.client is None:
        for c, items in enumerate(chunks):
            if c in cached:
                feed(cache.load(c, fields))
                continue
            recs = run_chunk(scenario, items)
            store(c, recs)
            feed(recs)
    else:
        _execute_dask(backend, scenario, chunks, cached, cache, fields, feed, store)
    red.finish()
    bar.update(red.n_done, red.n_failed, final=True)
    return EnsembleRun(red, sample, size, len(chunks), backend.workers,
                       time.perf_counter() - t0, cache, walls, client_s[0])


def _execute_dask(backend: Backend, scenario: Scenario, chunks: Chunks, cached: set[int],
                  cache: MemberCache | None, fields: tuple[str, ...],
                  feed: Callable, store: Callable) -> None:
    from distributed import as_completed

    client = backend.client
    window = 4 * max(1, backend.workers)
    [scen] = client.scatter([scenario], broadcast=True, hash=False)
    queue = deque(c for c in range(len(chunks)) if c not in cached)
    in_flight: dict[str, int] = {}
    futures: dict[str, Any] = {}
    buffer: dict[int, list[MemberRecord]] = {}
    ac = as_completed(loop=client.loop)

    def submit_more() -> None:
        while queue and len(in_flight) + len(buffer) < window:
            c = queue.popleft()
            fut = client.submit(run_chunk, scen, chunks.packed(c), pure=False)
            in_flight[fut.key] = c
            futures[fut.key] = fut
            ac.add(fut)

    try:
        submit_more()
        for c in range(len(chunks)):
            if c in cached:
                feed(cache.load(c, fields))
                continue
            while c not in buffer:
                fut = next(ac)
                cc = in_flight.pop(fut.key)
                futures.pop(fut.key, None)
                try:
                    recs = fut.result()
                except Exception as exc:  # noqa: BLE001 - worker lost: not cached, retried
                    recs = [MemberRecord(i, inp, "failed",
                                         error=f"task lost: {type(exc).__name__}: {exc}")
                            for i, inp in chunks[cc]]
                else:
                    store(cc, recs)
                buffer[cc] = recs
                submit_more()
            feed(buffer.pop(c))
            submit_more()
    finally:  # stopped early (a kill, an error): nothing left running on the cluster
        if futures:
            client.cancel(list(futures.values()))
        client.cancel([scen])


def sample_inputs(space: InputSpace, n: int, seed: int, sampling: Sampling | str) -> Sample:
    """The members' inputs (see :meth:`InputSpace.sample`)."""
    return space.sample(check_members(n), seed, sampling)


__all__ = ["Backend", "EnsembleRun", "Progress", "available_cores", "chunk_size_for",
           "execute", "open_backend", "run_chunk", "sample_inputs"]
