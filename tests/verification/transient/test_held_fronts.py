"""Thin fronts meeting held material (issue 19), for every registered law, orders 1 and 2.

The cases are in ``held_front_cases.py`` (runnable as a script for the table). Bounds come
from physics, not from the code:

- speed: no grain released at rest on a plane of length L can move faster than the
  frictionless fall along all of it, √(2 g L sinθ) (2.215 m/s here);
- time step: a state whose speeds stay below that bound, with no layer thicker than the
  whole volume in one cell, has the CFL step ``dt_floor_s`` (1.2e-3 s in 1D, 5e-4 s in
  2D); before the fix the step fell to 1e-7 s;
- mass: the plane and the foot together keep the released mass to round-off, and held
  material can only slow the flow down, so no more mass leaves at the foot than without
  it, plus what the held material gave up (the front entrains the edge of a strip it
  passes; before the fix, material the pile's pressure had shot along left the plane);
- a dry cell carries no momentum;
- one step of a thin tip entering a dry cell next to a held pile: the cell was dry, so at
  first order it feels nothing of the pile in that step and moves exactly as without the
  pile (≈ +1 m/s; before: −7 to −764 m/s). At second order the second stage sees the cell
  wet and the pile's face open (HLL, no longer locked); the velocity then lies between the
  fastest upslope speed the pile's own edge can release, −2√(g cosθ h_pile) (the dry
  front of a dam break of the pile, Ritter), and the incoming speed plus what gravity and
  the tip's own pressure add in one step.
"""

import math

import numpy as np
import pytest
from held_front_cases import (
    PILE_TIP_M,
    THETA_DEG,
    G,
    front_beside_strip_2d,
    front_onto_pile_1d,
    second_release,
    speed_bound_m_s,
    tip_onto_pile_one_step,
)

from pillarflow.transient import FRICTION_LAWS

LAWS = sorted(FRICTION_LAWS)
BOUND = speed_bound_m_s()


def _common(out, free=None):
    assert out.finite
    assert out.speed_max < BOUND
    assert out.v_max < BOUND
    assert out.dt_min >= out.dt_floor
    assert out.budget_err < 1e-12
    assert out.dry_momentum_max == 0.0
    if free is not None:
        # no more leaves at the foot than without the held material, plus what the held
        # material itself gave up (in 2D the passing front entrains the strip's edge
        # across the open faces beside it; in 1D this is 0)
        assert out.out_frac <= free.out_frac + out.held_loss_frac + 1e-9


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("law", LAWS)
def test_front_onto_a_held_pile_1d(law, order):
    out = front_onto_pile_1d(law, order)
    assert out.probe_h_max > 1e-9  # the front (its tip at least) did reach the pile
    _common(out, front_onto_pile_1d(law, order, pile=False))


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("law", LAWS)
def test_front_beside_a_held_strip_2d(law, order):
    out = front_beside_strip_2d(law, order)
    assert out.probe_h_max > 1e-4  # the front did pass beside the strip
    _common(out, front_beside_strip_2d(law, order, strip=False))


@pytest.mark.parametrize("dims", [1, 2])
@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("law", LAWS)
def test_second_release_onto_an_arrested_deposit(law, order, dims):
    solver, state, v0, out, arrested = second_release(law, order, dims=dims)
    assert arrested  # the first release came to rest before the second one
    assert out.probe_h_max > 1e-4  # the surge reached the deposit
    _common(out)
    # a closed box: nothing leaves, the volume is kept to round-off
    assert abs(out.out_frac) < 1e-12
    assert state.volume_m3() == pytest.approx(v0, rel=1e-12)


@pytest.mark.parametrize("dims", [1, 2])
@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("law", LAWS)
def test_one_step_tip_next_to_a_held_pile(law, order, dims):
    theta = math.radians(THETA_DEG)
    u_in = 1.0
    for h_tip in (1e-5, 1e-6, 1e-7):
        u, dt, _ = tip_onto_pile_one_step(law, order, h_tip, u_tip_m_s=u_in, dims=dims)
        u_free, _, _ = tip_onto_pile_one_step(law, order, h_tip, u_tip_m_s=u_in, dims=dims,
                                              pile=False, dt_s=dt)
        # the upwind flux brings speed u + ½ g cosθ h/u; gravity adds at most g sinθ dt
        top = u_in + 0.5 * G * math.cos(theta) * h_tip / u_in + G * math.sin(theta) * dt
        assert 0.0 < u_free <= top
        if order == 1:
            assert u == pytest.approx(u_free, rel=1e-12)
        else:
            assert -2.0 * math.sqrt(G * math.cos(theta) * PILE_TIP_M) <= u <= top


@pytest.mark.parametrize("dims", [1, 2])
@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("law", LAWS)
def test_numba_equals_oracle_at_a_held_pile(law, order, dims):
    # the tip case exercises the locked faces with a dry side gaining mass
    _, dt, qa = tip_onto_pile_one_step(law, order, 1e-6, dims=dims)
    _, _, qb = tip_onto_pile_one_step(law, order, 1e-6, dims=dims, dt_s=dt, backend="numpy")
    scale = np.abs(qb).max(axis=(1, 2), keepdims=True)
    scale[scale == 0] = 1.0
    assert np.all(np.abs(qa - qb) <= 1e-12 * scale)
