"""Unit tests of the terrain solver's API: inputs, result fields, friction laws, forest
presets, breakage, detrainment, energy bookkeeping, checkpoint and resume."""

import math

import numpy as np
import pytest

from pillarflow.errors import DataFormatError, ParameterError
from pillarflow.laws import law_names
from pillarflow.terrain import Breakage, Detrainment, ForestDrag, run_terrain
from pillarflow.terrain.forest import MOT_VOELLMY_DRAG, parse_drag
from pillarflow.terrain.presets import preset
from pillarflow.transient.friction import make_friction

DX = 5.0


def slope_case(ny=24, nx=60, theta_deg=32.0):
    y, x = np.mgrid[0:ny, 0:nx] * DX
    z = -x * math.tan(math.radians(theta_deg)) + 0.004 * (y - y.mean()) ** 2
    rel = np.zeros((ny, nx))
    rel[9:15, 4:10] = 1.5
    return z, rel


def voellmy():
    return preset("snow").friction()


def run(**kw):
    z, rel = slope_case()
    args = dict(friction=voellmy(), t_end_s=20.0, snapshot_every_s=5.0)
    args.update(kw)
    return run_terrain(z, DX, rel, **args)


def test_result_fields_are_consistent():
    r = run()
    assert r.peak_thickness_m.shape == r.elevation_m.shape
    np.testing.assert_allclose(r.peak_pressure_kPa, 200.0 * r.peak_speed_m_s ** 2 / 1000.0)
    never = r.peak_thickness_m <= 0.01
    assert np.all(np.isnan(r.travel_time_s[never]))
    assert np.all(r.travel_time_s[~never] >= 0.0)
    assert np.all(r.travel_time_s[~never] <= r.t_stop_s)
    assert np.all(r.peak_thickness_m >= r.final_thickness_m)
    assert r.time_s[0] == 0.0 and r.time_s[-1] == r.t_stop_s
    assert len(r.time_s) == r.n_steps + 1 == len(r.kinetic_energy_J)
    assert r.snapshot_time_s[0] == 0.0 and r.snapshot_time_s[-1] == r.t_stop_s
    assert r.snapshot_thickness_m.shape[1:] == r.elevation_m.shape
    assert r.cell_updates > 0 and r.cell_updates < r.n_steps * r.elevation_m.size
    assert r.affected_area_m2() > 0
    assert r.energy_forest_J == 0.0 and r.energy_bed_J > 0.0


def test_kinetic_energy_stop():
    r = run(t_end_s=400.0, ke_stop_fraction=0.05)
    assert r.stop_reason == "kinetic_energy"
    ke = r.kinetic_energy_J
    assert ke[-1] < 0.05 * ke.max() <= ke[-2]


@pytest.mark.parametrize("law", law_names())
def test_every_registered_law_runs_and_conserves_mass(law):
    from pillarflow.laws import make_law

    # 32° slope; friction at tan 20° where the law has a Coulomb-like μ
    over = {"coulomb": {"delta_deg": 20.0}, "voellmy": {"mu": 0.2}}.get(law, {})
    r = run(friction=make_law(law, **over), t_end_s=5.0, snapshot_every_s=None)
    assert r.mass_balance_rel_error < 1e-12
    assert r.max_speed_m_s > 0.5
    assert np.all(r.final_thickness_m >= 0)


def test_raster_friction_equal_to_the_constant_law():
    z, rel = slope_case()
    a = run_terrain(z, DX, rel, friction=voellmy(), t_end_s=10.0, snapshot_every_s=None)
    b = run_terrain(z, DX, rel, friction=voellmy(), t_end_s=10.0, snapshot_every_s=None,
                    mu_raster=np.full(z.shape, 0.155), xi_raster=np.full(z.shape, 4000.0))
    np.testing.assert_allclose(b.peak_thickness_m, a.peak_thickness_m, rtol=1e-9, atol=1e-12)
    # more friction in a band stops the flow earlier
    mu = np.full(z.shape, 0.155)
    mu[:, 25:] = 0.6
    c = run_terrain(z, DX, rel, friction=voellmy(), t_end_s=10.0, snapshot_every_s=None,
                    mu_raster=mu)
    reach = lambda r: np.nonzero(r.peak_thickness_m.max(axis=0) > 0.01)[0].max()  # noqa: E731
    assert reach(c) < reach(a)


def runout_case():
    """32° for 150 m, then flat: nothing leaves the grid."""
    ny, nx = 24, 90
    y, x = np.mgrid[0:ny, 0:nx] * DX
    z = -np.minimum(x, 150.0) * math.tan(math.radians(32.0)) + 0.004 * (y - y.mean()) ** 2
    rel = np.zeros((ny, nx))
    rel[9:15, 4:10] = 1.5
    return z, rel


