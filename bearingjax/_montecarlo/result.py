"""The result of a Monte Carlo study: the per-sample table, its summary (percentiles and
exceedance with intervals), and its plots."""

import dataclasses
import json
import math
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from .._io import atomic_write_bytes
from .._optional import optional_import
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
        return [k for k in self.table if k not in ("index", "result", "steps", "fallback")]

    def metadata(self) -> dict:
        """``{"seed", "chunk_size", "spec", "bearingjax"}``: what the table was computed from
        (the :class:`SummarySpec` as a JSON-ready dict), for ``DataFrame.attrs`` and the
        Parquet file's key-value metadata."""
        from .. import __version__

        spec = json.loads(json.dumps(dataclasses.asdict(self.spec), default=str))
        return {
            "seed": int(self.seed),
            "chunk_size": int(self.chunk_size),
            "spec": spec,
            "bearingjax": __version__,
        }

    def columns(self) -> dict:
        """The table as ``{name: numpy array}`` in sample order, the ``result`` codes as their
        names (``"successful"``, ``"contact_lost"``, ...)."""
        out = {}
        for k, v in self.table.items():
            v = np.asarray(v)
            if k == "result":
                v = np.asarray(code_names(_codes(v)), dtype=object).reshape(v.shape)
            out[k] = v
        return out

    def to_pandas(self):
        """The table as a ``pandas.DataFrame``: one row per sample, the columns of `table`
        (``index``, ``result`` as the code's name, ``steps``, the levels), and
        ``DataFrame.attrs`` = :meth:`metadata` (seed, chunk size, spec).

        **Raises:** ``ImportError`` naming the extra (``bearingjax[tables]``) without pandas.
        """
        pd = optional_import("pandas", "MonteCarloResult.to_pandas")
        cols = self.columns()
        cols["result"] = pd.array(cols["result"], dtype="string")
        df = pd.DataFrame(cols)
        df.attrs.update(self.metadata())
        return df

    def to_parquet(self, path) -> Path:
        """Write the table to the Parquet file `path` (atomically: a temporary file in the same
        folder, then renamed), readable by pandas, polars or DuckDB without bearingjax: the
        columns of :meth:`to_pandas`, and in the file's key-value metadata
        ``bearingjax.seed``, ``bearingjax.chunk_size``, ``bearingjax.spec`` (JSON) and
        ``bearingjax.version``. The per-chunk store stays the source of truth.

        **Returns:** the path. **Raises:** ``ImportError`` naming the extra
        (``bearingjax[tables]``) without pyarrow.
        """
        pa = optional_import("pyarrow", "MonteCarloResult.to_parquet")
        pq = optional_import("pyarrow.parquet", "MonteCarloResult.to_parquet")
        cols = self.columns()
        arrays = {
            k: pa.array(v.tolist(), type=pa.string()) if k == "result" else pa.array(v)
            for k, v in cols.items()
        }
        meta = self.metadata()
        table = pa.table(arrays).replace_schema_metadata(
            {
                "bearingjax.seed": str(meta["seed"]),
                "bearingjax.chunk_size": str(meta["chunk_size"]),
                "bearingjax.spec": json.dumps(meta["spec"]),
                "bearingjax.version": meta["bearingjax"],
            }
        )
        buf = pa.BufferOutputStream()
        pq.write_table(table, buf)
        return atomic_write_bytes(path, buf.getvalue().to_pybytes())

    def summary(self, limits=None, confidence=0.95) -> dict:
        """Per column: mean, P50/P90/P99 with order-statistic intervals and, where `limits`
        `{column: limit}` names one, the exceedance probability with its Wilson interval,
        over the successful samples; with `limits`, `"_pass_rate"` is `pass_rate(limits)` (all
        of them passed at once)."""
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
        if limits:  # every limit at once: the share of bearings that pass the test
            out["_pass_rate"] = self.pass_rate(limits, confidence)
        out["_failures"] = {
            k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.failures.items()
        }
        return out

    def pass_rate(self, limits: dict, confidence=0.95, method: str = "wilson") -> dict:
        """The share of bearings that pass every limit of `limits` (`{column: limit}`, e.g.
        the three ISO 15242 bands of the radial velocity) at once, with its Wilson (or
        `"clopper-pearson"`) interval, over the successful samples; failed samples are
        counted in `excluded`. See `bearingjax._montecarlo.statistics.pass_rate`."""
        from .statistics import pass_rate

        ok = self.success
        table = {c: np.where(ok, v, np.nan) for c, v in self.table.items() if c in limits}
        return pass_rate({**self.table, **table}, limits, confidence, method)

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
