"""Ghost layers of grids narrower than the ghost width (nx or ny < 2): interior cells only."""

import itertools

import numpy as np
import pytest

from pillarflow.transient import boundaries as bnd
from pillarflow.transient import numerics_numba as nb

NG = nb.NG
KINDS = (bnd.BC.PERIODIC, bnd.BC.WALL, bnd.BC.OUTFLOW, bnd.BC.INFLOW)


@pytest.mark.parametrize(("nx", "ny"), [(1, 1), (1, 3), (4, 1), (2, 2), (5, 3)])
def test_ghosts_come_from_the_interior_and_backends_agree(nx, ny):
    rng = np.random.default_rng(nx * 10 + ny)
    for codes in itertools.product(KINDS, repeat=4):
        codes = np.array(codes, dtype=np.int64)
        q = np.full((3, ny + 2 * NG, nx + 2 * NG), np.nan)  # ghosts start unset
        q[:, NG:NG + ny, NG:NG + nx] = rng.uniform(0.5, 1.5, (3, ny, nx))
        a, b = q.copy(), q.copy()
        nb.fill_ghosts(a, codes, True)
        bnd.fill_ghosts(b, codes, 2)
        assert np.isfinite(a).all(), codes  # no ghost copied from an unfilled ghost
        np.testing.assert_array_equal(a, b)
        if nx == 1 and ny == 1:
            # a single cell: every ghost is that cell, up to the sign of the normal momentum
            assert np.array_equal(np.abs(a[0]), np.full_like(a[0], q[0, NG, NG]))
