"""Files in and out: atomic writes, output-path checks, directory locks, safe text reads.

The rules (issue 16, DESIGN §4):

* every file is written to a temporary file in its own directory, flushed, and renamed
  into place with :func:`os.replace` — a killed run leaves the old file or the new one,
  never half of one (:func:`atomic_write`, :func:`atomic_path`);
* every output of a command is checked before any work starts (:func:`check_outputs`):
  it does not exist (or ``--force``), is a regular file if it does, its directory exists
  and is writable, it is not one of the inputs and no two outputs are the same file;
  a figure is checked under the name matplotlib will really write (:func:`figure_path`);
* a directory a run owns is locked (:class:`DirectoryLock`), so a second run is told;
* a text table is refused at its first bytes if it is binary, and a non-UTF-8 byte is
  named by its line (:func:`read_text`).
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import IO, Any

from .errors import DataFormatError, OutputError, ParameterError

#: figure formats matplotlib writes (its default backends), by file suffix
FIGURE_FORMATS = ("png", "svg", "svgz", "pdf", "eps", "ps", "jpg", "jpeg", "tif", "tiff",
                  "webp", "pgf", "raw", "rgba")

#: the largest text table read [bytes]; larger files are refused before reading
MAX_TEXT_BYTES = 512 * 2**20


def _flag(what: str) -> str:
    return what if what.startswith("-") or " " in what else f"--{what.replace('_', '-')}"


def os_error_text(exc: OSError) -> str:
    """A one-line description of an operating-system error (no errno tuple)."""
    return exc.strerror or str(exc) or type(exc).__name__


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, what: str = "--out") -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix); rename it onto ``path`` on success.

    For writers that take a file name (xarray, matplotlib, ``numpy.savez``). On an
    exception the temporary file is removed and ``path`` is untouched. Operating-system
    failures (read-only directory, disk full) become :class:`OutputError`.
    """
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}",
                                   dir=path.parent if str(path.parent) else ".")
    except OSError as exc:
        raise OutputError(f"{_flag(what)} = {str(path)!r} cannot be written: "
                          f"{os_error_text(exc)}") from None
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        with open(tmp_path, "rb+") as fh:
            os.fsync(fh.fileno())
        if path.exists():
            with contextlib.suppress(OSError):
                os.chmod(tmp_path, path.stat().st_mode & 0o7777)
        else:
            with contextlib.suppress(OSError):
                umask = os.umask(0)
                os.umask(umask)
                os.chmod(tmp_path, 0o666 & ~umask)
        os.replace(tmp_path, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp_path.unlink()
        raise OutputError(f"{_flag(what)} = {str(path)!r} cannot be written: "
                          f"{os_error_text(exc)}") from None
    except BaseException:
        with contextlib.suppress(OSError):
            tmp_path.unlink()
        raise


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", *, encoding: str | None = "utf-8",
                 newline: str | None = None, what: str = "--out") -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path`` for writing; rename it onto ``path`` on success."""
    binary = "b" in mode
    with atomic_path(path, what) as tmp:
        try:
            fh = open(tmp, mode, encoding=None if binary else encoding,  # noqa: SIM115
                      newline=None if binary else newline)
        except OSError as exc:
            raise OutputError(f"{_flag(what)} = {str(path)!r} cannot be written: "
                              f"{os_error_text(exc)}") from None
        with fh:
            yield fh


def atomic_write_text(path: str | os.PathLike, text: str, *, what: str = "--out",
                      newline: str | None = None) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    with atomic_write(path, "w", newline=newline, what=what) as fh:
        fh.write(text)
    return Path(path)


def atomic_write_bytes(path: str | os.PathLike, data: bytes, *, what: str = "--out") -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_write(path, "wb", what=what) as fh:
        fh.write(data)
    return Path(path)


def figure_path(path: str | os.PathLike, what: str = "--plot") -> Path:
    """The file matplotlib's ``savefig(path)`` really writes.

    A name without a suffix gets ``.png`` appended (matplotlib's default format); a suffix
    that is not a figure format is refused here rather than after the work.
    """
    path = Path(path)
    suffix = path.suffix.lower().lstrip(".")
    if not suffix:
        return path.with_name(path.name + ".png")
    if suffix not in FIGURE_FORMATS:
        raise ParameterError(
            f"{_flag(what)} = {str(path)!r}: {suffix!r} is not a figure format; valid "
            f"suffixes: {', '.join('.' + f for f in FIGURE_FORMATS[:6])}, ...")
    return path


def _same_file(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return os.path.abspath(a) == os.path.abspath(b)


def _probe_directory(parent: Path, shown: str) -> None:
    """Create and remove a temporary file in ``parent`` (os.access is blind for root and
    for read-only file systems)."""
    try:
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as exc:
        raise OutputError(f"{shown}: directory {str(parent)!r} is not writable "
                          f"({os_error_text(exc)})") from None


def check_writable(path: str | os.PathLike, force: bool, what: str = "--out") -> Path:
    """Check one output path before any work: see :func:`check_outputs`."""
    return check_outputs([(what, path)], force=force)[0]


def check_outputs(outputs: Iterable[tuple[str, str | os.PathLike | None]], *, force: bool,
                  inputs: Sequence[str | os.PathLike] = ()) -> list[Path]:
    """Check every output path of a command before any work starts.

    Each output must: not exist, or exist as a regular writable file and ``force`` be given;
    have an existing, writable parent directory; not be one of ``inputs``; and differ from
    every other output. ``None`` entries (an output not asked for) are skipped.

    Returns the paths (``None`` entries left out), in order.

    Raises
    ------
    OutputError
        The first path that breaks a rule, named with its flag.
    """
    seen: list[tuple[str, Path]] = []
    for what, raw in outputs:
        if raw is None:
            continue
        path = Path(raw)
        flag = _flag(what)
        shown = f"{flag} = {str(path)!r}"
        if str(raw) == "" or "\0" in str(raw):
            raise OutputError(f"{shown} is not a file name")
        if path.is_dir():
            raise OutputError(f"{shown} is a directory; give a file name")
        if path.name in ("", ".", ".."):
            raise OutputError(f"{shown} is not a file name")
        if path.exists() or path.is_symlink():
            if not path.is_file():
                raise OutputError(f"{shown} exists and is not a regular file; refusing to "
                                  "replace it")
            if not force:
                raise OutputError(f"{shown} exists; pass --force to overwrite it")
        parent = path.parent if str(path.parent) else Path(".")
        if not parent.is_dir():
            raise OutputError(f"{shown}: directory {str(parent)!r} does not exist")
        _probe_directory(parent, shown)
        for src in inputs:
            if _same_file(path, Path(src)):
                raise OutputError(f"{shown} is also an input; choose another output file")
        for other_flag, other in seen:
            if _same_file(path, other):
                raise OutputError(f"{shown} is the same file as {other_flag}; each output "
                                  "needs its own path")
        seen.append((flag, path))
    return [p for _, p in seen]


class DirectoryLock:
    """An exclusive advisory lock on a directory a run writes into (``fcntl.flock``).

    The lock is the open file ``<dir>/.pillarflow.lock``; the operating system releases it
    when the process ends, even by ``kill -9``, so a stale lock never blocks a resume.
    A second run on the same directory gets an :class:`OutputError` at once.
    """

    NAME = ".pillarflow.lock"

    def __init__(self, directory: str | os.PathLike, what: str = "--out") -> None:
        self.directory = Path(directory)
        self.what = what
        self._fh: IO[str] | None = None

    def acquire(self) -> DirectoryLock:
        import fcntl

        path = self.directory / self.NAME
        try:
            fh = open(path, "a+")  # noqa: SIM115
        except OSError as exc:
            raise OutputError(f"{_flag(self.what)} = {str(self.directory)!r} cannot be "
                              f"locked: {os_error_text(exc)}") from None
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            fh.seek(0)
            holder = fh.read().strip()
            fh.close()
            if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                who = f" (pid {holder})" if holder.isdigit() else ""
                raise OutputError(f"{_flag(self.what)} = {str(self.directory)!r} is in use by "
                                  f"another pillarflow run{who}; wait for it to finish or "
                                  "choose another directory") from None
            raise OutputError(f"{_flag(self.what)} = {str(self.directory)!r} cannot be "
                              f"locked: {os_error_text(exc)}") from None
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        self._fh = fh
        return self

    def release(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> DirectoryLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def read_text(path: str | os.PathLike, what: str = "table", *,
              max_bytes: int = MAX_TEXT_BYTES) -> str:
    """Read a UTF-8 text file (a BOM is allowed), refusing binary and oversized files early.

    Raises
    ------
    DataFormatError
        Missing file, a directory, a file over ``max_bytes``, NUL bytes in the first
        kilobytes (a binary file), or a byte sequence that is not UTF-8 (line named).
    """
    path = Path(path)
    src = str(path)
    if "\0" in src or not src:
        raise DataFormatError(f"{src!r} is not a file name")
    try:
        if path.is_dir():
            raise DataFormatError(f"{src}: is a directory, not a {what}")
        check_regular_input(path, what)
        size = path.stat().st_size
        if size > max_bytes:
            raise DataFormatError(f"{src}: {size / 2**20:.0f} MiB is larger than a {what} can "
                                  f"be ({max_bytes / 2**20:.0f} MiB at most)")
        with open(path, "rb") as fh:
            head = fh.read(8192)
            if b"\0" in head:
                raise DataFormatError(f"{src}: binary file (NUL bytes in the first "
                                      f"{len(head)} bytes), not a {what}")
            data = head + fh.read(max_bytes + 1 - len(head))
    except FileNotFoundError:
        raise DataFormatError(f"cannot read {src!r}: no such file") from None
    except PermissionError:
        raise DataFormatError(f"cannot read {src!r}: permission denied") from None
    except OSError as exc:
        raise DataFormatError(f"cannot read {src!r}: {os_error_text(exc)}") from None
    if len(data) > max_bytes:
        raise DataFormatError(f"{src}: larger than a {what} can be "
                              f"({max_bytes / 2**20:.0f} MiB at most)")
    if b"\0" in data:
        raise DataFormatError(f"{src}: binary file (NUL bytes), not a {what}")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise DataFormatError(f"{src}:{line}: byte 0x{data[exc.start]:02x} is not UTF-8 text; "
                              f"save the {what} as UTF-8") from None


def check_regular_input(path: str | os.PathLike, what: str = "input") -> Path:
    """Refuse an input that exists but is not a regular file (a FIFO would block the read
    forever, a device would be read without end), naming what it is.

    A missing path is left to the reader (its own "no such file" message); a directory
    is named as a directory.

    Raises
    ------
    DataFormatError
        The path is a directory, a FIFO, a socket or a device.
    """
    import stat

    path = Path(path)
    try:
        mode = path.stat().st_mode
    except (OSError, ValueError):
        return path
    if stat.S_ISREG(mode):
        return path
    kind = ("a directory" if stat.S_ISDIR(mode) else "a FIFO (named pipe)"
            if stat.S_ISFIFO(mode) else "a socket" if stat.S_ISSOCK(mode) else "a device"
            if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "not a regular file")
    raise DataFormatError(f"{str(path)!r} is {kind}, not a {what} file; give a regular file")


RUN_KIND_FILE = ".pillarflow-run"
"""Marker of the kind of run a directory holds (``simulate terrain``, ``design map``,
``ensemble``, ``reproduce``), written when a run starts."""

#: files by which a directory of each kind is known when it has no marker (older runs)
RUN_SIGNATURES: dict[str, tuple[str, ...]] = {
    "reproduce": ("pillarflow_reproduce.json",),
    "ensemble": ("manifest.json", "members"),
    "simulate terrain": ("case.toml", "terrain_run.nc"),
    "design map": ("flux_ratio.asc", "regime.asc"),
}


def run_kind_of(directory: str | os.PathLike) -> str | None:
    """The kind of pillarflow run ``directory`` holds: its marker, else its files."""
    d = Path(directory)
    marker = d / RUN_KIND_FILE
    try:
        if marker.is_file() and not marker.is_symlink():
            text = marker.read_text(encoding="utf-8", errors="replace").strip()
            if text:
                return text.splitlines()[0][:60]
    except OSError:
        pass
    for kind, names in RUN_SIGNATURES.items():
        if all((d / n).exists() for n in names):
            return kind
    return None


def check_run_directory(out: str | os.PathLike, kind: str, *,
                        outputs: Sequence[str] = (),
                        inputs: Sequence[tuple[str, str | os.PathLike | None]] = (),
                        inputs_anywhere: bool = False, what: str = "--out") -> Path:
    """Check a directory a run writes into, before any work; ``--force`` never overrides it.

    Refused: ``out`` a symbolic link (the run would write into the link's target); a
    directory holding another kind of run (:func:`run_kind_of`); an output name that
    exists as a link, a directory or another non-regular file (found at the start, not
    after the work); an input that is one of the outputs (``inputs_anywhere``: any input
    inside ``out``), compared by resolved path and by device and inode.

    Parameters
    ----------
    out : path
        The directory (it may not exist yet).
    kind : str
        This run's kind (the marker's text).
    outputs : names
        The files the run writes in ``out``.
    inputs : (flag, path) pairs
        The files the run reads (``None`` skipped).

    Raises
    ------
    OutputError
        The first rule broken, naming the flag and the path.
    """
    out = Path(out)
    shown = f"{_flag(what)} = {str(out)!r}"
    if out.is_symlink():
        raise OutputError(f"{shown} is a symbolic link; give the directory it points to "
                          "(a run never writes through a link)")
    if out.exists() and not out.is_dir():
        raise OutputError(f"{shown} exists and is not a directory")
    if out.is_dir():
        other = run_kind_of(out)
        if other is not None and other != kind:
            raise OutputError(f"{shown} holds a `pillarflow {other}` run; a {kind} run does "
                              "not write into it, even with --force; choose another directory")
        for name in outputs:
            p = out / name
            if p.is_symlink():
                raise OutputError(f"{shown}: {name!r} there is a symbolic link; the run "
                                  "writes that file and never through a link; remove it")
            if p.exists() and not p.is_file():
                raise OutputError(f"{shown}: {name!r} there is not a regular file (a "
                                  "directory?); the run writes that file; remove it")
    real_out = Path(os.path.realpath(out))
    targets = {os.path.realpath(out / n): n for n in outputs}
    for flag, raw in inputs:
        if raw is None or not isinstance(raw, (str, os.PathLike)):
            continue
        src = Path(raw)
        try:
            if not src.exists():
                continue
        except (OSError, ValueError):
            continue
        real = os.path.realpath(src)
        hit = targets.get(real)
        if hit is None:
            for t, n in targets.items():
                if _same_file(Path(t), src):
                    hit = n
                    break
        if hit is not None:
            raise OutputError(f"{_flag(flag)} = {str(raw)!r} is {hit!r} of {shown}, a file "
                              "the run writes; move the input or choose another directory")
        if inputs_anywhere and (Path(real) == real_out or real_out in Path(real).parents):
            raise OutputError(f"{_flag(flag)} = {str(raw)!r} lies inside {shown}, which the "
                              "run owns and may replace; move the input or choose another "
                              "directory")
    return out


def mark_run_directory(out: str | os.PathLike, kind: str) -> None:
    """Write the run-kind marker into ``out`` (atomically; see :func:`run_kind_of`)."""
    atomic_write_text(Path(out) / RUN_KIND_FILE, kind + "\n")


def save_figure(fig: Any, path: str | os.PathLike, *, what: str = "--plot",
                **savefig_kw: Any) -> Path:
    """``fig.savefig`` to the path matplotlib would write (:func:`figure_path`), atomically."""
    target = figure_path(path, what)
    with atomic_path(target, what) as tmp:
        fig.savefig(tmp, format=target.suffix.lstrip(".").lower(), **savefig_kw)
    return target


def distinct_inputs(paths: Sequence[str | os.PathLike], what: str = "FILE") -> None:
    """Refuse the same input file given twice (by name or through a link).

    Raises
    ------
    ParameterError
        Naming both spellings of the file.
    """
    seen: dict[tuple[int, int] | str, str] = {}
    for raw in paths:
        p = Path(raw)
        try:
            st = p.stat()
            key: tuple[int, int] | str = (st.st_dev, st.st_ino)
        except (OSError, ValueError):
            key = os.path.abspath(p)
        if key in seen:
            raise ParameterError(f"{what} {str(raw)!r} is the same file as {seen[key]!r}; give "
                                 "each input once (a repeat is a separate run file)")
        seen[key] = str(raw)


@contextlib.contextmanager
def open_npz(path: str | os.PathLike, what: str = "checkpoint") -> Iterator[Any]:
    """``numpy.load`` of an ``.npz`` file whose damage is one :class:`DataFormatError`.

    A file cut by a killed run, overwritten by something else or missing a field raises
    ``DataFormatError("<what> '<path>' is damaged ...")`` instead of a zip, EOF or key error
    (inside the ``with`` block too). Pickled objects are never loaded.
    """
    import zipfile

    import numpy as np

    src = str(path)
    hint = "remove it (or drop --resume) to start again"
    try:
        data = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise DataFormatError(f"{what} {src!r}: no such file") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise DataFormatError(f"{what} {src!r} is damaged or not a NumPy archive "
                              f"({type(exc).__name__}); {hint}") from None
    try:
        with data:
            yield data
    except (KeyError, ValueError, EOFError, OSError, zipfile.BadZipFile) as exc:
        from .errors import PillarflowError

        if isinstance(exc, PillarflowError):
            raise
        raise DataFormatError(f"{what} {src!r} is damaged or incomplete "
                              f"({type(exc).__name__}: {' '.join(str(exc).split())[:80]}); "
                              f"{hint}") from None
