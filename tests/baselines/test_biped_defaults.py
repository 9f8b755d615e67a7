"""The biped's documented defaults (baselines/defaults.py) recomputed from their rules; make() on
Biped5Step-v1."""

from __future__ import annotations

import numpy as np
import pytest

from pdqp_gym.baselines import make
from pdqp_gym.baselines.biped5_gains import damping_margin, k0_bounds, nominal_inertias, pdqp_gains
from pdqp_gym.baselines.defaults import (
    BIPED5,
    BIPED5_D_A,
    BIPED5_D_Y,
    BIPED5_OMEGA,
    BIPED5_WALK,
    ROBUST_BOUNDS_BIPED5,
    biped5_robust_bounds,
)
from pdqp_gym.baselines.mb_pdqp_underactuated import UnderactuatedModelBasedPDQP
from pdqp_gym.baselines.mf_pdqp import ModelFreePDQP
from pdqp_gym.references import default_gait


def test_gains_follow_the_apparent_inertia_rule():
    d_y, d_a = nominal_inertias(default_gait())
    np.testing.assert_allclose(d_y, BIPED5_D_Y, atol=1e-6)
    np.testing.assert_allclose(d_a, BIPED5_D_A, atol=1e-6)
    for name, kind in (("mb_pdqp", "mb"), ("mf_pdqp", "mf")):
        rule = pdqp_gains(BIPED5_OMEGA, kind, default_gait())
        for key in ("Kp", "Kd"):
            np.testing.assert_allclose(BIPED5[name][key], rule[key], rtol=1e-4)
        assert BIPED5[name]["k0"] == rule["k0"] == BIPED5_OMEGA / 4
    assert BIPED5["io_qp"]["eps"] == BIPED5["robust_io_qp"]["eps"] == pytest.approx(1.0 / BIPED5_OMEGA)
    for gains in (BIPED5["io_linearization"], BIPED5_WALK["io_linearization"]):  # ÿ = μ damped at ω, ζ = 1
        assert gains == {"Kp": BIPED5_OMEGA**2, "Kd": 2.0 * BIPED5_OMEGA}


@pytest.mark.parametrize("kind", ["mb", "mf"])
def test_the_default_bandwidth_keeps_a_margin_to_the_discrete_time_limit(kind):
    """dt·λmax(A K_d) ≤ 0.7 along the nominal step (explicit velocity feedback is unstable at 2)."""
    assert damping_margin(BIPED5_OMEGA, kind, default_gait()) <= 0.7


def test_k0_is_inside_the_papers_bounds():
    gait = default_gait()
    d_y, _ = nominal_inertias(gait)
    g = BIPED5["mb_pdqp"]
    from pdqp_gym.models import load

    model = load("biped5")
    _, _, J, _ = gait.outputs(model).evaluate(0.0, gait.q0, gait.qd0)
    D_y = np.linalg.inv(J @ np.linalg.inv(model.D(gait.q0)) @ J.T)
    b = k0_bounds(g["Kp"], g["Kd"], D_y)
    assert g["k0"] < b["eq32"] and g["k0"] <= b["eq17"] and g["k0"] < b["eq19"], b


def test_robust_bounds_cover_the_recomputed_model_error():
    d1, d2 = biped5_robust_bounds()
    assert np.all(np.asarray(ROBUST_BOUNDS_BIPED5["delta1_bar"]) >= np.asarray(d1))
    np.testing.assert_allclose(ROBUST_BOUNDS_BIPED5["delta1_bar"], d1, rtol=1e-3)
    np.testing.assert_allclose(ROBUST_BOUNDS_BIPED5["delta2_bar"], d2, atol=1e-3)  # (1/s − 1) I at s = 3


@pytest.mark.parametrize("name", ["io_linearization", "io_qp", "robust_io_qp", "mb_pdqp", "mf_pdqp"])
def test_make_builds_every_controller_for_the_biped(name, make_env):
    env = make_env("pdqp_gym/Biped5Step-v1", mass_scale=3.0)
    ctrl = make(name, env)
    assert ctrl.model.mass_scale == 1.0  # the nominal model, whatever the env simulates
    np.testing.assert_array_equal(ctrl.u_max, [5.0] * 4)
    _, info = env.reset(seed=0)
    u = ctrl(info["t"], info["q"], info["qd"])
    assert u.shape == (4,) and np.all(np.abs(u) <= 5.0)
    expected = {"mb_pdqp": UnderactuatedModelBasedPDQP, "mf_pdqp": ModelFreePDQP}.get(name)
    if expected is not None:
        assert isinstance(ctrl, expected)
    assert ctrl.parameters()["name"] == name


def test_make_rejects_controllers_without_a_biped_version(make_env):
    env = make_env("pdqp_gym/Biped5Step-v1")
    with pytest.raises(ValueError, match="not available for robot 'biped5'"):
        make("pd_gravity", env)


# ---------------------------------------------------------------------------- the walking gait's defaults
def test_walking_gait_defaults_follow_the_same_rules():
    """BIPED5_WALK: the one-step gait's rule (ω, D̄ at q0, k0, ε) applied to the walking gait."""
    from pdqp_gym.baselines.defaults import (
        BIPED5_WALK,
        BIPED5_WALK_D_A,
        BIPED5_WALK_D_Y,
        ROBUST_BOUNDS_BIPED5_WALK,
    )
    from pdqp_gym.references import walking_gait

    gait = walking_gait()
    d_y, d_a = nominal_inertias(gait)
    np.testing.assert_allclose(d_y, BIPED5_WALK_D_Y, atol=1e-6)
    np.testing.assert_allclose(d_a, BIPED5_WALK_D_A, atol=1e-6)
    for name, kind in (("mb_pdqp", "mb"), ("mf_pdqp", "mf")):
        rule = pdqp_gains(BIPED5_OMEGA, kind, gait)
        for key in ("Kp", "Kd"):
            np.testing.assert_allclose(BIPED5_WALK[name][key], rule[key], rtol=1e-4)
        assert BIPED5_WALK[name]["k0"] == BIPED5_OMEGA / 4
        assert damping_margin(BIPED5_OMEGA, kind, gait) <= 0.7
    assert BIPED5_WALK["io_qp"] == BIPED5["io_qp"]
    d1, d2 = biped5_robust_bounds(gait=gait)
    assert np.all(np.asarray(ROBUST_BOUNDS_BIPED5_WALK["delta1_bar"]) >= np.asarray(d1))
    np.testing.assert_allclose(ROBUST_BOUNDS_BIPED5_WALK["delta1_bar"], d1, rtol=1e-3)
    np.testing.assert_allclose(ROBUST_BOUNDS_BIPED5_WALK["delta2_bar"], d2, atol=1e-3)


@pytest.mark.parametrize("env_id", ["pdqp_gym/Biped5Step-v2", "pdqp_gym/Biped5Walk-v0"])
def test_make_uses_the_walking_gait_defaults_on_its_envs(env_id, make_env):
    from pdqp_gym.baselines.defaults import BIPED5_WALK

    env = make_env(env_id)
    assert env.unwrapped.reference.name == "walking"
    for name in ("io_qp", "robust_io_qp", "mb_pdqp", "mf_pdqp"):
        ctrl = make(name, env)
        params = ctrl.parameters()
        for key, value in BIPED5_WALK[name].items():
            if key in params:
                got = np.asarray(params[key], float)
                want = np.asarray(value, float)
                np.testing.assert_allclose(np.diag(got) if got.ndim == 2 and want.ndim == 1 else got, want)
    assert make("mf_pdqp", env).clock is not None
