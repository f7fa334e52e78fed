"""The on-disk cache of finished ensemble members: resume after a kill, same maps again.

Layout of an ensemble directory::

    manifest.json             what the ensemble is (scenario, inputs, N, seed, sampling,
                              chunk size) and its hash
    members/chunk_000012/     one finished chunk of members (consecutive indices):
        records.json          per member: index, inputs, status, scalars, error, wall_s
        <field>.npy           its fields, shape (members in chunk, ny, nx), float32;
                              NaN rows for failed members

A chunk is written to a temporary directory beside its final name and renamed into place
(:func:`os.rename` of a directory is atomic on POSIX), so a kill leaves either the whole
chunk or nothing; a rerun with the same manifest skips cached chunks. A member that raised
is cached as ``failed`` with its inputs and error (its failure is deterministic); a chunk
lost with its worker is not cached and runs again on resume.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._fs import RUN_KIND_FILE, DirectoryLock
from .._jsonio import to_plain
from ..errors import OutputError
from .members import FIELD_DTYPE

MANIFEST = "manifest.json"
MEMBERS = "members"
RUN_KIND = "ensemble"
"""The run-kind marker of an ensemble directory (:func:`pillarflow._fs.run_kind_of`)."""


@dataclass
class MemberRecord:
    """One member's outcome. ``status`` is ``done`` or ``failed`` (then ``error`` says why)."""

    index: int
    inputs: dict[str, Any]
    status: str
    scalars: dict[str, float] = field(default_factory=dict)
    fields: dict[str, np.ndarray] = field(default_factory=dict)
    error: str | None = None
    wall_s: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status == "done"

    def to_json(self) -> dict[str, Any]:
        return {"index": self.index, "inputs": to_plain(self.inputs, finite=False),
                "status": self.status, "scalars": to_plain(self.scalars, finite=False),
                "error": self.error, "wall_s": self.wall_s}


