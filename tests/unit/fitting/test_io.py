"""Input tables: clear DataFormatError for missing, misspelt, text and NaN values."""

import numpy as np
import pytest

from pillarflow.errors import DataFormatError
from pillarflow.fitting import FlowData, StoppingData, read_flow_csv, read_stopping_csv


def _write(tmp_path, text, name="t.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_reads_with_extra_columns(tmp_path):
    p = _write(tmp_path, "chi_per_cm2,theta_deg,h_over_d,Q_tilde,n_repeats,Q_kg_s\n"
                         "0,29.5,10,30.1,3,0.5\n0.25,29.5,8,12.0,3,0.2\n")
    d = read_flow_csv(p)
    assert len(d) == 2 and d.Q_tilde_std is None
    np.testing.assert_array_equal(d.Q_tilde, [30.1, 12.0])


def test_misspelt_column_is_named(tmp_path):
    p = _write(tmp_path, "chi_per_cm2,theta_deg,hstop_over_D\n0,25,5\n")
    with pytest.raises(DataFormatError, match=r"hstop_over_d.*hstop_over_D"):
        read_stopping_csv(p)


def test_text_and_nan_rejected(tmp_path):
    p = _write(tmp_path, "chi_per_cm2,theta_deg,hstop_over_d\n0,25,five\n")
    with pytest.raises(DataFormatError, match=r"'hstop_over_d' row 1 = 'five'"):
        read_stopping_csv(p)
    p = _write(tmp_path, "chi_per_cm2,theta_deg,hstop_over_d\n0,25,5\n0,26,nan\n", "n.csv")
    with pytest.raises(DataFormatError, match="row 2"):
        read_stopping_csv(p)


def test_out_of_range_and_empty(tmp_path):
    with pytest.raises(DataFormatError, match="theta_deg"):
        StoppingData.from_columns({"chi_per_cm2": [0], "theta_deg": [95],
                                   "hstop_over_d": [2]})
    with pytest.raises(DataFormatError, match="no rows"):
        FlowData.from_columns({"chi_per_cm2": [], "theta_deg": [], "h_over_d": [],
                               "Q_tilde": []})
    with pytest.raises(DataFormatError, match="cannot read"):
        read_flow_csv(tmp_path / "missing.csv")


def test_arrays_are_read_only():
    d = StoppingData.from_columns({"chi_per_cm2": [0, 0], "theta_deg": [25, 26],
                                   "hstop_over_d": [5, 4]})
    with pytest.raises(ValueError):
        d.theta_deg[0] = 1.0
