"""The fuzzy neural network on its own (controllers.fnn; controller.md section 4).

Supervised Hermite benchmark beside D-FNN, softmax-normalized firing far from every centre, the
growth criteria, rule storage, new-rule weights, the GD-FNN options (off by default), option and
input checks, and the bounded window behind the least-squares re-solve.
"""

import math

import numpy as np
import pytest

from controllers import FNN, ConfigError, FNNConfig, MeasurementError

# D-FNN (Wu & Er 2000) on the same benchmark: 6 rules, training RMSE 0.0056
DFNN_RULES, DFNN_RMSE = 6, 0.0056
HERMITE = dict(sigma=0.1, k_md=0.083, k_e=0.02)  # controllers/README.md, "Hermite benchmark"


def hermite(x):
    return 1.1 * (1.0 - x + 2.0 * x**2) * np.exp(-(x**2) / 2.0)


def hermite_samples():
    X = np.random.default_rng(0).uniform(-4.0, 4.0, 200)
    return X, hermite(X)


def train_hermite(passes=1, **options):
    X, T = hermite_samples()
    net = FNN(1, 1, 4.0, **{**HERMITE, **options})
    results = [net.learn([x], [t]) for _ in range(passes) for x, t in zip(X, T, strict=True)]
    return net, results


def rmse(net, x):
    return float(np.sqrt(np.mean((net.predict(x[:, None])[:, 0] - hermite(x)) ** 2)))


GRID = np.linspace(-4.0, 4.0, 401)


# ---------------------------------------------------------------------------- Hermite benchmark
def test_hermite_benchmark_beside_dfnn():
    net, _ = train_hermite()
    X, _ = hermite_samples()
    train, grid = rmse(net, X), rmse(net, GRID)
    print(
        f"\nHermite, one pass of 200 samples (x_max 4, sigma 0.1, k_md 0.083, k_e 0.02):\n"
        f"  ours (zero-order): {net.n_rules} rules, RMSE {train:.4f} (training), "
        f"{grid:.4f} (401-point grid)\n"
        f"  D-FNN (first-order, adapted widths): {DFNN_RULES} rules, RMSE {DFNN_RMSE}"
    )
    # controller.md expects about 15-18 zero-order rules at fixed sigma and RMSE ~0.017
    assert 10 <= net.n_rules <= 20
    assert train < 0.02
    assert grid < 0.025
    # the rules cover the whole interval: every grid point within 2 widths of some centre
    gap = np.min(np.abs(GRID[:, None] / 4.0 - net.centres[:, 0][None, :]), axis=1)
    assert gap.max() < 0.2


def test_hermite_with_gd_fnn_options_stays_within_the_bound():
    """The README's option rows: each still meets the benchmark bound, pruning removes rules."""
    base, _ = train_hermite()
    decay, _ = train_hermite(decay_horizon=100, k_e_start=0.5, k_md_start=0.25)
    pruned, res = train_hermite(prune=True, k_err=1e-4)
    X, _ = hermite_samples()
    for name, net in (("decaying thresholds", decay), ("ERR pruning", pruned)):
        print(f"\n  {name}: {net.n_rules} rules, RMSE {rmse(net, X):.4f} / {rmse(net, GRID):.4f}")
        assert 10 <= net.n_rules <= 20 and rmse(net, X) < 0.02 and rmse(net, GRID) < 0.025
    assert sum(r.n_pruned for r in res) > 0
    assert pruned.n_rules < base.n_rules


