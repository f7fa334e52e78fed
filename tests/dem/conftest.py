import pytest

from pillarflow.dem.geometry import square_lattice
from pillarflow.dem.inputs import ContactModel, DemConfig


@pytest.fixture
def tiny_config():
    """One pillar (D = 4.4 d) in a 10 d × 10 d cell, h ≈ 2.5 d: ~240 grains."""
    return DemConfig(theta_deg=10.0, layout=square_lattice(10.0, 4.4), h_target=2.5,
                     contact=ContactModel(restitution=0.3), seed=3)


@pytest.fixture
def needs_lammps():
    """Skip unless the ``dem`` extra (lammps + mpich) is installed and loads."""
    pytest.importorskip("lammps")
    from pillarflow.dem._lammps_loader import available

    if not available():
        pytest.skip("LAMMPS cannot be loaded")
