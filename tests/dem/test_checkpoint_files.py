"""Checkpoint bookkeeping of the DEM driver (no LAMMPS needed)."""

from __future__ import annotations

from pathlib import Path

from pillarflow.dem.runner import latest_restart, restart_files, state_path


def _touch(p: Path) -> None:
    p.write_text("x")


def test_each_restart_has_its_own_state_file(tmp_path: Path) -> None:
    # regression: Path.with_suffix turned every restart.<step> into one shared restart.json
    a, b = tmp_path / "restart.0000001000", tmp_path / "restart.0000002000"
    assert state_path(a) != state_path(b)
    assert state_path(a).name == "restart.0000001000.json"


def test_latest_restart_skips_a_restart_without_its_state(tmp_path: Path) -> None:
    # a kill between write_restart and the state file leaves the newest restart incomplete
    for step in (1000, 2000, 3000):
        _touch(tmp_path / f"restart.{step:010d}")
    _touch(state_path(tmp_path / "restart.0000001000"))
    _touch(state_path(tmp_path / "restart.0000002000"))
    _touch(tmp_path / "restart.0000003000.json.tmp")
    assert [p.name for p in restart_files(tmp_path)] == [
        "restart.0000001000", "restart.0000002000", "restart.0000003000"]
    assert latest_restart(tmp_path) == tmp_path / "restart.0000002000"


def test_no_restart(tmp_path: Path) -> None:
    assert latest_restart(tmp_path) is None