# ---------------------------------------------------------------------------- softmax firing
def test_softmax_firing_is_finite_far_from_every_centre():
    rng = np.random.default_rng(1)
    n_in, n_out = 20, 6
    net = FNN(n_in, n_out, np.full(n_in, 2.0), sigma=0.1)
    C = rng.uniform(0.2, 1.0, (8, n_in))
    W = rng.normal(0.0, 100.0, (8, n_out))
    for c, w in zip(C, W, strict=True):
        net.add_rule(c, w)
    x = np.full(n_in, -2.0)  # x_bar = -1 everywhere: d^2 >= 20 * 1.2^2 from every centre
    x_bar = net.scale(x)
    d2 = np.sum((x_bar - C) ** 2, axis=1)
    with np.errstate(under="ignore"):
        assert np.all(np.exp(-d2 / 0.1**2) == 0.0)  # the raw phi_j all underflow
    with np.errstate(divide="raise", invalid="raise", over="raise"):
        psi, d_min = net.firing(x_bar)
        y = net.predict(x)
        Y = net.predict(np.stack([x, x, 0.5 * x]))
    assert np.all(np.isfinite(psi)) and np.all(psi >= 0.0)
    assert psi.sum() == pytest.approx(1.0, abs=1e-12)
    assert int(np.argmax(psi)) == int(np.argmin(d2))  # the nearest rule dominates
    assert d_min == pytest.approx(math.sqrt(d2.min()), rel=1e-12)
    np.testing.assert_allclose(y, psi @ W, rtol=1e-12)
    assert np.all(np.isfinite(y))
    assert np.all(np.abs(y) <= np.max(np.abs(W), axis=0) * (1 + 1e-12))  # convex combination
    np.testing.assert_allclose(Y[0], y, rtol=1e-12)
    np.testing.assert_allclose(Y[1], y, rtol=1e-12)
    assert np.all(np.isfinite(Y))
    # learning there works too: the sample is uncovered, so it becomes a rule
    with np.errstate(divide="raise", invalid="raise", over="raise"):
        r = net.learn(x, np.full(n_out, 1e3))
    assert r.rule_added and np.all(np.isfinite(net.W_hat))
    np.testing.assert_allclose(net.centres[-1], x_bar)


def test_empty_network_predicts_zero():
    net = FNN(3, 2, 1.0)
    assert net.n_rules == 0
    np.testing.assert_array_equal(net.predict([0.1, 0.2, 0.3]), np.zeros(2))
    np.testing.assert_array_equal(net.predict(np.zeros((4, 3))), np.zeros((4, 2)))
    psi, d_min = net.firing(np.zeros(3))
    assert psi.shape == (0,) and d_min == math.inf


# ---------------------------------------------------------------------------- growth criteria
def test_a_rule_is_added_only_when_both_criteria_hold():
    # input 2 is scaled by 10: distances are judged in scaled units
    net = FNN(2, 2, [1.0, 10.0], k_e=1.0, k_md=0.083)
    r = net.learn([0.0, 0.0], [0.5, 0.5])  # ||e|| = 0.71 < k_e
    assert not r.rule_added and net.n_rules == 0
    r = net.learn([0.0, 0.0], [0.8, 0.8])  # each |e_k| < k_e but ||e|| = 1.13 > k_e
    assert r.rule_added and net.n_rules == 1
    np.testing.assert_array_equal(net.centres, [[0.0, 0.0]])

    def learn_with_error(x, e):
        y0 = net.predict(x)
        r = net.learn(x, y0 + np.asarray(e))
        np.testing.assert_allclose(r.error, e, atol=1e-12)  # error is target - prediction before
        return r

    big, small = [5.0, 0.0], [0.9, 0.0]
    assert not learn_with_error([0.05, 0.0], big).rule_added  # d = 0.05 < k_md
    assert not learn_with_error([0.0, 0.5], big).rule_added  # raw 0.5, scaled 0.05 < k_md
    assert not learn_with_error([0.3, 0.0], small).rule_added  # far, but ||e|| < k_e
    assert net.n_rules == 1
    # Euclidean distance: 0.06 per input < k_md, but sqrt(2) * 0.06 = 0.085 > k_md
    r = learn_with_error([0.06, 0.6], big)
    assert r.rule_added and r.n_rules == 2
    np.testing.assert_allclose(net.centres[-1], [0.06, 0.06])
    r = learn_with_error([0.3, 0.0], big)  # far and large: added
    assert r.rule_added and net.n_rules == 3
    d = np.linalg.norm(net.centres[:, None] - net.centres[None], axis=2)
    assert d[np.triu_indices(3, 1)].min() > 0.083


def test_growth_stops_when_the_same_samples_are_revisited():
    net, res = train_hermite(passes=3)
    counts = [res[199].n_rules, res[399].n_rules, res[599].n_rules]
    print(f"\nHermite rule count after passes 1, 2, 3: {counts}")
    assert counts[0] == counts[1] == counts[2]
    assert not any(r.rule_added for r in res[200:])