def test_forest_brakes_and_books_its_energy():
    z, rel = runout_case()
    nd = np.zeros(z.shape)
    nd[:, 20:40] = 0.05
    bare = run_terrain(z, DX, rel, friction=voellmy(), t_end_s=60.0, snapshot_every_s=None)
    forest = run_terrain(z, DX, rel, friction=voellmy(), t_end_s=60.0, snapshot_every_s=None,
                         forest_nd_per_m=nd, drag="paper")
    assert forest.max_speed_m_s <= bare.max_speed_m_s
    assert forest.peak_speed_m_s[:, 40:].max() < bare.peak_speed_m_s[:, 40:].max()
    assert bare.volume_out_m3[-1] == 0.0 and forest.volume_out_m3[-1] == 0.0
    assert forest.energy_forest_J > 0.0
    # the friction and drag cannot remove more energy than the flow released: gravity
    # (Σ ρ g z h A_bed) and pressure (Σ ½ ρ g cosθ h² A_bed), less the kinetic energy left;
    # the rest is the numerical dissipation of the fluxes (measured: 90 % bare, 95 % forest)
    for r in (bare, forest):
        a_bed = DX * DX / r.cos_theta

        def budget(h, r=r, a_bed=a_bed):
            return np.sum(200.0 * 9.81 * (h * z + 0.5 * r.cos_theta * h * h) * a_bed)

        released = budget(rel) - budget(r.final_thickness_m) - r.kinetic_energy_J[-1]
        booked = r.energy_bed_J + r.energy_forest_J
        assert 0.7 * released < booked <= released
    assert forest.mass_balance_rel_error < 1e-12


def test_drag_presets_and_mot_voellmy_mapping():
    assert parse_drag("paper").beta == 1.5 and parse_drag("paper").cd == 3.0
    assert MOT_VOELLMY_DRAG.beta == 1.25 and MOT_VOELLMY_DRAG.cd == 0.5
    assert parse_drag("avaframe").beta == 0.0
    with pytest.raises(ParameterError, match="drag"):
        parse_drag("nope")
    # MoT-Voellmy: Δμ = 1.25 cosθ nD h and Δk = 0.5 cosθ nD h (c_D = 1, n per map area)
    # equal n_b D (β g cosθ h² + C_d h u²)/(g cosθ h) and n_b D C_d h with n_b = n cosθ
    th, nd, h, u, g = math.radians(30), 0.02, 1.3, 12.0, 9.81
    c = math.cos(th)
    tau_mot = 1.25 * c * nd * h * g * c * h + 0.5 * c * nd * h * u * u
    d = MOT_VOELLMY_DRAG
    tau_ours = nd * c * (d.beta * g * c * h * h + d.cd * h * u * u)
    assert tau_ours == pytest.approx(tau_mot, rel=1e-14)


def test_stems_and_diameter_equal_nd():
    z, rel = slope_case()
    kw = dict(friction=voellmy(), t_end_s=10.0, snapshot_every_s=None)
    a = run_terrain(z, DX, rel, forest_nd_per_m=0.03, **kw)
    b = run_terrain(z, DX, rel, forest_stems_per_m2=0.1, tree_diameter_m=0.3, **kw)
    np.testing.assert_allclose(a.peak_thickness_m, b.peak_thickness_m, rtol=1e-12,
                               atol=1e-14)


def test_breakage_and_detrainment():
    z, rel = slope_case()
    kw = dict(friction=voellmy(), t_end_s=30.0, snapshot_every_s=None,
              forest_stems_per_m2=0.1, tree_diameter_m=0.2)
    strong = run_terrain(z, DX, rel, breakage=Breakage(modulus_of_rupture_pa=1e12), **kw)
    weak = run_terrain(z, DX, rel, breakage=Breakage(modulus_of_rupture_pa=1e3), **kw)
    assert not strong.broken_stems_mask.any()
    assert weak.broken_stems_mask.any()
    assert not np.any(weak.broken_stems_mask & (weak.peak_speed_m_s == 0))
    assert weak.max_speed_m_s >= strong.max_speed_m_s
    det = run_terrain(z, DX, rel, detrainment=Detrainment(k_pa=2000.0), **kw)
    assert det.volume_detrained_m3[-1] > 0
    assert det.mass_balance_rel_error < 1e-12
    vd = np.sum(det.detrained_thickness_m * DX * DX / det.cos_theta)
    assert vd == pytest.approx(det.volume_detrained_m3[-1], rel=1e-12)
    with pytest.raises(ParameterError, match="diameter"):
        run_terrain(z, DX, rel, friction=voellmy(), forest_nd_per_m=0.02,
                    breakage=Breakage())


