"""In-process runner of CLI cases for the fuzz suite, and the invariants every case obeys.

A case is an argv list for :func:`pillarflow.cli.main`. It runs in-process (stdout and
stderr captured, ``SystemExit`` caught) under a wall-clock alarm, and its outcome must be:

* exit 0: with ``--json``, stdout is exactly one strict JSON document;
* exit 2 (refusal): stderr's last line is ``pillarflow <cmd>: error: ...`` and every other
  stderr line is progress or a one-line warning; no traceback, nothing on stdout under
  ``--json``;
* never a traceback, an ``internal error`` (exit 70), another status, or a hang.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import signal
from dataclasses import dataclass

from pillarflow.cli import main

ERROR_LINE = re.compile(r"^pillarflow( [a-z][a-z -]*)?: error: \S.*$")


class Hang(BaseException):
    """A case ran past its time limit."""


@dataclass
class Outcome:
    argv: list[str]
    status: int
    out: str
    err: str


def _alarm(signum, frame):  # pragma: no cover - only on a hang
    raise Hang()


def run_cli(argv: list[str], timeout_s: int = 30) -> Outcome:
    """Run ``pillarflow argv`` in-process; a hang raises :class:`Hang`."""
    out, err = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(timeout_s)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                status = main(argv)
            except SystemExit as exc:
                status = exc.code if isinstance(exc.code, int) else 2
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    return Outcome(list(argv), int(status), out.getvalue(), err.getvalue())


def check_outcome(o: Outcome, *, expect: str = "any") -> None:
    """Assert the invariants of the module docstring; ``expect``: any, ok or refused."""
    where = f"pillarflow {' '.join(o.argv)}\nstatus {o.status}\nstderr:\n{o.err}"
    assert "Traceback" not in o.err and "Traceback" not in o.out, where
    assert o.status in (0, 2), where
    if expect == "ok":
        assert o.status == 0, where
    if expect == "refused":
        assert o.status == 2, where
    if o.status == 2:
        lines = o.err.rstrip("\n").split("\n")
        assert ERROR_LINE.match(lines[-1]), where
        assert "np.float64" not in lines[-1] and "np.int64" not in lines[-1], where
        assert not any("RuntimeWarning" in ln for ln in lines), where
        if "--json" in o.argv:
            assert o.out == "", where
    elif "--json" in o.argv and "--help" not in o.argv:
        json.loads(o.out, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
