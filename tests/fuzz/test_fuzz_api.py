"""Fuzzing the Python API: any object given to ``pf.predict`` and the parameter objects.

The outcome is a result of finite numbers (or the documented infinities of an accelerating
state) or an error of the package — a subclass of the built-in exception a user catches
(ValueError, TypeError, OverflowError, MemoryError) that names the parameter. NumPy's own
errors, silent coercions (complex → real, masked → unmasked, True → 1°, bytes → float) and
a NaN result are failures.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pillarflow as pf
from pillarflow.errors import (
    ParameterOverflowError,
    ParameterTypeError,
    PillarflowError,
    RequestTooLargeError,
)
from pillarflow.params import RANGES, Grains, PillarDrag, Setup

FUZZ = settings(max_examples=150, deadline=None, database=None, derandomize=True)

scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-10**500, max_value=10**500),
    st.booleans(), st.none(), st.binary(max_size=5), st.text(max_size=5),
    st.complex_numbers(max_magnitude=100),
    st.sampled_from([np.float32(30), np.int64(10), np.bool_(True), np.complex128(1 + 0j),
                     np.str_("29.5"), np.datetime64("2020-01-01"), np.array(30.0),
                     np.ma.masked_array([30.0, 31.0], mask=[False, True]),
                     np.ma.masked_array([30.0, 31.0]), [29.5, "x"], [[1.0], [1.0, 2.0]],
                     [], [29.5, None], {"a": 1}, object()]),
)
arrays = st.lists(st.one_of(st.floats(min_value=-1e3, max_value=1e3), st.just(math.nan)),
                  min_size=1,
                  max_size=6).map(np.array)
values = st.one_of(scalars, arrays)


def _named(exc: BaseException, *names: str) -> bool:
    text = str(exc)
    return any(n in text for n in names)


@FUZZ
@given(theta=values, hd=values, chi=values)
def test_predict_any_object(theta, hd, chi):
    try:
        p = pf.predict(theta, hd, chi)
    except PillarflowError as exc:
        assert "np.float64" not in str(exc)
        assert _named(exc, "theta_deg", "h_over_d", "chi_per_cm2", "shapes"), exc
        return
    for name in ("Q_tilde", "U_m_s", "Fr"):
        v = np.asarray(getattr(p, name), dtype=float)
        assert not np.any(np.isnan(v)), (name, theta, hd, chi)


@FUZZ
@given(key=st.sampled_from(sorted(pf.params.OVERRIDE_KEYS)), value=scalars)
def test_every_override_any_object(key, value):
    try:
        pf.predict(29.5, 10.0, 0.5, **{key: value})
    except PillarflowError as exc:
        assert key in str(exc) or "theta" in str(exc) or "chi_per_cm2" in str(exc), exc


@pytest.mark.parametrize(("call", "kind", "name"), [
    (lambda: pf.predict(29.5, [1, 2, 3], [0, 0.1]), ValueError, "shapes"),
    (lambda: pf.predict(29.5, 10, params="PAPER"), TypeError, "params"),
    (lambda: pf.predict(10**400, 10), OverflowError, "theta_deg"),
    (lambda: pf.predict(np.ones(100_000), np.ones((100_000, 1))), MemoryError, "needs about"),
    (lambda: pf.predict(np.array([29.5 + 1j]), 10), TypeError, "complex"),
    (lambda: pf.predict(np.ma.masked_array([29.5, 30], mask=[0, 1]), 10), TypeError, "mask"),
    (lambda: pf.predict(True, 10), TypeError, "boolean"),
    (lambda: pf.predict(b"29.5", 10), TypeError, "text"),
    (lambda: pf.predict("29.5", 10), TypeError, "text"),
    (lambda: pf.predict(29.5, 10, pillar_diameter_m=1e308), ValueError, "pillar_diameter_m"),
])
def test_api_errors_are_ours_and_the_users(call, kind, name):
    with pytest.raises(PillarflowError) as info:
        call()
    assert isinstance(info.value, kind), type(info.value).__mro__
    assert name in str(info.value)


def test_error_classes_subclass_what_users_catch():
    assert issubclass(ParameterTypeError, TypeError)
    assert issubclass(ParameterOverflowError, OverflowError)
    assert issubclass(RequestTooLargeError, MemoryError)
    for cls in (ParameterTypeError, ParameterOverflowError, RequestTooLargeError):
        assert issubclass(cls, pf.ParameterError) and issubclass(cls, ValueError)


@pytest.mark.parametrize(("cls", "field", "key"), [
    (Grains, "diameter_m", "grain_diameter_m"), (Grains, "rho_grain_kg_m3", "rho_grain_kg_m3"),
    (Grains, "phi", "phi"), (PillarDrag, "pillar_diameter_m", "pillar_diameter_m"),
    (PillarDrag, "beta", "beta"), (PillarDrag, "cd", "cd"), (Setup, "width_m", "width_m"),
    (Setup, "length_m", "length_m"), (Setup, "g_m_s2", "g_m_s2"),
])
def test_physical_ranges_at_construction(cls, field, key):
    low, high, _ = RANGES[key]
    for bad in (high * 1.01 + 1.0, -1.0, math.nan, math.inf, 1e308):
        with pytest.raises(pf.ParameterError, match=key):
            cls(**{field: bad})
    cls(**{field: high})  # the bound itself is a valid value


@FUZZ
@given(field=st.sampled_from(["theta_deg", "chi_per_cm2", "gate_mm", "reservoir_kg",
                              "t_end_s", "tail_s", "nx", "ny", "sample_hz", "cfl",
                              "snapshot_every_s", "forest_x_m", "dims", "order", "friction"]),
       value=st.one_of(scalars, st.tuples(scalars, scalars)))
def test_lab_config_any_object(field, value):
    from pillarflow.transient.scenarios.lab import LabConfig

    try:
        LabConfig(theta_deg=29.5, **{field: value}) if field != "theta_deg" else LabConfig(
            theta_deg=value)
    except PillarflowError as exc:
        assert "np.float64" not in str(exc)


@FUZZ
@given(x=st.lists(st.floats(min_value=-1e6, max_value=1e6), min_size=1, max_size=200),
       frac=st.floats(min_value=0.0, max_value=1.0))
def test_lab_moving_mean_equals_numpy_convolve(x, frac):
    # the O(N) moving mean that replaced an O(N n) convolve (1 MHz records took minutes)
    from pillarflow.transient.scenarios.lab import _moving_mean_same

    arr = np.array(x)
    n = max(1, round(frac * arr.size))
    want = np.convolve(arr, np.ones(n) / n, mode="same")
    np.testing.assert_allclose(_moving_mean_same(arr, n), want, rtol=1e-9,
                               atol=1e-9 * max(1.0, float(np.abs(arr).max())))


def test_run_terrain_refuses_a_snapshot_interval_that_never_ends():
    """Issue 22: an interval of 1e-9 s (4e11 snapshots) ran for ever."""
    import numpy as np

    from pillarflow.errors import ParameterError
    from pillarflow.terrain.solver import run_terrain

    z = np.add.outer(np.zeros(10), -np.arange(20.0) * 5)
    h = np.zeros((10, 20))
    h[4:6, 3:5] = 1.0
    for kw in ({"snapshot_every_s": 1e-9}, {"checkpoint_every_s": 1e-9}):
        with pytest.raises(ParameterError, match="valid range"):
            run_terrain(z, 10.0, h, friction="snow", **kw)
