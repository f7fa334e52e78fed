"""Scale-record reader and writer: round trips, repairs (named warnings), rejections."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pillarflow.errors import DataFormatError, ParameterError
from pillarflow.lab import (
    DataRepairWarning,
    MetadataWarning,
    analyse_run,
    read_scale_record,
    synthetic_record,
    write_scale_record,
)


def _write(tmp_path, text, name="rec.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_round_trip_with_metadata(tmp_path):
    t = np.linspace(0, 1, 11)
    m = 0.1 + 0.2 * t
    meta = {"theta_deg": 29.5, "chi_per_cm2": 0.51, "run_id": "a1", "gate_mm": 5.5}
    path = write_scale_record(tmp_path / "r.csv", t, m, meta)
    rec = read_scale_record(path)
    np.testing.assert_array_equal(rec.time_s, t)
    np.testing.assert_array_equal(rec.mass_kg, m)
    assert rec.metadata == meta
    assert rec.source == str(path) and rec.warnings == ()
    assert rec.run_id == "a1"
    text = path.read_text()
    assert "# theta_deg = 29.5" in text and "time_s,mass_kg" in text


def test_writer_refuses_overwrite(tmp_path):
    path = write_scale_record(tmp_path / "r.csv", [0, 1], [0, 1], {})
    with pytest.raises(ParameterError, match="exists"):
        write_scale_record(path, [0, 1], [0, 1], {})
    write_scale_record(path, [0, 1], [0, 2], {}, force=True)
    assert read_scale_record(path).mass_kg[1] == 2


def test_grams_converted(tmp_path):
    path = _write(tmp_path, "time_s,mass_g\n0,100\n1,250\n")
    rec = read_scale_record(path)
    np.testing.assert_allclose(rec.mass_kg, [0.1, 0.25])


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("", "empty"),
        ("# theta_deg = 30\n\n", "empty"),
        ("time_s,mass_kg\n", "no data rows"),
        ("time,mass_kg\n0,1\n", "did you mean 'time_s'"),
        ("tiem_s,mass_kg\n0,1\n", "did you mean 'time_s'"),
        ("time_s,mass\n0,1\n", "mass_kg' or 'mass_g"),
        ("time_s,mas_kg\n0,1\n", "did you mean 'mass_kg'"),
        ("time_s,mass_kg,mass_g\n0,1,1000\n", "both 'mass_kg' and 'mass_g'"),
        ("time_s,mass_kg\n0,1\n1,abc\n", r"rec.csv:3: column 'mass_kg' holds 'abc'"),
        ("time_s,mass_kg\n0,1\n1,2,3\n", r"rec.csv:3: 3 fields"),
        ("time_s,mass_kg\n0,1\n1,2 g\n", "mixed units"),
        ("# mass_unit = g\ntime_s,mass_kg\n0,1\n1,2\n", "mixed units"),
        ("time_s,mass_kg\n0,1\nnan,nan\n", "fewer than two"),
        ("time_s,mass_kg\n" + "".join(f"{10 - i},{i}\n" for i in range(10)), "decreases"),
        ("time_s,mass_kg\n" + "".join(f"{i % 5},{i}\n" for i in range(10)), "decreases"),
    ],
)
def test_malformed_inputs_give_one_clear_error(tmp_path, text, pattern):
    path = _write(tmp_path, text)
    with pytest.raises(DataFormatError, match=pattern):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DataRepairWarning)
            read_scale_record(path)


def test_missing_file():
    with pytest.raises(DataFormatError, match="no such file"):
        read_scale_record("/nonexistent/x.csv")


def test_nan_rows_dropped_with_warning(tmp_path):
    path = _write(tmp_path, "time_s,mass_kg\n0,1\n1,\n2,NaN\n3,4\n")
    with pytest.warns(DataRepairWarning, match=r"dropped 2 row.*lines 3, 4"):
        rec = read_scale_record(path)
    np.testing.assert_array_equal(rec.time_s, [0, 3])
    assert len(rec.warnings) == 1


def test_repeated_and_swapped_stamps_repaired(tmp_path):
    rows = [(i * 0.1, i * 1.0) for i in range(40)]
    rows[10], rows[11] = rows[11], rows[10]
    rows.insert(20, (rows[20][0], rows[20][1] + 2.0))
    text = "time_s,mass_kg\n" + "".join(f"{a!r},{b!r}\n" for a, b in rows)
    with pytest.warns(DataRepairWarning) as rec_w:
        rec = read_scale_record(_write(tmp_path, text))
    messages = " ".join(str(w.message) for w in rec_w)
    assert "sorted" in messages and "repeated" in messages
    assert np.all(np.diff(rec.time_s) > 0)
    assert rec.time_s.size == 40
    assert rec.mass_kg[20] == pytest.approx(20.0 + 1.0)  # the two masses averaged


def test_extra_columns_and_unit_suffix(tmp_path):
    path = _write(tmp_path, "time_s,mass_kg,temp_C\n0,1 kg,20\n1,2,21\n")
    with pytest.warns(MetadataWarning, match="temp_C"):
        rec = read_scale_record(path)
    np.testing.assert_array_equal(rec.mass_kg, [1, 2])


def test_semicolon_delimiter_and_comments(tmp_path):
    path = _write(tmp_path, "# free comment\n# h_mm = 4.5\ntime_s;mass_kg\n0;1\n1;2\n")
    rec = read_scale_record(path)
    assert rec.metadata == {"h_mm": 4.5}


def test_record_too_short_for_plateau(tmp_path):
    path = write_scale_record(tmp_path / "s.csv", np.arange(30) * 0.05, np.arange(30) * 0.01,
                              {})
    with pytest.raises(DataFormatError, match="too short for a plateau"):
        analyse_run(path)


finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=40, deadline=None)
@given(
    data=st.lists(st.tuples(st.floats(0.001, 10), finite), min_size=2, max_size=30),
    meta=st.dictionaries(st.sampled_from(["theta_deg", "chi_per_cm2", "h_over_d", "gate_mm"]),
                         st.floats(-1e3, 1e3, allow_nan=False), max_size=4),
    run_id=st.text(alphabet="abcXYZ019_-", min_size=1, max_size=8),
    t0=st.floats(-100, 100),
)
def test_property_round_trip(tmp_path_factory, data, meta, run_id, t0):
    steps, masses = zip(*data, strict=True)
    t = t0 + np.cumsum(steps)
    m = np.array(masses)
    if np.any(np.diff(t) <= 0):  # float rounding of huge offsets
        return
    path = tmp_path_factory.mktemp("rt") / "r.csv"
    metadata = dict(meta, run_id=run_id)
    write_scale_record(path, t, m, metadata)
    rec = read_scale_record(path)
    np.testing.assert_array_equal(rec.time_s, t)
    np.testing.assert_array_equal(rec.mass_kg, m)
    expected = {k: (float(v) if k != "run_id" else v) for k, v in metadata.items()}
    assert rec.metadata == expected
    assert rec.run_id == run_id


def test_synthetic_record_writes_and_reads(tmp_path):
    rec, _ = synthetic_record(seed=3, jitter=0.3)
    path = write_scale_record(tmp_path / "s.csv", rec.time_s, rec.mass_kg, {"run_id": "s"})
    back = read_scale_record(path)
    np.testing.assert_array_equal(back.mass_kg, rec.mass_kg)
