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
    assert "left" in lines[1]
    for _ in range(71):
        t.tick()
    last = out.getvalue().splitlines()[-1]
    assert last.startswith("virtual lab: flow runs: 72/72") and "left" not in last
    # every ~10 %: at most 1 + 10 + 1 lines after the start line
    assert len(out.getvalue().splitlines()) <= 13


def test_ticker_silent_without_a_stream():
    Ticker(None, "x", 3).start().tick()