def test_a_revisited_trajectory_adds_no_rule_after_its_first_lap():
    """20 inputs, targets always far off (the error criterion always holds, as in the controller):
    growth is governed by the distance criterion, and a periodic input adds rules in lap 1 only."""
    rng = np.random.default_rng(2)
    n_in = 20
    net = FNN(n_in, 6, 1.0, k_e=1.0)
    phase = rng.uniform(0, 2 * np.pi, n_in)
    lap = np.stack([0.6 * np.sin(2 * np.pi * k / 150 + phase) for k in range(150)])
    counts = []
    for _ in range(5):
        for x in lap:
            net.learn(x, rng.normal(0.0, 1e3, 6))
        counts.append(net.n_rules)
    print(f"\n20-D periodic input, rule count after each lap: {counts}")
    assert 1 < counts[0] < len(lap)
    assert counts == [counts[0]] * 5
    C = net.centres
    d = np.linalg.norm(C[:, None] - C[None], axis=2)
    assert d[np.triu_indices(len(C), 1)].min() > 0.083  # centres are k_md apart


def test_max_rules_caps_the_count():
    net, res = train_hermite(max_rules=5)
    assert net.n_rules == 5
    assert sum(r.rule_added for r in res) == 5
    assert all(r.n_rules <= 5 for r in res)
    with pytest.raises(ConfigError, match="max_rules"):
        net.add_rule([0.0], [0.0])
    none, _ = train_hermite(max_rules=0)
    assert none.n_rules == 0
    np.testing.assert_array_equal(none.predict(GRID[:, None]), 0.0)


def test_storage_doubles_without_changing_predictions():
    X, T = hermite_samples()
    small = FNN(1, 1, 4.0, initial_capacity=1, **HERMITE)
    big = FNN(1, 1, 4.0, initial_capacity=64, **HERMITE)
    seen = set()
    for x, t in zip(X, T, strict=True):
        small.learn([x], [t])
        big.learn([x], [t])
        cap = small.capacity
        seen.add(cap)
        assert cap >= small.n_rules and cap == 2 ** math.ceil(math.log2(max(small.n_rules, 1)))
        assert big.capacity == 64
    assert {1, 2, 4, 8, 16} <= seen
    np.testing.assert_allclose(small.predict(GRID[:, None]), big.predict(GRID[:, None]), rtol=1e-12)
    np.testing.assert_array_equal(small.centres, big.centres)
    np.testing.assert_allclose(small.W_hat, big.W_hat, rtol=1e-12)
    # the accessors hand out copies
    small.centres[:] = 0.0
    small.W_hat[:] = 0.0
    np.testing.assert_allclose(small.predict(GRID[:, None]), big.predict(GRID[:, None]), rtol=1e-12)


