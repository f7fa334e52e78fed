"""``reproduce`` says what it does before each stage and after its first item."""

from __future__ import annotations

import io

from pillarflow.reproduce.pipeline import Ticker


def test_ticker_speaks_before_the_first_item_and_after_it():
    out = io.StringIO()
    t = Ticker(out, "virtual lab: flow runs", 72).start(" (compiling)")
    assert out.getvalue().splitlines() == ["virtual lab: flow runs: 0/72 ... (compiling)"]
    t.tick()
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and lines[1].startswith("virtual lab: flow runs: 1/72 (")
    # issue 21: no estimate while the first run may be compiling numba's kernels
    assert "left" not in lines[1] and "compiling" in lines[1]
    t.tick()
    t.tick()
    t.tick()
    t.tick()
    t.tick()
    t.tick()
    assert "left" in out.getvalue().splitlines()[-1]  # 7/72: an estimate from runs 2..7
    for _ in range(65):
        t.tick()
    last = out.getvalue().splitlines()[-1]
    assert last.startswith("virtual lab: flow runs: 72/72") and "left" not in last
    # every ~10 %: at most 1 + 10 + 1 lines after the start line
    assert len(out.getvalue().splitlines()) <= 13


def test_ticker_silent_without_a_stream():
    Ticker(None, "x", 3).start().tick()


def test_estimate_leaves_the_compiling_first_run_out():
    """A first run of 60 s (compiling) then runs of 1 s: after 10 of 101 the estimate is
    91 s (91 runs of 1 s), not 91 x 6.9 s as the mean over all 10 would give."""
    now = [0.0]
    out = io.StringIO()
    t = Ticker(out, "runs", 101, clock=lambda: now[0]).start()
    now[0] = 60.0
    t.tick()
    assert out.getvalue().splitlines()[-1] == (
        "runs: 1/101 (60 s, the first includes compiling; estimate after the next)")
    for _ in range(9):
        now[0] += 1.0
        t.tick()
    assert out.getvalue().splitlines()[-1] == "runs: 10/101 (69 s, ~91 s left)"
