"""Waviness distributions: laws in closed form (moments, quantiles), reproducibility by
(seed, index), pathwise derivatives; Monte Carlo statistics at their stated coverage."""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

import bearingjax as bj
from bearingjax._montecarlo.distributions import (
    OrderLaw,
    WavinessDistribution,
    flat_parameters,
    parameter_names,
    sample_key,
    sample_waviness,
)
from bearingjax._montecarlo.statistics import (
    clopper_pearson_interval,
    convergence,
    exceedance,
    pass_rate,
    percentiles,
    quantile_interval_ranks,
    wilson_interval,
)

N = 20_000


def draws(law, n=N, seed=0):
    keys = jax.vmap(lambda i: sample_key(seed, i))(jnp.arange(n, dtype=jnp.uint32))
    return np.asarray(jax.vmap(law.sample_amplitudes)(keys))


def test_laws_match_closed_forms():
    law = OrderLaw(
        (2, 3, 4, 5),
        ("fixed", "uniform", "rayleigh", "lognormal"),
        [1e-6, 2e-6, 0.5e-6, 0.3e-6],
        [0.0, 0.0, 0.0, 0.4],
    )
    a = draws(law)
    assert np.all(a[:, 0] == 1e-6)
    # KS tests against the closed forms (p > 1e-3 at N = 20000).
    assert stats.kstest(a[:, 1], stats.uniform(0, 2e-6).cdf).pvalue > 1e-3
    # Rayleigh with RMS r: sigma = r / sqrt(2).
    assert stats.kstest(a[:, 2], stats.rayleigh(scale=0.5e-6 / math.sqrt(2)).cdf).pvalue > 1e-3
    assert stats.kstest(a[:, 3], stats.lognorm(0.4, scale=0.3e-6).cdf).pvalue > 1e-3
    ms = np.asarray(law.mean_square())
    np.testing.assert_allclose(np.mean(a**2, 0), ms, rtol=0.04)


def test_power_law_total_rms_and_slope():
    orders = tuple(range(2, 102))  # 100 orders
    law = OrderLaw.power_law(orders, 1.5, 0.2e-6)
    ms = np.asarray(law.mean_square())
    assert math.isclose(math.sqrt(ms.sum() / 2), 0.2e-6, rel_tol=1e-12)
    np.testing.assert_allclose(
        np.asarray(law.scale)[9] / np.asarray(law.scale)[0], (11 / 2) ** -1.5, rtol=1e-12
    )
    u = OrderLaw.power_law(orders, 1.5, 0.2e-6, law="uniform")
    np.testing.assert_allclose(np.asarray(u.mean_square()), ms, rtol=1e-12)


def dist():
    return WavinessDistribution(
        16,
        inner_radial=OrderLaw(tuple(range(2, 102)), "rayleigh", 0.01e-6),
        outer_axial=OrderLaw((16,), "uniform", 0.2e-6),
        balls=OrderLaw((2, 4), "lognormal", 0.05e-6, 0.3),
        oversize_std=0.1e-6,
    )


def test_sample_structure_and_reproducibility():
    d = dist()
    w = sample_waviness((d, None), sample_key(7, 3))
    assert isinstance(w[0], bj.Waviness) and w[1] is None
    assert w[0].inner_radial.orders == tuple(range(2, 102))
    assert w[0].balls.amplitudes.shape == (16, 2)
    # Balls independent: their amplitudes and oversizes differ.
    assert len(np.unique(np.asarray(w[0].balls.amplitudes[:, 0]))) == 16
    assert len(np.unique(np.asarray(w[0].oversize))) == 16
    phases = np.asarray(w[0].inner_radial.phases)
    assert np.all((phases >= 0) & (phases < 2 * np.pi))
    # Sample i depends only on (seed, i): vmapped in any batch == alone.
    keys = jax.vmap(lambda i: sample_key(7, i))(jnp.arange(5, dtype=jnp.uint32))
    batch = jax.vmap(lambda k: sample_waviness((d, None), k))(keys)
    np.testing.assert_array_equal(np.asarray(batch[0].oversize[3]), np.asarray(w[0].oversize))
    np.testing.assert_array_equal(
        np.asarray(batch[0].inner_radial.amplitudes[3]), np.asarray(w[0].inner_radial.amplitudes)
    )
    other = sample_waviness((d, None), sample_key(8, 3))
    assert not np.array_equal(np.asarray(other[0].oversize), np.asarray(w[0].oversize))


def test_oversize_is_normal():
    d = WavinessDistribution(16, oversize_std=0.2e-6)
    keys = jax.vmap(lambda i: sample_key(1, i))(jnp.arange(1000, dtype=jnp.uint32))
    ov = np.asarray(jax.vmap(lambda k: d.sample(k).oversize)(keys)).ravel()
    assert stats.kstest(ov, stats.norm(0, 0.2e-6).cdf).pvalue > 1e-3