# ---------------------------------------------------------------------------- new-rule weights
def test_add_rule_with_the_prediction_is_bump_free_at_its_centre():
    """w_new = f_hat(x_bar) (the controller's choice) leaves the output at x_bar unchanged."""
    rng = np.random.default_rng(3)
    net = FNN(3, 2, 1.0, sigma=0.2)
    for _ in range(6):
        net.add_rule(rng.uniform(-1, 1, 3), rng.normal(0, 10, 2))
    for c in (rng.uniform(-1, 1, 3), np.array([1.0, 1.0, -1.0]), net.centres[0] + 0.01):
        y_before = net.predict(c)  # input scale 1: x_bar = x
        C_before, W_before = net.centres, net.W_hat
        stored = net.add_rule(c, y_before)
        np.testing.assert_allclose(stored, y_before)
        np.testing.assert_allclose(net.predict(c), y_before, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(net.centres[:-1], C_before)  # old rules untouched
        np.testing.assert_array_equal(net.W_hat[:-1], W_before)
    # RAN-style w_new = f_hat + e would move the output at the centre
    c = np.array([0.3, 0.3, 0.3])
    y = net.predict(c)
    net.add_rule(c, y + 5.0)
    psi_new = net.firing(c)[0][-1]
    assert psi_new > 0.1
    np.testing.assert_allclose(net.predict(c) - y, 5.0 * psi_new, rtol=1e-9)


def test_new_rule_weights_are_clipped_into_the_projection_ball():
    M = np.array([10.0, 20.0])
    net = FNN(1, 2, 1.0, weight_bound=M)
    np.testing.assert_allclose(net.add_rule([0.0], [8.0, 1.0]), [8.0, 1.0])  # inside: kept
    stored = net.add_rule([0.5], [9.0, -30.0])  # room: sqrt(100 - 64) = 6, sqrt(400 - 1)
    np.testing.assert_allclose(stored, [6.0, -math.sqrt(399.0)])
    np.testing.assert_allclose(net.W_hat[0], [8.0, 1.0])  # existing weights untouched
    assert np.all(np.linalg.norm(net.W_hat, axis=0) <= M * (1 + 1e-12))
    np.testing.assert_allclose(net.add_rule([-0.5], [1.0, 1.0]), [0.0, 0.0], atol=1e-6)  # full
    # supervised updates stay in the ball too
    rng = np.random.default_rng(4)
    net = FNN(1, 2, 1.0, weight_bound=5.0, k_e=0.1)
    for x in rng.uniform(-1, 1, 300):
        net.learn([x], rng.normal(0, 50, 2))
        assert np.all(np.linalg.norm(net.W_hat, axis=0) <= 5.0 * (1 + 1e-12))
    assert net.n_rules > 5


def test_supervised_rule_interpolates_the_sample():
    """learn: the new rule carries the target, then the window re-solve keeps the error down."""
    net = FNN(1, 1, 4.0, **HERMITE)
    r = net.learn([1.0], [hermite(1.0)])
    assert r.rule_added
    np.testing.assert_allclose(net.predict([1.0]), [hermite(1.0)], rtol=1e-12)
    X, T = hermite_samples()
    shrink = []
    for x, t in zip(X, T, strict=True):
        r = net.learn([x], [t])
        if r.rule_added:
            shrink.append(abs(t - net.predict([x])[0]) / abs(r.error[0]))
    assert len(shrink) >= 10
    assert max(shrink) < 1.0  # the error at the new rule's sample always shrinks
    assert np.median(shrink) < 0.1


def test_between_additions_a_normalized_lms_step_shrinks_the_error_by_one_minus_mu():
    """W += mu Psi e^T / (Psi^T Psi) moves the output at x by mu e (no structure change)."""
    rng = np.random.default_rng(6)
    for mu in (0.5, 1.0, 1.5):
        net = FNN(2, 3, 1.0, sigma=0.2, learning_rate=mu, k_e=0.1)
        for c in ([0.0, 0.0], [0.5, 0.0], [0.0, 0.5]):
            net.add_rule(c, rng.normal(0, 1, 3))
        for _ in range(20):
            x = rng.uniform(-0.05, 0.05, 2)  # covered: no rule is added
            t = rng.normal(0, 1, 3)
            r = net.learn(x, t)
            assert not r.rule_added
            np.testing.assert_allclose(t - net.predict(x), (1 - mu) * r.error, atol=1e-12)


# ---------------------------------------------------------------------------- GD-FNN options
def test_gd_fnn_options_are_off_by_default():
    cfg = FNNConfig()
    assert cfg.decay_horizon == 0
    assert cfg.per_input_widths is False
    assert cfg.width_reduction is False
    assert cfg.prune is False
    assert (cfg.sigma, cfg.k_e, cfg.k_md) == (0.1, 100.0, 0.083)
    net, res = train_hermite()
    assert net.thresholds(0) == net.thresholds(10**6) == (0.02, 0.083)
    np.testing.assert_array_equal(net.widths, 0.1)
    assert all(r.n_pruned == 0 for r in res)


def test_decaying_thresholds():
    net = FNN(1, 1, 1.0, k_e=0.02, k_md=0.083, decay_horizon=100, k_e_start=0.5, k_md_start=0.25)
    assert net.thresholds(0) == pytest.approx((0.5, 0.25))
    assert net.thresholds(50) == pytest.approx((math.sqrt(0.5 * 0.02), math.sqrt(0.25 * 0.083)))
    assert net.thresholds(100) == pytest.approx((0.02, 0.083))
    assert net.thresholds(1000) == pytest.approx((0.02, 0.083))
    ke = [net.thresholds(i)[0] for i in range(101)]
    assert np.all(np.diff(ke) < 0)  # strictly decreasing over the horizon
    default = FNN(1, 1, 1.0, k_e=0.02, k_md=0.083, decay_horizon=10)
    assert default.thresholds(0) == pytest.approx((0.2, 0.249))  # 10 k_e, 3 k_md
    linear = FNN(1, 1, 1.0, k_e=0.0, decay_horizon=10, k_e_start=1.0)
    assert linear.thresholds(5)[0] == pytest.approx(0.5)  # end 0: linear
    # the thresholds in force follow the sample count
    off = FNN(1, 1, 1.0, k_e=0.02, k_md=0.083)
    r_on, r_off = net.learn([0.0], [0.3]), off.learn([0.0], [0.3])
    assert not r_on.rule_added and r_off.rule_added  # 0.3 < k_e(0) = 0.5
    assert net.thresholds() == net.thresholds(1)
    net.learn([0.0], [1.0])  # ||e|| > 0.5: first rule
    r_on, r_off = net.learn([0.2], [-1.0]), off.learn([0.2], [-1.0])
    assert net.n_rules == 1 and not r_on.rule_added  # 0.2 < k_md(2) = 0.245
    assert r_off.rule_added
    for _ in range(3, 200):
        net.learn([0.0], [1.0])
    assert net.thresholds() == pytest.approx((0.02, 0.083))
    assert net.learn([0.2], [-1.0]).rule_added  # after the horizon the end values apply


def test_per_input_widths():
    net = FNN(2, 1, 1.0, k_e=0.1, per_input_widths=True)
    net.learn([0.0, 0.0], [1.0])
    np.testing.assert_allclose(net.widths, [[0.1, 0.1]])  # first rule: sigma
    assert net.learn([0.3, 0.05], [-1.0]).rule_added
    assert net.learn([-0.3, 0.001], [-1.0]).rule_added  # nearest: the rule at the origin
    w = net.widths
    assert w.shape == (3, 2)
    s = 1.0 / math.sqrt(math.log(2.0))  # completeness 0.5
    np.testing.assert_allclose(w[1], [0.1, 0.05 * s])  # 0.3 s clipped to sigma
    np.testing.assert_allclose(w[2], [0.1, 0.02])  # 0.001 s clipped to sigma_min
    # epsilon-completeness: along the unclipped input the new rule fires at 0.5 at the old centre
    assert math.exp(-((0.05 / w[1, 1]) ** 2)) == pytest.approx(0.5)
    off = FNN(2, 1, 1.0, k_e=0.1)
    for x, t in (([0.0, 0.0], 1.0), ([0.3, 0.05], -1.0), ([-0.3, 0.001], -1.0)):
        off.learn(x, [t])
    assert off.n_rules == 3
    np.testing.assert_array_equal(off.widths, 0.1)


def test_width_reduction_shrinks_the_nearest_rule_along_sensitive_inputs():
    def fresh(**opt):
        net = FNN(2, 1, 1.0, k_e=0.1, **opt)
        net.learn([0.0, 0.0], [0.0])  # error 0: no rule
        net.learn([0.0, 0.0], [1.0])  # first rule at the origin
        return net

    net = fresh(width_reduction=True, k_w=0.9)
    # covered (d = 0.051 < k_md), large error: input 0 holds 96 % of the width sensitivity
    r = net.learn([0.05, 0.01], [5.0])
    assert not r.rule_added
    np.testing.assert_allclose(net.widths, [[0.09, 0.1]])
    # small error: nothing changes
    net.learn([0.05, 0.01], net.predict([0.05, 0.01]) + 0.05)
    np.testing.assert_allclose(net.widths, [[0.09, 0.1]])
    # repeated: down to sigma_min, never below
    for _ in range(60):
        net.learn([0.05, 0.01], [5.0 + net.predict([0.05, 0.01])[0]])
    np.testing.assert_allclose(net.widths, [[0.02, 0.1]])
    # equal sensitivity (share 1/n_inputs each): both widths shrink
    both = fresh(width_reduction=True, k_w=0.5)
    both.learn([0.03, 0.03], [5.0])
    np.testing.assert_allclose(both.widths, [[0.05, 0.05]])
    # off by default: the same large error leaves the widths alone
    off = fresh()
    off.learn([0.05, 0.01], [5.0])
    np.testing.assert_array_equal(off.widths, 0.1)


def test_err_pruning_removes_the_rules_below_k_err():
    """At a pruning step, rules whose ERR significance over the window is below k_err go."""
    X, T = hermite_samples()
    P = 120  # pruning period; the window (200) holds all P samples
    ref = FNN(1, 1, 4.0, **HERMITE)
    for x, t in zip(X[:P], T[:P], strict=True):
        ref.learn([x], [t])
    # ERR of each rule (controllers.fnn docstring): QR of the window's Psi, (q_j^T t)^2 / t^T t
    Psi = np.stack([ref.firing(ref.scale([x]))[0] for x in X[:P]])
    Q, _ = np.linalg.qr(Psi)
    eta = np.abs(Q.T @ T[:P]) ** 2 / np.sum(T[:P] ** 2)
    order = np.sort(eta)
    assert ref.n_rules > 6 and order[0] < order[-1]
    k_err = math.sqrt(order[2] * order[3])  # between the 3rd and 4th least significant rule
    keep = eta >= k_err

    net = FNN(1, 1, 4.0, prune=True, k_err=k_err, prune_every=P, **HERMITE)
    res = [net.learn([x], [t]) for x, t in zip(X[:P], T[:P], strict=True)]
    assert [r.n_pruned for r in res[:-1]] == [0] * (P - 1)  # only every prune_every samples
    assert res[-1].n_pruned == 3 and net.n_rules == ref.n_rules - 3
    np.testing.assert_allclose(net.centres, ref.centres[keep])
    assert np.all(np.isfinite(net.predict(GRID[:, None])))
    assert rmse(net, X[:P]) < 0.1

    # at least one rule survives, whatever k_err (significance is at most 1)
    all_but_one = FNN(1, 1, 4.0, prune=True, k_err=10.0, prune_every=P, **HERMITE)
    res = [all_but_one.learn([x], [t]) for x, t in zip(X[:P], T[:P], strict=True)]
    assert all_but_one.n_rules == 1 and res[-1].n_pruned == ref.n_rules - 1
    np.testing.assert_allclose(all_but_one.centres, ref.centres[[np.argmax(eta)]])
    assert np.all(np.isfinite(all_but_one.predict(GRID[:, None])))


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "options, name",
    [
        ({"sigmaa": 0.1}, "sigmaa"),
        ({"sigma": -0.1}, "sigma"),
        ({"sigma": 0.0}, "sigma"),
        ({"k_e": float("nan")}, "k_e"),
        ({"k_md": -1.0}, "k_md"),
        ({"max_rules": 2.5}, "max_rules"),
        ({"weight_bound": [1.0, 2.0, 3.0]}, "weight_bound"),
        ({"weight_bound": -1.0}, "weight_bound"),
        ({"learning_rate": 2.0}, "learning_rate"),
        ({"window": 0}, "window"),
        ({"ridge": 0.0}, "ridge"),
        ({"decay_horizon": -1}, "decay_horizon"),
        ({"k_e_start": float("inf")}, "k_e_start"),
        ({"per_input_widths": "yes"}, "per_input_widths"),
        ({"completeness": 1.0}, "completeness"),
        ({"sigma_min": 0.2}, "sigma_min"),
        ({"k_w": 1.0}, "k_w"),
        ({"prune": 1}, "prune"),
        ({"k_err": -1.0}, "k_err"),
        ({"prune_every": 0}, "prune_every"),
        ({"initial_capacity": 0}, "initial_capacity"),
        ({"config": "defaults"}, "config"),
        ({"input_scale": [1.0, float("inf")]}, "input_scale"),
        ({"input_scale": [1.0, float("nan")]}, "input_scale"),
        ({"input_scale": [1.0, 2.0, 3.0]}, "input_scale"),
        ({"input_scale": np.ones((2, 1))}, "input_scale"),
        ({"input_scale": 0.0}, "input_scale"),
        ({"n_inputs": 0}, "n_inputs"),
    ],
)
def test_bad_options_raise_naming_the_option(options, name):
    args = {"n_inputs": 2, "n_outputs": 2, "input_scale": 1.0}
    args.update(options)
    with pytest.raises(ConfigError, match=name) as info:
        FNN(**args)
    assert isinstance(info.value, ValueError)


