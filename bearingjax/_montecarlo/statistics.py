"""Statistics of Monte Carlo levels: distribution-free percentile intervals (order statistics),
exceedance probabilities with Wilson / Clopper-Pearson intervals, convergence with n.

All in numpy (no SciPy): binomial tail sums through log-factorials.
"""

import math

import numpy as np


def _binom_cdf(k, n, p):
    """`P(X <= k)` for `X ~ Bin(n, p)`, vectorised over integer `k` (numpy array)."""
    k = np.asarray(k)
    if p <= 0:
        return np.where(k >= 0, 1.0, 0.0)
    if p >= 1:
        return np.where(k >= n, 1.0, 0.0)
    j = np.arange(n + 1)
    logfact = np.concatenate([[0.0], np.cumsum(np.log(np.arange(1, n + 1)))])
    logpmf = logfact[n] - logfact[j] - logfact[n - j] + j * math.log(p) + (n - j) * math.log1p(-p)
    cdf = np.cumsum(np.exp(logpmf - np.max(logpmf))) * math.exp(np.max(logpmf))
    cdf = np.minimum(cdf, 1.0)
    kk = np.clip(k, -1, n)
    return np.where(kk < 0, 0.0, cdf[np.maximum(kk, 0)])


def quantile_interval_ranks(n: int, q: float, confidence: float = 0.95):
    """1-based ranks `(l, u)` such that `[x_(l), x_(u)]` covers the `q`-quantile with
    probability >= `confidence` for any continuous distribution (equal tails of
    `(1 - confidence) / 2`); `l = 0` / `u = n + 1` mean unbounded (too few samples).
    Also returns the exact coverage."""
    a = 0.5 * (1 - confidence)
    cdf = _binom_cdf(np.arange(-1, n + 1), n, q)  # cdf[i] = P(X <= i - 1)
    # P(x_(l) <= xi) = P(X >= l) = 1 - P(X <= l-1) >= 1 - a  <=>  P(X <= l-1) <= a
    ok_l = np.nonzero(cdf[1:] <= a)[0]  # index i: P(X <= i) <= a -> l = i + 1
    l_rank = int(ok_l[-1] + 1) if ok_l.size else 0
    # P(xi < x_(u)) = P(X <= u-1) >= 1 - a
    ok_u = np.nonzero(cdf[1:] >= 1 - a)[0]
    u_rank = int(ok_u[0] + 1) if ok_u.size else n + 1
    lo = 0.0 if l_rank == 0 else float(cdf[l_rank])  # P(X <= l-1)
    hi = 1.0 if u_rank == n + 1 else float(cdf[u_rank])  # P(X <= u-1)
    return l_rank, u_rank, hi - lo


def percentiles(x, qs=(50, 90, 99), confidence: float = 0.95) -> dict:
    """`{q: (estimate, low, high, coverage)}` for percentiles `qs` (in %) of the finite
    samples `x`: the estimate is `np.percentile` (linear), the interval the distribution-free
    order-statistic interval `[x_(l), x_(u)]` (NaN bounds where `n` is too small for it)."""
    x = np.sort(np.asarray(x, float)[np.isfinite(np.asarray(x, float))])
    n = x.size
    out = {}
    for q in qs:
        if n == 0:
            out[q] = (math.nan, math.nan, math.nan, 0.0)
            continue
        l_rank, u_rank, cov = quantile_interval_ranks(n, q / 100, confidence)
        lo = x[l_rank - 1] if l_rank >= 1 else math.nan
        hi = x[u_rank - 1] if u_rank <= n else math.nan
        out[q] = (float(np.percentile(x, q)), float(lo), float(hi), float(cov))
    return out


def wilson_interval(k: int, n: int, confidence: float = 0.95):
    """Wilson score interval of a binomial proportion `k / n`."""
    if n <= 0:
        return (math.nan, math.nan)
    z = _z(confidence)
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half), min(1.0, mid + half))