def spec_hash(spec: dict[str, Any]) -> str:
    """A stable SHA-256 of the ensemble's definition."""
    text = json.dumps(to_plain(spec), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _float_or_nan(v: Any) -> float:
    return float("nan") if v is None else float(v)


class MemberCache:
    """The cache of one ensemble directory (see the module docstring).

    Parameters
    ----------
    out : path
        The ensemble's directory (created if absent).
    spec : dict
        The ensemble's definition; a directory holding another ensemble is refused unless
        ``force`` (which clears its cached members, and nothing else).
    force : bool
        Start afresh in a directory of another ensemble.
    """

    def __init__(self, out: str | Path, spec: dict[str, Any], *, force: bool = False) -> None:
        self.out = Path(out)
        self.spec = to_plain(spec)
        self.hash = spec_hash(spec)
        self._lock: DirectoryLock | None = None
        self._open(force)

    @property
    def members_dir(self) -> Path:
        return self.out / MEMBERS

    @staticmethod
    def precheck(out: str | Path, spec: dict[str, Any], *, force: bool = False) -> None:
        """Raise the errors opening would raise, writing nothing (checks before work)."""
        out = Path(out)
        if not out.exists():
            return
        if not out.is_dir():
            raise OutputError(f"--out = {str(out)!r} exists and is not a directory")
        if force:
            return
        man = out / MANIFEST
        if man.exists():
            try:
                old = json.loads(man.read_text())
            except (OSError, ValueError):
                old = {}
            if old.get("hash") != spec_hash(spec):
                raise OutputError(f"--out = {str(out)!r} holds another ensemble (other "
                                  "scenario, inputs, members, seed or sampling); pass --force "
                                  "to discard its cached members, or choose another directory")
        elif any(p.name not in (DirectoryLock.NAME, RUN_KIND_FILE) for p in out.iterdir()):
            raise OutputError(f"--out = {str(out)!r} is not empty and is not an ensemble "
                              "directory; choose an empty or new directory (or --force)")

    def _open(self, force: bool) -> None:
        out = self.out
        if out.exists() and not out.is_dir():
            raise OutputError(f"--out = {str(out)!r} exists and is not a directory")
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"--out = {str(out)!r} cannot be created: {exc.strerror}"
                              ) from None
        self._lock = DirectoryLock(out).acquire()
        man = out / MANIFEST
        others = [p for p in out.iterdir() if p.name not in (DirectoryLock.NAME,
                                                              RUN_KIND_FILE)]
        if man.exists():
            try:
                old = json.loads(man.read_text())
            except (OSError, ValueError):
                old = {}
            if old.get("hash") == self.hash:
                return
            if not force:
                self.close()
                raise OutputError(f"--out = {str(out)!r} holds another ensemble (other "
                                  "scenario, inputs, members, seed or sampling); pass --force "
                                  "to discard its cached members, or choose another directory")
            shutil.rmtree(self.members_dir, ignore_errors=True)
        elif others and not force:
            self.close()
            raise OutputError(f"--out = {str(out)!r} is not empty and is not an ensemble "
                              "directory; choose an empty or new directory (or --force)")
        self.members_dir.mkdir(exist_ok=True)
        from .._fs import mark_run_directory
        from .._jsonio import write_json

        write_json(man, {"hash": self.hash, "spec": self.spec})
        mark_run_directory(out, RUN_KIND)

    def close(self) -> None:
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def chunk_dir(self, chunk: int) -> Path:
        return self.members_dir / f"chunk_{chunk:06d}"

    def has(self, chunk: int) -> bool:
        return (self.chunk_dir(chunk) / "records.json").exists()

    def intact(self, chunk: int, field_names: tuple[str, ...], indices: list[int],
               shape: tuple[int, int] | None, progress: Any = None) -> bool:
        """Whether a cached chunk is whole: its records those of ``indices`` and each field
        array of shape (members, ny, nx). A damaged chunk (cut, emptied, edited) is removed,
        with a line on ``progress``, and runs again."""
        d = self.chunk_dir(chunk)
        problem = None
        try:
            raw = json.loads((d / "records.json").read_text())
            if not (isinstance(raw, list) and [r.get("index") for r in raw] == list(indices)
                    and all(isinstance(r.get("scalars"), dict) and "status" in r
                            and "inputs" in r for r in raw)):
                problem = "its records do not match its members"
            else:
                for name in field_names:
                    arr = np.load(d / f"{name}.npy", mmap_mode="r", allow_pickle=False)
                    want = (len(indices), *(shape or arr.shape[1:]))
                    if arr.shape != want or arr.dtype != FIELD_DTYPE:
                        problem = f"{name}.npy has shape {arr.shape}, not {want}"
                        break
        except (OSError, ValueError, EOFError, AttributeError, TypeError) as exc:
            problem = f"{type(exc).__name__}: {' '.join(str(exc).split())[:60]}"
        if problem is None:
            return True
        shutil.rmtree(d, ignore_errors=True)
        if progress is not None:
            print(f"ensemble: cached chunk {chunk} is damaged ({problem}); its members run "
                  "again", file=progress)
        return False

    def has_failures(self, chunk: int) -> bool:
        raw = json.loads((self.chunk_dir(chunk) / "records.json").read_text())
        return any(r["status"] != "done" for r in raw)

    def save(self, chunk: int, records: list[MemberRecord], field_names: tuple[str, ...],
             shape: tuple[int, int] | None) -> None:
        """Write one chunk atomically (temporary directory, then rename)."""
        final = self.chunk_dir(chunk)
        self.members_dir.mkdir(exist_ok=True)
        if final.exists():  # a retried chunk replaces its old record
            shutil.rmtree(final)
        tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", dir=self.members_dir))
        try:
            for name in field_names:
                arr = np.full((len(records), *shape), np.nan, dtype=FIELD_DTYPE)
                for j, r in enumerate(records):
                    if r.ok:
                        arr[j] = r.fields[name]
                np.save(tmp / f"{name}.npy", arr)
            # internal file: NaN kept as NaN (Python's json reads it back)
            (tmp / "records.json").write_text(json.dumps([r.to_json() for r in records]))
            for p in tmp.iterdir():
                with open(p, "rb") as fh:
                    os.fsync(fh.fileno())
            os.rename(tmp, final)
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
            if final.exists():  # another writer won: same content by construction
                return
            raise

    def load(self, chunk: int, field_names: tuple[str, ...]) -> list[MemberRecord]:
        """The records of a cached chunk, with their fields."""
        d = self.chunk_dir(chunk)
        raw = json.loads((d / "records.json").read_text())
        arrays = {n: np.load(d / f"{n}.npy") for n in field_names}
        out = []
        for j, r in enumerate(raw):
            rec = MemberRecord(int(r["index"]), r["inputs"], r["status"],
                               {k: _float_or_nan(v) for k, v in r["scalars"].items()},
                               {}, r.get("error"), float(r.get("wall_s", 0.0)))
            if rec.ok:
                rec.fields = {n: arrays[n][j] for n in field_names}
            out.append(rec)
        return out

    def field_blocks(self, name: str, n_chunks: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """(memory-mapped field array, done mask) of every cached chunk, in order."""
        for c in range(n_chunks):
            d = self.chunk_dir(c)
            raw = json.loads((d / "records.json").read_text())
            ok = np.array([r["status"] == "done" for r in raw], bool)
            yield np.load(d / f"{name}.npy", mmap_mode="r"), ok


__all__ = ["MANIFEST", "MemberCache", "MemberRecord", "spec_hash"]