def test_non_finite_or_malformed_inputs_raise_naming_the_argument():
    net = FNN(2, 1, 1.0, k_e=0.1, decay_horizon=10)  # k_e(0) = 1
    assert net.learn([0.0, 0.0], [2.0]).rule_added
    before = net.predict([0.1, 0.1])
    for bad in ([np.nan, 0.0], [0.0, np.inf]):
        with pytest.raises(MeasurementError, match=r"^x "):
            net.predict(bad)
        with pytest.raises(MeasurementError, match=r"^x "):
            net.learn(bad, [1.0])
    with pytest.raises(MeasurementError, match=r"^x "):
        net.predict([[0.0, 0.0], [0.0, -np.inf]])
    with pytest.raises(MeasurementError, match="target"):
        net.learn([0.0, 0.0], [np.nan])
    with pytest.raises(MeasurementError, match=r"x must have shape \(2,\)"):
        net.learn([0.0, 0.0, 0.0], [1.0])
    with pytest.raises(MeasurementError, match=r"target must have shape \(1,\)"):
        net.learn([0.0, 0.0], [1.0, 2.0])
    with pytest.raises(MeasurementError, match="x must have shape"):
        net.predict(np.zeros((2, 2, 2)))
    with pytest.raises(ValueError):
        net.learn([0.0, 0.0], [np.inf])
    # a refused step changes nothing
    assert net.n_rules == 1 and net.thresholds() == net.thresholds(1)
    np.testing.assert_array_equal(net.predict([0.1, 0.1]), before)


