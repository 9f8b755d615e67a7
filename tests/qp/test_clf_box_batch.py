"""The batched exact CLF-box solver against the scalar one, row by row."""

from __future__ import annotations

import numpy as np
import pytest

from pdqp_gym.qp import QPError, solve_clf_box
from pdqp_gym.qp.clf_box_batch import ACTIVE, INACTIVE, INVALID, STATUS_NAMES, solve_clf_box_batch


@pytest.fixture(autouse=True, params=["compiled", "numpy"])
def backend(request, monkeypatch):
    """Every test on both solvers of ``solve_clf_box_batch``: compiled (Numba) and numpy."""
    from pdqp_gym.qp import clf_box_jit

    # The test install (the dev extra) has Numba: the compiled solver is always tested, never skipped.
    assert clf_box_jit.AVAILABLE or request.param != "compiled", (
        "Numba is missing: install the dev (or fast) extra"
    )
    monkeypatch.setattr(clf_box_jit, "AVAILABLE", request.param == "compiled")
    return request.param


def scalar_rows(u_ref, a, b, w, u_max):
    """The scalar solver on each row: (u, δ, status names)."""
    w = np.broadcast_to(w, (len(b),))
    u_max = np.broadcast_to(u_max, u_ref.shape)
    out = [solve_clf_box(r.tolist(), s.tolist(), float(c), float(wi), lim.tolist())
           for r, s, c, wi, lim in zip(u_ref, a, b, w, u_max)]  # fmt: skip
    return np.array([o[0] for o in out]), np.array([o[1] for o in out]), [o[3] for o in out]


def assert_rows_equal(u_ref, a, b, w, u_max, atol=1e-12):
    u, delta, status = solve_clf_box_batch(u_ref, a, b, w, u_max)
    u_s, delta_s, status_s = scalar_rows(u_ref, a, b, w, u_max)
    scale = 1.0 + np.abs(u_s).max(initial=0.0)
    np.testing.assert_allclose(u, u_s, rtol=0, atol=atol * scale)
    np.testing.assert_allclose(delta, delta_s, rtol=0, atol=atol * (1.0 + np.abs(delta_s).max(initial=0.0)))
    assert [STATUS_NAMES[int(s)] for s in status] == status_s
    return status


@pytest.mark.parametrize("m", [1, 2, 4, 6])
def test_random_batches_equal_the_scalar_solver(m, rng):
    """The scalar tests' random family (test_clf_box.random_qp), 4,000 rows per batch."""
    n = 4000
    u_max = rng.uniform(0.5, 5.0, (n, m))
    u_ref, a, b = rng.normal(0, 3, (n, m)), rng.normal(0, 2, (n, m)), rng.normal(0, 5, n)
    status = assert_rows_equal(u_ref, a, b, 1000.0, u_max)
    u, _, _ = solve_clf_box_batch(u_ref, a, b, 1000.0, u_max)
    at_limit = np.any(np.abs(u) >= u_max * (1 - 1e-12), axis=1)
    # Both kinds of activity are well represented, and together (the hard case).
    assert np.mean(status == ACTIVE) > 0.25 and np.mean(status == INACTIVE) > 0.25
    assert np.mean(at_limit & (status == ACTIVE)) > 0.1


def test_binding_rows_and_limits_of_the_cartpole_scale(rng):
    """|u_ref| ~ 100 against a ±100 box, CLF rows of the cart-pole's magnitude, with one shared u_max."""
    n, m = 5000, 2
    u_ref = rng.normal(0, 150, (n, m))
    a, b = rng.normal(0, 20, (n, m)), rng.normal(0, 2000, n)
    status = assert_rows_equal(u_ref, a, b, 1000.0, np.array([100.0, 100.0]))
    assert np.mean(status == ACTIVE) > 0.3