def test_pathwise_derivative_matches_finite_differences():
    d = dist()
    key = sample_key(0, 11)

    def f(dd):
        w = dd.sample(key)
        return (
            jnp.sum(w.inner_radial.amplitudes**2)
            + jnp.sum(w.balls.amplitudes)
            + jnp.sum(w.oversize**2)
            + jnp.sum(w.outer_axial.amplitudes)
        )

    g = flat_parameters(eqx.filter_grad(f)(d))
    names = parameter_names(d)
    assert len(names) == g.size
    p, treedef = jax.tree_util.tree_flatten(eqx.filter(d, eqx.is_inexact_array))
    flat = flat_parameters(d)
    rng = np.random.default_rng(0)
    for i in rng.choice(flat.size, 6, replace=False).tolist() + [flat.size - 1]:
        h = 1e-3 * max(abs(flat[i]), 1e-9)

        def at(v):
            new = flat.copy()
            new[i] = v
            leaves, off = [], 0
            for x in p:
                leaves.append(jnp.asarray(new[off : off + x.size].reshape(x.shape)))
                off += x.size
            return float(f(eqx.combine(jax.tree_util.tree_unflatten(treedef, leaves), d)))

        fd = (at(flat[i] + h) - at(flat[i] - h)) / (2 * h)
        assert fd == pytest.approx(g[i], rel=1e-6, abs=1e-12 * max(abs(g).max(), 1)), names[i]


def test_bad_laws_refused():
    with pytest.raises(ValueError, match="laws"):
        OrderLaw((2,), "gaussian", 1e-6)
    with pytest.raises(ValueError, match="scale"):
        OrderLaw((2,), "rayleigh", -1e-6)
    with pytest.raises(ValueError, match="oversize_std"):
        WavinessDistribution(16, oversize_std=-1.0)
    with pytest.raises(ValueError, match="orders"):
        OrderLaw((2, 2), "rayleigh", 1e-6)


# ------------------------------------------------------------------------------ statistics


def test_order_statistic_ranks_match_known_table():
    # n = 100, median, 95 %: ranks 40 and 61 (coverage 0.965), the textbook values.
    l_rank, u_rank, cov = quantile_interval_ranks(100, 0.5)
    assert (l_rank, u_rank) == (40, 61)
    assert cov == pytest.approx(stats.binom.cdf(60, 100, 0.5) - stats.binom.cdf(39, 100, 0.5))


def test_binomial_intervals_match_scipy():
    for k, n in [(0, 20), (3, 50), (17, 40), (40, 40)]:
        ref = stats.binomtest(k, n).proportion_ci(method="exact")
        assert clopper_pearson_interval(k, n) == pytest.approx((ref.low, ref.high), abs=1e-9)
        ref = stats.binomtest(k, n).proportion_ci(method="wilson")
        assert wilson_interval(k, n) == pytest.approx((ref.low, ref.high), abs=1e-9)


def test_intervals_reach_their_coverage_on_rayleigh_draws():
    """Rayleigh levels (a line amplitude under a Rayleigh waviness in the linear range): the
    P50/P90 intervals and the exceedance interval cover the closed-form values at the stated
    rate, over 400 repeated studies of 200 samples."""
    sigma, n, reps = 1.0, 200, 400
    rv = stats.rayleigh(scale=sigma)
    limit = rv.ppf(0.9)
    rng = np.random.default_rng(5)
    hits = {50: 0, 90: 0, "p": 0, "cp": 0}
    for _ in range(reps):
        x = rv.rvs(n, random_state=rng)
        pc = percentiles(x, (50, 90))
        for q in (50, 90):
            hits[q] += pc[q][1] <= rv.ppf(q / 100) <= pc[q][2]
        e = exceedance(x, limit)
        hits["p"] += e["low"] <= 0.1 <= e["high"]
        e = exceedance(x, limit, method="clopper-pearson")
        hits["cp"] += e["low"] <= 0.1 <= e["high"]
    # Stated >= 95 %; with 400 repetitions a 95 % rate reads >= 0.92 (3 sigma).
    for k, h in hits.items():
        assert h / reps >= 0.92, (k, h / reps)
    rows = convergence(rv.rvs(2000, random_state=rng), limit=limit)
    assert rows[-1][0] == 2000 and rows[-1][2] <= rv.ppf(0.9) <= rows[-1][3]
    assert (rows[-1][3] - rows[-1][2]) < (
        rows[0][3] - rows[0][2] if np.isfinite(rows[0][3]) else np.inf
    )


def test_pass_rate_of_all_bands_covers_the_product_of_independent_passes():
    """Three independent band levels, each passing its limit with probability 0.9, 0.8, 0.95:
    a bearing passes all three with probability 0.684, which the joint pass rate's interval
    covers at the stated rate; rows with a failed sample (NaN) are left out and counted."""
    rng = np.random.default_rng(11)
    probs, n, reps, hits = (0.9, 0.8, 0.95), 300, 300, 0
    limits = {"low": 0.9, "medium": 0.8, "high": 0.95}
    for _ in range(reps):
        table = {c: rng.uniform(size=n) for c in limits}
        r = pass_rate(table, limits)
        hits += r["low"] <= np.prod(probs) <= r["high"]
    assert hits / reps >= 0.92, hits / reps
    assert r["by_column"]["medium"] == pytest.approx(np.mean(table["medium"] <= 0.8))
    table["low"][:7] = np.nan
    r = pass_rate(table, limits, method="clopper-pearson")
    assert (r["n"], r["excluded"]) == (n - 7, 7)
    ok = np.all([table[c][7:] <= v for c, v in limits.items()], axis=0)
    assert r["k"] == ok.sum()
    assert (r["low"], r["high"]) == clopper_pearson_interval(r["k"], r["n"])
    with pytest.raises(ValueError, match="no column 'v_low'"):
        pass_rate(table, {"v_low": 1.0})
    with pytest.raises(ValueError, match="limits must name"):
        pass_rate(table, {})