# ---------------------------------------------------------------------------- per-step cost
def test_window_is_bounded_and_only_structure_changes_touch_it():
    """The O(window) re-solve runs only when the structure changes, over <= window samples;
    every other step is O(rules x (inputs + outputs)); the storage never grows with samples."""
    window = 30
    net = FNN(1, 1, 4.0, window=window, prune=True, prune_every=25, k_err=1e-4, **HERMITE)
    passes = []  # rows handed to the batch forward pass (the O(window) path)
    batch = net._psi_batch

    def recording(X_bar):
        passes[-1].append(len(X_bar))
        return batch(X_bar)

    net._psi_batch = recording
    X = np.random.default_rng(5).uniform(-4.0, 4.0, 1000)
    n_structural = 0
    results = []
    for k, x in enumerate(X, start=1):
        passes.append([])
        r = net.learn([x], [hermite(x)])
        results.append(r)
        structural = r.rule_added or k % 25 == 0
        n_structural += structural
        if not structural:
            assert passes[-1] == []  # LMS step: no pass over stored samples
        assert all(m <= window for m in passes[-1])
        assert net._win_len <= window
    assert net._win_x.shape == (window, 1) and net._win_t.shape == (window, 1)
    assert net._win_len == window
    # the window holds exactly the last `window` samples (scaled)
    np.testing.assert_allclose(
        np.sort(net._win_x[:, 0]), np.sort(net.scale(X[-window:, None])[:, 0])
    )
    # at most three passes per structural step (re-solve after an addition, ERR, re-solve)
    n_added = sum(r.rule_added for r in results)
    print(f"\nwindow {window}: {n_added} additions, {n_structural} structural steps in {len(X)}")
    assert sum(len(p) for p in passes) <= 3 * n_structural