@pytest.mark.parametrize("a_scale, w", [(20.0, 1e3), (200.0, 1e3), (1e3, 1e6), (20.0, 1e5)])
def test_large_scales(a_scale, w, rng):
    """The scalar tests' large-scale family: both solvers agree to rounding of the row's terms."""
    n, m = 2000, 5
    u_ref, a = rng.normal(0, 100, (n, m)), rng.normal(0, a_scale, (n, m))
    b = rng.normal(0, 100 * a_scale, n)
    assert_rows_equal(u_ref, a, b, w, np.full(m, 100.0), atol=1e-12)


def test_known_answers_and_degenerate_rows():
    """The scalar tests' hand-made cases, in one batch (padded to m = 2 with inert coordinates)."""
    u_ref = np.array([[3.0, -1.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [1.0, 0.5]])
    a = np.array([[1.0, 0.0], [1.0, 0.0], [1.0, 1.0], [1e7, 1e-3], [1e7, -7e6], [0.0, 1.0]])
    b = np.array([-10.0, 1.0, 10.0, 5.0, 5.0, 1.0])
    u_max = np.array([[2.0, 2.0], [10.0, 10.0], [1.0, 1.0], [1.0, 1.0], [1.0, 1.0], [1.0, 1.0]])
    status = assert_rows_equal(u_ref, a, b, 1000.0, u_max)
    u, delta, _ = solve_clf_box_batch(u_ref, a, b, 1000.0, u_max)
    assert status[0] == INACTIVE and u[0].tolist() == [2.0, -1.0] and delta[0] == 0.0
    assert u[1, 0] == pytest.approx(-1000.0 / 1001.0, abs=1e-14) and delta[1] == pytest.approx(
        1 / 1001, abs=1e-15
    )
    assert u[2].tolist() == [-1.0, -1.0] and delta[2] == pytest.approx(8.0, abs=1e-12)
    assert u[5, 0] == 1.0
    assert np.all((a * u).sum(axis=1) + b <= delta + 1e-9)  # every CLF row holds up to δ


def test_per_row_weights(rng):
    n, m = 3000, 3
    w = 10.0 ** rng.uniform(1, 6, n)
    u_ref, a, b = rng.normal(0, 3, (n, m)), rng.normal(0, 2, (n, m)), rng.normal(0, 5, n)
    assert_rows_equal(u_ref, a, b, w, np.full(m, 2.0))


def test_kkt_conditions(rng):
    n, m = 3000, 4
    u_max = rng.uniform(0.5, 5.0, (n, m))
    u_ref, a, b = rng.normal(0, 3, (n, m)), rng.normal(0, 2, (n, m)), rng.normal(0, 5, n)
    u, delta, status = solve_clf_box_batch(u_ref, a, b, 1000.0, u_max)
    assert np.all(np.abs(u) <= u_max) and np.all(delta >= 0)
    assert np.all((a * u).sum(axis=1) + b - delta <= 1e-9)
    lam = 2000.0 * delta
    active = status == ACTIVE
    # Stationarity of the active rows, u = clip(u_ref − λ a / 2), and complementary slackness.
    np.testing.assert_allclose(u[active], np.clip(u_ref - 0.5 * lam[:, None] * a, -u_max, u_max)[active],
                               atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(((a * u).sum(axis=1) + b)[active], delta[active], atol=1e-9)


def test_non_finite_rows_are_flagged_and_leave_the_others_alone(rng):
    n, m = 500, 4
    u_ref, a, b = rng.normal(0, 3, (n, m)), rng.normal(0, 2, (n, m)), rng.normal(0, 5, n)
    clean = solve_clf_box_batch(u_ref, a, b, 1000.0, np.full(m, 2.0))
    bad = [3, 10, 11, 200]
    u_ref2, a2, b2 = u_ref.copy(), a.copy(), b.copy()
    u_ref2[3, 1] = np.nan
    a2[10, 0] = np.inf
    b2[11] = -np.inf
    u_ref2[200] = np.nan
    u, delta, status = solve_clf_box_batch(u_ref2, a2, b2, 1000.0, np.full(m, 2.0))
    keep = np.setdiff1d(np.arange(n), bad)
    np.testing.assert_array_equal(u[keep], clean[0][keep])
    np.testing.assert_array_equal(delta[keep], clean[1][keep])
    np.testing.assert_array_equal(status[keep], clean[2][keep])
    assert np.all(status[bad] == INVALID) and np.all(np.isnan(delta[bad]))
    # The fallback is the scalar controllers': clip(u_ref), 0 where u_ref is not finite.
    np.testing.assert_array_equal(u[3], np.r_[np.clip(u_ref[3, 0], -2, 2), 0.0, np.clip(u_ref[3, 2:], -2, 2)])
    np.testing.assert_array_equal(u[200], np.zeros(m))
    assert np.all(np.isfinite(u))
    with pytest.raises(QPError):  # the scalar solver raises where the batch flags
        solve_clf_box(u_ref2[3].tolist(), a2[3].tolist(), float(b2[3]), 1000.0, [2.0] * m)


def test_shapes_and_parameters_are_checked():
    z2, z1 = np.zeros((3, 2)), np.zeros(3)
    with pytest.raises(ValueError, match=r"psi1 \(3, 3\)"):
        solve_clf_box_batch(z2, np.zeros((3, 3)), z1, 1000.0, [1.0, 1.0])
    with pytest.raises(ValueError, match=r"psi0 \(4,\)"):
        solve_clf_box_batch(z2, z2, np.zeros(4), 1000.0, [1.0, 1.0])
    with pytest.raises(ValueError, match="u_max must have shape"):
        solve_clf_box_batch(z2, z2, z1, 1000.0, [1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="delta_weight"):
        solve_clf_box_batch(z2, z2, z1, 0.0, [1.0, 1.0])
    with pytest.raises(ValueError, match="u_max must be finite"):
        solve_clf_box_batch(z2, z2, z1, 1000.0, [1.0, -1.0])
    u, delta, status = solve_clf_box_batch(
        np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), 1000.0, [1.0, 1.0]
    )
    assert u.shape == (0, 2) and delta.shape == (0,) and status.shape == (0,)


def test_blocks_of_active_rows_give_the_same_answer(rng, monkeypatch):
    """Active rows are solved in cache-sized blocks; block boundaries must not change any row."""
    import pdqp_gym.qp.clf_box_batch as batch

    n, m = 1000, 4
    u_ref, a, b = rng.normal(0, 3, (n, m)), rng.normal(0, 2, (n, m)), rng.normal(0, 5, n)
    whole = solve_clf_box_batch(u_ref, a, b, 1000.0, np.full(m, 2.0))
    monkeypatch.setattr(batch, "CHUNK", 7)
    blocks = solve_clf_box_batch(u_ref, a, b, 1000.0, np.full(m, 2.0))
    for x, y in zip(whole, blocks):
        np.testing.assert_array_equal(x, y)


def test_torch_solver_equals_the_numpy_one(rng):
    """The optional torch version (the [rl] extra brings torch), float64 on the CPU."""
    torch = pytest.importorskip("torch")
    from pdqp_gym.qp.clf_box_torch import solve_clf_box_batch_torch

    n, m = 3000, 4
    u_ref, a, b = rng.normal(0, 3, (n, m)), rng.normal(0, 2, (n, m)), rng.normal(0, 5, n)
    u_ref[7, 2] = np.nan
    u_max = rng.uniform(0.5, 5.0, (n, m))
    ref = solve_clf_box_batch(u_ref, a, b, 1000.0, u_max)
    got = solve_clf_box_batch_torch(torch.tensor(u_ref), torch.tensor(a), torch.tensor(b), 1000.0,
                                    torch.tensor(u_max))  # fmt: skip
    np.testing.assert_allclose(got[0].numpy(), ref[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(got[1].numpy(), ref[1], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(got[2].numpy(), ref[2])
    with pytest.raises(ValueError, match="psi0"):
        solve_clf_box_batch_torch(torch.zeros(3, 2), torch.zeros(3, 2), torch.zeros(2), 1000.0, torch.ones(2))
