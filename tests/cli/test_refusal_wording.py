"""Refusals name only options the command has (issue 21: design map said "or --resume")."""

from __future__ import annotations

import argparse

from pillarflow.cli import build_parser, main
from pillarflow.terrain.bundled import field_data_path


def _options(*path: str) -> set[str]:
    parser = build_parser()
    for name in path:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        parser = sub.choices[name]
    return {s for a in parser._actions for s in a.option_strings}


def test_design_map_refusal_offers_no_resume(tmp_path, capsys):
    f = field_data_path("norway_forest_20m")
    out = tmp_path / "design"
    out.mkdir()
    (out / "mine.txt").write_text("not a design map")
    argv = ["design", "map", "--dem", str(f / "dem.asc"), "--forest-stems-per-ha",
            str(f / "stems_per_ha.asc"), "--tree-diameter-cm", str(f / "diameter_cm.asc"),
            "--h-m", "1", "--target-ratio", "0.667", "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not empty" in err and "--force" in err, err
    assert "--resume" not in err
    assert "--resume" not in _options("design", "map")  # the command has no such option
    assert "--force" in _options("design", "map")