def test_sorted_input_keeps_the_window_re_solve_well_posed():
    # Sorted samples leave rules far behind the window: the ridge must hold their weights
    # (with ridge 1e-6 this case reached weights ~86 and a grid RMSE of 19.5).
    x = np.sort(np.random.default_rng(5).uniform(-4, 4, 1000))
    net = FNN(1, 1, 4.0, k_e=0.02)
    for xi in x:
        net.learn([xi], [hermite(xi)])
    grid = np.linspace(-4, 4, 401)
    rmse = float(np.sqrt(np.mean([(net.predict([g])[0] - hermite(g)) ** 2 for g in grid])))
    print(f"sorted Hermite input: {net.n_rules} rules, grid RMSE {rmse:.4f}")
    assert rmse < 0.1
    assert np.max(np.abs(net.W_hat)) < 5.0  # the target's range is [-0.1, 2.7]


@pytest.mark.parametrize(
    ("c", "w", "sigma", "name"),
    [
        ([np.nan], [0.0], None, "c"),
        ([0.0, 1.0], [0.0], None, "c"),
        ([0.0], [np.inf], None, "w"),
        ([0.0], [0.0], 0.0, "sigma"),
        ([0.0], [0.0], -0.1, "sigma"),
    ],
)
def test_add_rule_refuses_bad_arguments(c, w, sigma, name):
    net = FNN(1, 1, 4.0)
    with pytest.raises(ConfigError, match=f"^{name} "):
        net.add_rule(c, w, sigma)
    assert net.n_rules == 0


def test_width_reduction_only_for_a_covered_input():
    # At the max_rules cap an uncovered input must not shrink the nearest rule.
    net = FNN(1, 1, 1.0, k_e=0.01, max_rules=1, width_reduction=True)
    assert net.learn([0.0], [1.0]).rule_added
    net.learn([0.5], [10.0])  # far (0.5 > k_md) and a large error, but no room for a rule
    np.testing.assert_allclose(net.widths[0], 0.1)
    net.learn([0.01], [10.0])  # covered and a large error: the width shrinks
    assert np.all(net.widths[0] < 0.1)
