"""The result of a Monte Carlo study: the per-sample table, its summary (percentiles and
exceedance with intervals), and its plots."""

import dataclasses
import math

import jax.numpy as jnp
import numpy as np

from .._results import RESULTS, code_names
from .summary import SummarySpec


@dataclasses.dataclass
class MonteCarloResult:
    """A Monte Carlo study: `table` `{name: (n_samples,) array}` in sample order (`index`,
    `result` codes, `steps` and NaN-masked summaries), `seed`, `spec`
    (`SummarySpec`), `wall_time` (s of this call).

    `failed_indices`: samples whose code is not `successful`; re-run one alone with
    `distribution.sample(sample_key(seed, i))`."""

    table: dict
    seed: int
    spec: SummarySpec
    chunk_size: int
    wall_time: float = 0.0

    @property
    def n_samples(self) -> int:
        return int(self.table["index"].shape[0])

    @property
    def success(self) -> np.ndarray:
        return self.table["result"] == int(RESULTS.successful._value)

    @property
    def failed_indices(self) -> np.ndarray:
        return self.table["index"][~self.success]

    @property
    def failures(self) -> dict:
        """`{"count", "codes": {name: count}, "indices"}` of the failed samples."""
        bad = ~self.success
        names = code_names(_codes(self.table["result"][bad])) if bad.any() else []
        codes = {}
        for n in np.asarray(names).ravel():
            codes[str(n)] = codes.get(str(n), 0) + 1
        return {"count": int(bad.sum()), "codes": codes, "indices": self.failed_indices}

    def levels(self) -> list:
        """Names of the summary columns (band levels, lines, contact loads)."""
        return [k for k in self.table if k not in ("index", "result", "steps")]

    def summary(self, limits=None, confidence=0.95) -> dict:
        """Per column: mean, P50/P90/P99 with order-statistic intervals and, where `limits`
        `{column: limit}` names one, the exceedance probability with its Wilson interval,
        over the successful samples."""
        from .statistics import exceedance, percentiles

        out = {}
        ok = self.success
        for k in self.levels():
            x = self.table[k][ok]
            row = {
                "mean": float(np.mean(x)) if x.size else math.nan,
                "percentiles": percentiles(x, (50, 90, 99), confidence),
            }
            if limits and k in limits:
                row["exceedance"] = exceedance(x, limits[k], confidence)
            out[k] = row
        out["_failures"] = {
            k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.failures.items()
        }
        return out

    def plot(self, columns=None, limits=None, confidence=0.95, axes=None):
        """Histogram and empirical CDF of each of `columns` (default: the radial velocity bands
        of bearing 0) over the successful samples, with the P90 and its interval and, where
        `limits` `{column: limit}` names one, the limit and its exceedance probability with
        interval. Returns the axes (2 per column: histogram, CDF)."""
        import matplotlib.pyplot as plt

        from .statistics import exceedance, percentiles

        if columns is None:
            columns = [k for k in self.levels() if k.startswith("b0.velocity_radial.")]
        columns = [columns] if isinstance(columns, str) else list(columns)
        unknown = [c for c in columns if c not in self.table]
        if unknown:
            raise ValueError(f"unknown columns {unknown}; the table has {self.levels()}")
        if axes is None:
            _, axes = plt.subplots(len(columns), 2, figsize=(9, 2.6 * len(columns)), squeeze=False)
        for (ax_h, ax_c), col in zip(axes, columns):
            x = np.sort(self.table[col][self.success])
            ax_h.hist(x, bins=max(10, int(np.sqrt(x.size))), color="0.6")
            ax_c.step(x, np.arange(1, x.size + 1) / x.size, where="post", color="k")
            p90 = percentiles(x, (90,), confidence)[90]
            for ax in (ax_h, ax_c):
                ax.axvline(p90[0], color="C0", label=f"P90 {p90[0]:.3g}")
                ax.axvspan(p90[1], p90[2], color="C0", alpha=0.15)
            lim = None if limits is None else limits.get(col)
            if lim is not None:
                e = exceedance(x, lim, confidence)
                for ax in (ax_h, ax_c):
                    ax.axvline(
                        lim,
                        color="C3",
                        ls="--",
                        label=f"limit: P(exceed) {e['p']:.3f} [{e['low']:.3f}, {e['high']:.3f}]",
                    )
            ax_h.set_title(col, fontsize=9)
            ax_h.set_ylabel("samples")
            ax_c.set_ylabel("CDF")
            ax_c.legend(fontsize=7, loc="lower right")
        return axes


def plot_exceedance(tolerances, results, column: str, limit: float, confidence=0.95, ax=None):
    """Exceedance probability of `limit` in `column` (with its interval) against a tolerance
    scale: one [`bearingjax.MonteCarloResult`][] per value of `tolerances`."""
    import matplotlib.pyplot as plt

    from .statistics import exceedance

    rows = [exceedance(r.table[column][r.success], limit, confidence) for r in results]
    p = np.array([e["p"] for e in rows])
    lo = np.array([e["low"] for e in rows])
    hi = np.array([e["high"] for e in rows])
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 3.2))
    ax.errorbar(tolerances, p, yerr=[p - lo, hi - p], marker="o", capsize=3)
    ax.set_xlabel("tolerance")
    ax.set_ylabel(f"P({column} > {limit:.3g})")
    return ax


def _codes(values):
    from .._results import _item

    return _item(jnp.asarray(values))
