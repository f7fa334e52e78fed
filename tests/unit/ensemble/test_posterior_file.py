"""Reading a fit's posterior from fit JSON (current and full-covariance formats)."""

import json

import numpy as np
import pytest

from pillarflow.ensemble.posterior import load_posterior
from pillarflow.errors import DataFormatError

FLOW = {"kind": "flow", "I0": 0.35, "I0_std": 0.007, "beta": 1.5, "beta_std": 0.018,
        "cd": 2.8, "cd_std": 0.15, "free": ["I0", "beta", "cd"],
        "correlation": {"names": ["I0", "beta", "cd"],
                        "matrix": [[1, 0.76, 0.58], [0.76, 1, 0.04], [0.58, 0.04, 1]]}}


def test_reproduce_style_file_picks_the_inertial_flow_fit(tmp_path):
    p = tmp_path / "fits.json"
    p.write_text(json.dumps({"hstop": {"kind": "hstop"}, "flow_noninertial":
                             {**FLOW, "free": ["I0", "beta"], "correlation":
                              {"names": ["I0", "beta"], "matrix": [[1, 0.5], [0.5, 1]]}},
                             "flow_inertial": FLOW}))
    post = load_posterior(p)
    assert post.names == ("i0", "beta", "cd")
    assert np.allclose(post.std, [0.007, 0.018, 0.15])
    assert post.correlation[0, 1] == pytest.approx(0.76)
    assert load_posterior(p, "flow_noninertial").names == ("i0", "beta")


def test_full_covariance_format(tmp_path):
    cov = [[4e-4, 1e-4], [1e-4, 9e-2]]
    p = tmp_path / "fit.json"
    p.write_text(json.dumps({"kind": "flow", "param_names": ["beta", "cd"],
                             "values": [1.4, 2.9], "covariance": cov}))
    post = load_posterior(p)
    assert post.names == ("beta", "cd") and np.allclose(post.cov, cov)
    assert np.allclose(post.mean, [1.4, 2.9])


@pytest.mark.parametrize("text", ["not json", "[1, 2]", '{"a": 1}',
                                  '{"kind": "flow", "free": ["beta"]}'])
def test_not_a_fit_result_is_refused(tmp_path, text):
    p = tmp_path / "bad.json"
    p.write_text(text)
    with pytest.raises(DataFormatError) as exc:
        load_posterior(p)
    assert "\n" not in str(exc.value)


def test_joint_block_with_the_friction_angles_is_used(tmp_path):
    cov = np.diag([0.01, 0.04, 4.9e-5, 3.2e-4, 2.2e-2])
    cov[0, 3] = cov[3, 0] = 0.5 * np.sqrt(0.01 * 3.2e-4)
    fit = {"kind": "flow", "param_names": ["I0", "beta", "cd"], "values": [0.35, 1.5, 2.8],
           "covariance": cov[2:, 2:].tolist(),
           "joint": {"param_names": ["theta1_deg", "theta2_deg", "I0", "beta", "cd"],
                     "values": [22.2, 36.6], "covariance": cov.tolist()}}
    p = tmp_path / "fit.json"
    p.write_text(json.dumps(fit))
    post = load_posterior(p)
    assert post.names == ("theta1_deg", "theta2_deg", "i0", "beta", "cd")
    assert np.allclose(post.mean, [22.2, 36.6, 0.35, 1.5, 2.8])
    assert np.allclose(post.cov, cov)


def test_posterior_of_a_real_flow_fit_with_uncertain_angles(tmp_path):
    from pillarflow.fitting import FrictionAngles, fit_flow_sequence, synthetic_flow

    ang = FrictionAngles.from_std(theta1_deg=22.2, theta2_deg=36.6, theta1_std_deg=0.1,
                                  theta2_std_deg=0.8, correlation=0.5)
    fit = fit_flow_sequence(synthetic_flow(seed=1), n_boot=0, angles=ang)
    p = tmp_path / "fit.json"
    p.write_text(json.dumps(fit.to_dict()))
    post = load_posterior(p)
    names = list(post.names)
    assert names[:2] == ["theta1_deg", "theta2_deg"] and set(names[2:]) == {"i0", "beta", "cd"}
    assert np.allclose(post.mean[:2], [22.2, 36.6])
    j = {"i0": "I0", "beta": "beta", "cd": "cd"}
    for k, n in enumerate(names[2:], start=2):
        assert post.mean[k] == pytest.approx(fit.value(j[n]))
    # the fit's own block is the lower-right of the joint covariance
    lo = post.cov[2:, 2:]
    order = [fit.free_names.index(j[n]) for n in names[2:]]
    assert np.allclose(lo, np.asarray(fit.covariance)[np.ix_(order, order)], rtol=1e-9)
    assert post.cov[0, 1] == pytest.approx(0.5 * 0.1 * 0.8)


def test_fixed_parameters_of_the_fit_go_with_every_draw(tmp_path):
    from pillarflow.ensemble.distributions import build_space
    from pillarflow.errors import ParameterError

    fit = {"kind": "flow", "I0": 0.4, "beta": 2.0, "cd": 0.0, "theta1_deg": 21.0,
           "free": ["I0", "beta"], "fixed": ["theta1_deg", "cd"], "param_names": ["I0", "beta"],
           "values": [0.4, 2.0], "covariance": [[1e-4, 0.0], [0.0, 4e-4]]}
    p = tmp_path / "fits.json"
    p.write_text(json.dumps({"flow_noninertial": fit}))
    post = load_posterior(p, "flow_noninertial")
    assert post.names == ("i0", "beta") and post.fixed == {"theta1_deg": 21.0, "cd": 0.0}
    sample = build_space((), post).sample(64, 3)
    assert np.all(sample.values["cd"] == 0.0) and np.all(sample.values["theta1_deg"] == 21.0)
    assert sample.values["beta"].std() > 0           # the free ones are drawn
    # the marginal keeps them; a scenario without the friction angles drops only those
    assert post.marginal(["beta"]).fixed == post.fixed
    assert post.keep_fixed(("beta", "cd", "i0")).fixed == {"cd": 0.0}
    # varying a parameter the fit held fixed is refused, not silently overridden
    with pytest.raises(ParameterError, match="'cd' is given twice"):
        build_space(["cd=0:3"], post)