def clopper_pearson_interval(k: int, n: int, confidence: float = 0.95):
    """Exact (Clopper-Pearson) interval of a binomial proportion, by bisection on the binomial
    tails."""
    a = 0.5 * (1 - confidence)

    def solve(f):  # f increasing in p; root of f(p) = 0 in [0, 1]
        lo, hi = 0.0, 1.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
        return 0.5 * (lo + hi)

    low = 0.0 if k == 0 else solve(lambda p: (1 - float(_binom_cdf(k - 1, n, p))) - a)
    high = 1.0 if k == n else solve(lambda p: a - float(_binom_cdf(k, n, p)))
    return (low, high)


def _z(confidence):
    """Standard normal quantile `Phi^-1((1 + confidence) / 2)` (bisection on erf)."""
    target = 0.5 * (1 + confidence)
    lo, hi = 0.0, 10.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if 0.5 * (1 + math.erf(mid / math.sqrt(2))) < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def exceedance(x, limit: float, confidence: float = 0.95, method: str = "wilson") -> dict:
    """Probability that a level exceeds `limit` (over finite samples) with its interval:
    `{"p", "low", "high", "k", "n"}`; `method` `"wilson"` or `"clopper-pearson"`."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return _proportion(int(np.sum(x > limit)), int(x.size), confidence, method)


def _proportion(k: int, n: int, confidence: float, method: str) -> dict:
    """`k` of `n` with its interval: `{"p", "low", "high", "k", "n"}`."""
    if method == "wilson":
        lo, hi = wilson_interval(k, n, confidence)
    elif method == "clopper-pearson":
        lo, hi = clopper_pearson_interval(k, n, confidence)
    else:
        raise ValueError(f"method must be 'wilson' or 'clopper-pearson', got {method!r}")
    return {"p": k / n if n else math.nan, "low": lo, "high": hi, "k": k, "n": n}


def pass_rate(table: dict, limits: dict, confidence: float = 0.95, method: str = "wilson"):
    """Probability that a bearing passes every limit at once (a test such as ISO 15242 judges
    each band on its own and a bearing must pass them all), with its interval, over the rows
    where every limited column is finite: `{"p", "low", "high", "k", "n", "excluded",
    "by_column"}`, `k` the passing rows, `excluded` the rows left out (a failed sample), and
    `by_column` each column's own pass probability. `limits`: `{column: limit}`, a level
    passes at or below its limit."""
    if not limits:
        raise ValueError("limits must name at least one column: {column: limit}")
    for c in limits:
        if c not in table:
            raise ValueError(f"limits: no column {c!r}; columns: {sorted(table)}")
    xs = {c: np.asarray(table[c], float) for c in limits}
    finite = np.all([np.isfinite(x) for x in xs.values()], axis=0)
    ok = np.all([xs[c] <= limits[c] for c in limits], axis=0) & finite
    n = int(finite.sum())
    by = {c: float(np.mean(xs[c][finite] <= limits[c])) if n else math.nan for c in limits}
    out = _proportion(int(ok.sum()), n, confidence, method)
    return {**out, "excluded": int((~finite).sum()), "by_column": by}


def convergence(x, limit=None, q: float = 90, confidence: float = 0.95, points: int = 8):
    """Estimates after the first `n` samples for `points` values of `n` (geometric):
    rows `(n, percentile, low, high[, p_exceed, p_low, p_high])`, to show how the
    estimates and their intervals settle."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    ns = np.unique(np.geomspace(min(10, x.size), x.size, points).astype(int)) if x.size else []
    rows = []
    for n in ns:
        est, lo, hi, _ = percentiles(x[:n], (q,), confidence)[q]
        row = [int(n), est, lo, hi]
        if limit is not None:
            e = exceedance(x[:n], limit, confidence)
            row += [e["p"], e["low"], e["high"]]
        rows.append(tuple(row))
    return rows