@pytest.mark.parametrize("order", [1, 2])
def test_checkpoint_resume_equals_the_uninterrupted_run(tmp_path, order):
    z, rel = slope_case()
    kw = dict(friction=voellmy(), t_end_s=12.0, snapshot_every_s=3.0, order=order)
    full = run_terrain(z, DX, rel, **kw)
    ck = tmp_path / "ck.npz"
    calls = []

    def kill(t, te, k):  # a run killed after t = 6 s leaves its checkpoint behind
        calls.append(t)
        if t > 6.0:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_terrain(z, DX, rel, **kw, checkpoint_path=ck, checkpoint_every_s=3.0,
                    progress=kill)
    assert ck.exists()
    resumed = run_terrain(z, DX, rel, **kw, checkpoint_path=ck, checkpoint_every_s=3.0,
                          resume=True)
    for f in ("peak_thickness_m", "peak_speed_m_s", "final_thickness_m", "time_s",
              "kinetic_energy_J", "snapshot_time_s", "snapshot_thickness_m"):
        assert np.array_equal(getattr(full, f), getattr(resumed, f), equal_nan=True), f
    assert np.array_equal(full.travel_time_s, resumed.travel_time_s, equal_nan=True)
    assert full.n_steps == resumed.n_steps and full.cell_updates == resumed.cell_updates
    # another case refuses the checkpoint
    with pytest.raises(DataFormatError, match="another case"):
        run_terrain(z, DX, rel * 2, **kw, checkpoint_path=ck, resume=True)


@pytest.mark.parametrize(("kw", "match"), [
    ({"density_kg_m3": -1.0}, "density_kg_m3"),
    ({"t_end_s": 0.0}, "t_end_s"),
    ({"order": 3}, "order"),
    ({"ke_stop_fraction": 1.5}, "ke_stop_fraction"),
    ({"forest_nd_per_m": -0.1}, "forest_nd_per_m"),
    ({"mu_raster": np.zeros((24, 60))}, "mu_raster"),
    ({"drag": "bogus"}, "drag"),
    ({"friction": "no_such_law"}, "friction"),
    ({"cfl": 0.9}, "cfl"),
])
def test_bad_inputs_name_the_parameter(kw, match):
    z, rel = slope_case()
    args = dict(friction=voellmy(), t_end_s=1.0)
    args.update(kw)
    with pytest.raises(ParameterError, match=match):
        run_terrain(z, DX, rel, **args)


def test_bad_rasters():
    z, rel = slope_case()
    f = voellmy()
    bad = z.copy()
    bad[3, 4] = np.nan
    with pytest.raises(ParameterError, match=r"elevation_m\[3, 4\]"):
        run_terrain(bad, DX, rel, friction=f)
    with pytest.raises(ParameterError, match="release_thickness_m has shape"):
        run_terrain(z, DX, rel[:, :-1], friction=f)
    with pytest.raises(ParameterError, match="empty"):
        run_terrain(z, DX, 0 * rel, friction=f)
    with pytest.raises(ParameterError, match="release_thickness_m contains"):
        run_terrain(z, DX, -rel, friction=f)
    with pytest.raises(ParameterError, match="mu_raster / xi_raster need"):
        run_terrain(z, DX, rel, friction=make_friction("mu_i"), mu_raster=np.ones(z.shape))
    with pytest.raises(ParameterError, match="cell_size_m"):
        run_terrain(z, 0.0, rel, friction=f)


def test_friction_by_preset_or_law_name():
    z, rel = slope_case()
    kw = dict(t_end_s=5.0, snapshot_every_s=None)
    a = run_terrain(z, DX, rel, friction="snow", **kw)
    b = run_terrain(z, DX, rel, friction=voellmy(), **kw)
    np.testing.assert_array_equal(a.peak_thickness_m, b.peak_thickness_m)
    c = run_terrain(z, DX, rel, friction="coulomb", **kw)  # registry defaults: tan θ1
    assert c.parameters["friction"] == "coulomb"


def test_custom_drag_object():
    d = ForestDrag(beta=0.0, cd=0.0)
    z, rel = slope_case()
    a = run_terrain(z, DX, rel, friction=voellmy(), t_end_s=5.0, snapshot_every_s=None)
    b = run_terrain(z, DX, rel, friction=voellmy(), t_end_s=5.0, snapshot_every_s=None,
                    forest_nd_per_m=0.05, drag=d)
    np.testing.assert_array_equal(a.peak_thickness_m, b.peak_thickness_m)
