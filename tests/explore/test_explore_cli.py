"""``pillarflow explore`` without a browser: bad input is one line and exit 2; PATH kinds."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pillarflow.cli import main
from pillarflow.errors import ParameterError

bokeh = pytest.importorskip("bokeh", reason="the explore extra (bokeh) is not installed")


@pytest.mark.parametrize(("args", "needle"), [
    (["/no/such/path"], "PATH = '/no/such/path' does not exist"),
    (["--port", "70000"], "port = 70000 is out of range"),
])
def test_bad_input_is_one_line_and_exit_2(args, needle, capsys):
    assert main(["explore", "--no-browser", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err and "Traceback" not in err


def test_a_folder_of_no_known_kind_is_refused(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("x")
    assert main(["explore", "--no-browser", str(tmp_path)]) == 2
    assert "none of terrain_run.nc" in capsys.readouterr().err


def test_kinds_are_detected_from_the_files(tmp_path):
    from pillarflow.explore.loaders import detect_kind, load_paths

    (tmp_path / "flow.csv").write_text("chi_per_cm2,theta_deg,h_over_d,Q_tilde\n"
                                       "0.51,29.5,10,9.1\n0.51,29.5,12,11\n")
    fit = {"kind": "flow", "param_names": ["beta"], "values": [1.5], "covariance": [[0.01]]}
    (tmp_path / "fits.json").write_text(json.dumps({"flow_inertial": fit}))
    assert detect_kind(tmp_path) == "reproduce"
    assert detect_kind(tmp_path / "flow.csv") == "flow"
    assert detect_kind(tmp_path / "fits.json") == "fits"
    loaded = load_paths([str(tmp_path)])
    assert len(loaded.flow) == 1 and len(loaded.posterior) == 1
    np.testing.assert_array_equal(loaded.flow[0].Q_tilde, [9.1, 11.0])
    assert loaded.posterior[0].names == ("beta",)
    with pytest.raises(ParameterError, match="valid:"):
        detect_kind(tmp_path / "nope.txt")


def test_model_readout_is_predict(tmp_path):
    """The function behind the model view's readout is pillarflow.predict at the sliders."""
    import pillarflow
    from pillarflow.explore.views.model import SLIDERS, point_prediction, readout_text

    values = {n: spec[4] for n, spec in SLIDERS.items()}
    pred = point_prediction(values)
    assert float(pred.Q_tilde) == float(pillarflow.predict(29.5, 10.0, 0.51).Q_tilde)
    assert "Q̃ = <span class='qtilde'>9.27" in readout_text(pred)
    values.update(cd=1.0, grain_diameter_um=600.0)
    got = float(point_prediction(values).Q_tilde)
    assert got == float(pillarflow.predict(29.5, 10.0, 0.51, cd=1.0,
                                           grain_diameter_m=6e-4).Q_tilde)


def test_views_follow_the_paths():
    from pillarflow.explore.app import available_views
    from pillarflow.explore.loaders import Loaded

    assert available_views(Loaded()) == ["model", "design"]
    assert available_views(Loaded(terrain=[object()], ensemble=[object()])) == [
        "model", "design", "terrain", "ensemble"]
