"""Monte Carlo of random waviness: per-sample summaries, a chunked runner with a resumable
store, processes / Dask / devices, and pathwise sensitivities.

Each sample ``i`` draws its waviness from ``fold_in(key(seed), i)``, runs :func:`simulate`
and keeps only summaries (never the time series): band RMS of the rotor velocity at each
bearing (radial, axial) and of the bearing forces, the amplitude of every Table 3 line of the
sampled components, the smallest ball contact load and the result code. Failed samples keep
their code and have NaN summaries; they never poison the batch.

Samples run in chunks (the unit of storage and of work for processes and Dask workers), each
computed as blocks of exactly `lanes` samples by one compiled vmapped program per structure
(the last block padded, not recompiled). A sample's result depends only on (seed, index,
lanes): bit-identical whatever the chunk size, process, Dask worker, device count or resume
(see :func:`run_chunk`).

Damping. With the paper's numerical damping alone the rocking modes never decay and the
start-up transient dominates short records: pass a physical damping, e.g.
``prepare(spindle, damping=modal_damping(spindle, 0.02))`` (2 % modal damping, the default
suggested here), and discard a `transient` of a few time constants ``1 / (zeta omega_n)``.
"""

import dataclasses
import hashlib
import io
import json
import math
import os
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._distributions import WavinessDistribution, sample_key, sample_waviness
from ._dynamics import RotorModel, prepare, simulate
from ._io import atomic_write_bytes
from ._linear import LinearModel
from ._mc_linear import LinearMCModel, linear_model_for, linear_sample_summary, split_linear
from ._results import RESULTS, code_names, is_successful
from ._rotor import Spindle, rotor_stiffness
from ._spectrum import Band, band_rms, iso15242_bands, window_function

STORE_VERSION = 2  # 2: results depend on `lanes` (part of the arguments)


# ------------------------------------------------------------------------------- damping


def modal_damping(model_or_spindle, zeta=0.02) -> np.ndarray:
    """A 5x5 damping matrix giving modal damping ratio(s) `zeta` to the undamped modes
    ``K phi = omega^2 M phi`` of the rotor (gyroscopic coupling ignored for the modes):
    ``C = M Phi diag(2 zeta_r omega_r) Phi^T M`` with ``Phi^T M Phi = I``. Symmetric, positive
    semi-definite; pass it as ``prepare(spindle, damping=...)``.

    **Arguments:** a :class:`Spindle` or :class:`RotorModel`; `zeta` a scalar or 5 ratios
    (ascending natural frequency), each in ``[0, 1)``.
    """
    if isinstance(model_or_spindle, RotorModel):
        spindle, k = model_or_spindle.spindle, np.asarray(model_or_spindle.stiffness)
    elif isinstance(model_or_spindle, Spindle):
        spindle, k = model_or_spindle, np.asarray(rotor_stiffness(model_or_spindle))
    else:
        raise TypeError(
            f"modal_damping needs a Spindle or RotorModel, got {type(model_or_spindle).__name__}"
        )
    z = np.broadcast_to(np.asarray(zeta, float), (5,))
    if not np.all(np.isfinite(z)) or np.any(z < 0) or np.any(z >= 1):
        raise ValueError(f"zeta = {zeta!r} must be in [0, 1)")
    m = np.asarray(spindle.rotor.mass_matrix)
    k = 0.5 * (k + k.T)
    l_inv = np.diag(1 / np.sqrt(np.diag(m)))  # M is diagonal
    lam, v = np.linalg.eigh(l_inv @ k @ l_inv)
    phi = l_inv @ v  # Phi^T M Phi = I
    omega = np.sqrt(np.maximum(lam, 0.0))
    c = m @ phi @ np.diag(2 * z * omega) @ phi.T @ m
    return 0.5 * (c + c.T)


# ----------------------------------------------------------------------------- summaries


@dataclasses.dataclass(frozen=True)
class SummarySpec:
    """What each sample keeps (static: hashable, part of the compiled structure)."""

    duration: float
    transient: float
    sample_rate: float
    band_names: tuple
    band_edges: tuple  # ((low, high), ...) Hz
    lines: tuple  # per bearing: ((name, frequency_hz, direction), ...)
    window: str = "hann"
    simulate_options: tuple = ()  # sorted (name, value) pairs passed to simulate


def _bands(bands, sample_rate):
    if bands is None:
        bands = iso15242_bands()
        if sample_rate < 2 * 10_000.0:
            raise ValueError(
                f"sample_rate = {sample_rate:g} Hz: the ISO 15242 high band (1.8-10 kHz) needs "
                ">= 20 kHz; sample faster or pass bands="
            )
    names, edges = [], []
    for i, b in enumerate(bands):
        if isinstance(b, Band):
            names.append(b.name)
            edges.append((float(b.low_hz), float(b.high_hz)))
        else:
            lo, hi = b
            names.append(f"band{i}")
            edges.append((float(lo), float(hi)))
    for (lo, hi), name in zip(edges, names):
        if not 0 <= lo < hi or hi > 0.5 * sample_rate * (1 + 1e-9):
            raise ValueError(
                f"band {name!r} [{lo}, {hi}) Hz must satisfy 0 <= low < high <= "
                f"Nyquist = {0.5 * sample_rate:g} Hz"
            )
    return tuple(names), tuple(edges)


def _lines(model, distribution, duration, sample_rate, harmonics=1):
    """Table 3 lines of the sampled components, per bearing, above twice the resolution and
    below Nyquist; duplicates (same frequency and direction) merged."""
    from ._frequencies import principal_lines
    from ._peaks import line_contexts

    dists = distribution if isinstance(distribution, (tuple, list)) else (distribution,)
    ctxs = line_contexts(model)
    out = []
    for k, d in enumerate(dists):
        lines, seen = [], set()
        for comp, order in [] if d is None else d.components():
            for ln in principal_lines(ctxs[k], comp, order, harmonics):
                f = float(ln.frequency)
                if not (2.0 / duration <= f < 0.5 * sample_rate):
                    continue
                tag = (round(f, 3), ln.direction)
                if tag in seen:
                    continue
                seen.add(tag)
                name = f"b{k}.line.{ln.label}.{ln.direction}.{f:.1f}Hz"
                lines.append((name, f, ln.direction))
        out.append(tuple(lines))
    return tuple(out)


def _project(x, freq, dt, window):
    """Complex amplitude of `x` ``(n,)`` at `freq` (Hz) by a windowed DFT at that exact
    frequency (``2 / sum(w) sum w x e^{-i 2 pi f t}``): a line at `freq` reads its amplitude."""
    n = x.shape[-1]
    wn = np.asarray(window_function(window, n), float)
    w = jnp.asarray(wn)
    t = jnp.arange(n, dtype=float) * dt
    x = x - jnp.mean(x, axis=-1, keepdims=True)
    ph = 2 * jnp.pi * freq * t
    scale = 2.0 / float(np.sum(wn))
    return scale * jnp.sum(w * x * jnp.cos(ph), -1), -scale * jnp.sum(w * x * jnp.sin(ph), -1)


def _safe_sqrt(p):
    pos = p > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, p, 1.0)), 0.0)


def sample_summary(model: RotorModel, distribution, spec: SummarySpec, key) -> dict:
    """Summaries of one sample drawn with `key` (vmappable, differentiable in the
    distribution's parameters). Keys: ``b{k}.velocity_radial.{band}`` (m/s),
    ``b{k}.velocity_axial.{band}``, ``b{k}.force_radial.{band}`` (N), ``b{k}.force_axial.{band}``,
    line amplitudes of the velocity ``b{k}.line.{label}.{direction}.{f}Hz`` (m/s),
    ``b{k}.min_contact_load`` (N), ``steps`` and ``result`` (the code's integer value).

    Radial levels are direction-averaged single-axis levels, ``sqrt((L_x^2 + L_y^2) / 2)``
    (the reading of one radial transducer for a circular whirl); the rotor velocity at bearing
    ``k`` (axial position ``a``) is ``(xdot + a thetadot_y, ydot - a thetadot_x, zdot)``.

    A :class:`~bearingjax.LinearModel` (or ``_mc_linear.LinearMCModel``) as `model` gives the
    first-order summaries instead (``method="linear"``: ``_mc_linear.linear_sample_summary``).
    """
    if isinstance(model, (LinearModel, LinearMCModel)):
        return linear_sample_summary(model, distribution, spec, key)
    w = sample_waviness(distribution, key)
    if isinstance(w, Waviness_):
        w = (w,)
    res = simulate(
        model,
        w,
        spec.duration,
        transient=spec.transient,
        sample_rate=spec.sample_rate,
        throw=False,
        **dict(spec.simulate_options),
    )
    ok = is_successful(res.result)
    qd = jnp.where(ok, res.qdot, 0.0)
    loads = jnp.where(ok, res.loads, 0.0)
    dt = 1.0 / spec.sample_rate
    edges = jnp.asarray(spec.band_edges, float)
    out = {}
    for k, pos in enumerate(model.spindle.positions):
        v = jnp.stack([qd[:, 0] + pos * qd[:, 4], qd[:, 1] - pos * qd[:, 3], qd[:, 2]])
        f = jnp.stack([loads[:, k, 0], loads[:, k, 1], loads[:, k, 2]])
        for what, sig in (("velocity", v), ("force", f)):
            lv = band_rms(sig, edges, dt, window=spec.window)  # (3, B)
            rad = _safe_sqrt(0.5 * (lv[0] ** 2 + lv[1] ** 2))
            for i, name in enumerate(spec.band_names):
                out[f"b{k}.{what}_radial.{name}"] = rad[i]
                out[f"b{k}.{what}_axial.{name}"] = lv[2, i]
        for name, freq, direction in spec.lines[k] if k < len(spec.lines) else ():
            if direction == "axial":
                re, im = _project(v[2], freq, dt, spec.window)
                out[name] = _safe_sqrt(re**2 + im**2)
            else:
                rx, ix = _project(v[0], freq, dt, spec.window)
                ry, iy = _project(v[1], freq, dt, spec.window)
                out[name] = _safe_sqrt(0.5 * (rx**2 + ix**2 + ry**2 + iy**2))
        out[f"b{k}.min_contact_load"] = res.min_contact_load[k]
    out = {k_: jnp.where(ok, v_, jnp.nan) for k_, v_ in out.items()}
    out["steps"] = res.steps
    out["result"] = res.result._value
    return out


from ._waviness import Waviness as Waviness_  # noqa: E402


@eqx.filter_jit
def _chunk(model, distribution, spec, base_key, indices):
    keys = jax.vmap(lambda i: jax.random.fold_in(base_key, i))(indices)
    if indices.shape[0] == 1:
        # One lane: no vmap at all. On a CPU a vmapped block costs at least as much per sample
        # as a lone run: the vector field's cost grows with the batch width (vmapped over 8
        # states it costs 8.6x one), so there is nothing to amortise
        # (experiments/benchmark_monte_carlo.py, benchmark_simulate.py).
        out = sample_summary(model, distribution, spec, keys[0])
        return jax.tree_util.tree_map(lambda x: jnp.asarray(x)[None], out)
    return jax.vmap(lambda k: sample_summary(model, distribution, spec, k))(keys)


def _chunk_sharded(model, distribution, spec, base_key, indices, n_devices):
    """The block split over `n_devices` devices with ``jax.shard_map`` (explicit mesh), each
    device running `indices.size / n_devices` lanes. Not bit-identical to the one-device
    program (see :func:`run_chunk`)."""
    from jax.sharding import NamedSharding
    from jax.sharding import PartitionSpec as P

    mesh = jax.make_mesh((n_devices,), ("batch",), devices=jax.devices()[:n_devices])
    params, static = eqx.partition((model, distribution), eqx.is_array)

    def body(params, base_key, idx):
        m, d = eqx.combine(params, static)
        keys = jax.vmap(lambda i: jax.random.fold_in(base_key, i))(idx)
        return jax.vmap(lambda k: sample_summary(m, d, spec, k))(keys)

    f = jax.jit(
        jax.shard_map(
            body, mesh=mesh, in_specs=(P(), P(), P("batch")), out_specs=P("batch"), check_vma=False
        )
    )
    rep = NamedSharding(mesh, P())
    params = jax.device_put(params, rep)
    base_key = jax.device_put(base_key, rep)
    indices = jax.device_put(indices, NamedSharding(mesh, P("batch")))
    return f(params, base_key, indices)


def _lane_blocks(start, stop, lanes):
    """Sample indices ``start..stop-1`` in blocks of `lanes`, the last padded with its last
    sample (the padding's results are dropped)."""
    idx = np.arange(start, stop)
    n_blocks = -(-idx.size // lanes)
    pad = np.full(n_blocks * lanes - idx.size, stop - 1)
    return np.concatenate([idx, pad]).reshape(n_blocks, lanes)


def run_chunk(
    model,
    distribution,
    spec,
    seed,
    chunk,
    chunk_size,
    n_samples,
    devices=None,
    lanes=8,
    device_strategy="dispatch",
):
    """Summaries of chunk number `chunk` (numpy dict, only the real samples, padding
    dropped).

    Bit-identity. Every sample is computed by the same compiled program: a vmap over exactly
    `lanes` samples. The chunk runs as ``ceil(chunk_size / lanes)`` such blocks, so a sample's
    result depends only on (seed, index, lanes), not on the chunk size, the process, the Dask
    worker, the device or a resume. Measured: lanes are independent of their position and of
    their neighbours within a block (shifted and reversed blocks agree bitwise), but a vmap of
    another width compiles to other fused arithmetic whose last-bit differences the adaptive
    step sequence carries up to the solver tolerance (widths 1, 2, 8 and 16 differ by ~1e-6
    relative and one step in ~100).

    Devices (`devices` > 1). ``device_strategy="dispatch"`` (default): blocks go round-robin to
    the devices, each running the same one-device program on its committed inputs
    (asynchronous dispatch, so the devices work at once): bit-identical to one device.
    ``"shard_map"``: each group of ``devices`` blocks runs as one ``jax.shard_map`` over a
    device mesh; XLA compiles the partitioned program differently, so it agrees with one
    device only to the solver tolerance (measured ~1e-4 relative on the bands of the
    forces), not bitwise.
    """
    start = chunk * chunk_size
    stop = min(start + chunk_size, n_samples)
    blocks = _lane_blocks(start, stop, int(lanes))
    base_key = jax.random.key(int(seed))
    n_dev = int(devices or 1)
    if n_dev > 1 and device_strategy == "shard_map":
        groups = -(-len(blocks) // n_dev)
        fill = np.repeat(blocks[-1:], groups * n_dev - len(blocks), axis=0)
        grouped = np.concatenate([blocks, fill]).reshape(groups, n_dev * int(lanes))
        outs = [
            _chunk_sharded(
                model, distribution, spec, base_key, jnp.asarray(g, dtype=jnp.uint32), n_dev
            )
            for g in grouped
        ]
    elif n_dev > 1:
        params, static = eqx.partition((model, distribution, base_key), eqx.is_array)
        placed = [jax.device_put(params, d) for d in jax.devices()[:n_dev]]
        outs = []
        for i, b in enumerate(blocks):  # dispatched asynchronously, gathered below
            m, d, k = eqx.combine(placed[i % n_dev], static)
            idx = jax.device_put(jnp.asarray(b, dtype=jnp.uint32), jax.devices()[i % n_dev])
            outs.append(_chunk(m, d, spec, k, idx))
    else:
        outs = [
            _chunk(model, distribution, spec, base_key, jnp.asarray(b, dtype=jnp.uint32))
            for b in blocks
        ]
    n = stop - start
    out = {k: np.concatenate([np.asarray(o[k]) for o in outs])[:n] for k in outs[0]}
    out["index"] = np.arange(start, stop)
    return out


# --------------------------------------------------------------------------------- store


def _fingerprint(tree) -> str:
    """SHA-256 of a pytree's structure and array bytes (model or distribution identity)."""
    h = hashlib.sha256()
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    h.update(str(treedef).encode())
    for x in leaves:
        a = np.asarray(x)
        if a.dtype == object:
            h.update(repr(x).encode())
        else:
            h.update(str(a.dtype).encode() + str(a.shape).encode() + a.tobytes())
    return h.hexdigest()


def _chunk_path(store, chunk):
    return Path(store) / f"chunk_{chunk:06d}.npz"


def write_chunk(store, chunk, data: dict):
    buf = io.BytesIO()
    np.savez(buf, **data)
    atomic_write_bytes(_chunk_path(store, chunk), buf.getvalue())


def read_chunk(store, chunk) -> dict | None:
    p = _chunk_path(store, chunk)
    if not p.exists():
        return None
    with np.load(p) as z:
        return {k: z[k] for k in z.files}


def _versions():
    import diffrax

    from . import __version__

    return {
        "bearingjax": __version__,
        "jax": jax.__version__,
        "diffrax": diffrax.__version__,
        "numpy": np.__version__,
    }


def _open_store(store, arguments, n_chunks):
    store = Path(store)
    man_path = store / "manifest.json"
    if man_path.exists():
        man = json.loads(man_path.read_text())
        if man.get("arguments") != arguments:
            diff = sorted(
                k
                for k in set(arguments) | set(man.get("arguments", {}))
                if arguments.get(k) != man.get("arguments", {}).get(k)
            )
            raise ValueError(
                f"store {store}: holds a run with other arguments (differing: {diff}); use a new "
                "store directory or the same arguments to resume"
            )
    else:
        man = {
            "store_version": STORE_VERSION,
            "arguments": arguments,
            "versions": _versions(),
            "completed_chunks": [],
        }
    done = sorted(c for c in range(n_chunks) if _chunk_path(store, c).exists())
    man["completed_chunks"] = done
    atomic_write_bytes(man_path, json.dumps(man, indent=1).encode())
    return man


def _update_manifest(store, done):
    p = Path(store) / "manifest.json"
    man = json.loads(p.read_text())
    man["completed_chunks"] = sorted(done)
    atomic_write_bytes(p, json.dumps(man, indent=1).encode())


# -------------------------------------------------------------------------------- result


@dataclasses.dataclass
class MonteCarloResult:
    """A Monte Carlo study: `table` ``{name: (n_samples,) array}`` in sample order (``index``,
    ``result`` codes, ``steps`` and NaN-masked summaries), `seed`, `spec`
    (:class:`SummarySpec`), `wall_time` (s of this call).

    ``failed_indices``: samples whose code is not ``successful``; re-run one alone with
    ``distribution.sample(sample_key(seed, i))``."""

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
        """``{"count", "codes": {name: count}, "indices"}`` of the failed samples."""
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
        ``{column: limit}`` names one, the exceedance probability with its Wilson interval,
        over the successful samples."""
        from ._mc_statistics import exceedance, percentiles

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
        `limits` ``{column: limit}`` names one, the limit and its exceedance probability with
        interval. Returns the axes (2 per column: histogram, CDF)."""
        import matplotlib.pyplot as plt

        from ._mc_statistics import exceedance, percentiles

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
    scale: one :class:`MonteCarloResult` per value of `tolerances`."""
    import matplotlib.pyplot as plt

    from ._mc_statistics import exceedance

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
    from ._results import _item

    return _item(jnp.asarray(values))


# -------------------------------------------------------------------------------- runner


def _worker_task(payload):
    """Module-level task for processes and Dask: compute one chunk, write it, return it."""
    import bearingjax  # noqa: F401  (float64)

    (model, distribution, spec, seed, chunk, chunk_size, n_samples, store, lanes) = payload
    if store is not None:
        old = read_chunk(store, chunk)
        if old is not None:
            return chunk, old
    data = run_chunk(model, distribution, spec, seed, chunk, chunk_size, n_samples, lanes=lanes)
    if store is not None:
        write_chunk(store, chunk, data)
    return chunk, data


def _summary_spec(
    model, distribution, duration, transient, sample_rate, bands, window, simulate_options
) -> "SummarySpec":
    """What each sample keeps: record settings, band edges, the Table 3 lines to project on."""
    names, edges = _bands(bands, float(sample_rate))
    return SummarySpec(
        float(duration),
        float(transient),
        float(sample_rate),
        names,
        edges,
        _lines(model, distribution, float(duration), float(sample_rate)),
        window,
        tuple(sorted((simulate_options or {}).items())),
    )


def monte_carlo(
    model,
    distribution,
    n_samples: int,
    seed: int = 0,
    *,
    chunk_size: int = 8,
    lanes: int | None = None,
    duration: float = 0.01,
    transient: float = 0.005,
    sample_rate: float = 20_000.0,
    bands=None,
    window: str = "hann",
    store=None,
    progress: bool = True,
    workers: int | None = None,
    client=None,
    devices: int | None = None,
    device_strategy: str = "dispatch",
    simulate_options: dict | None = None,
    method: str = "time",
) -> MonteCarloResult:
    """Run `n_samples` simulations with waviness drawn from `distribution`; keep summaries.

    **Arguments:**
    - `model`: a :class:`RotorModel` (e.g. ``prepare(spindle, damping=modal_damping(spindle))``)
      or a :class:`Spindle` (prepared with 2 % modal damping).
    - `distribution`: a :class:`WavinessDistribution` per bearing (tuple, None for a perfect
      bearing) or one for the first bearing.
    - `n_samples`, `seed`: sample ``i`` uses ``fold_in(key(seed), i)``.
    - `chunk_size`: samples per chunk: per store file, per process / Dask task, per progress
      update.
    - `lanes`: samples per compiled call (a vmap of that many; 1: no vmap). Default: for the
      time solve 1 on a CPU (a vmapped block of 8 cost 1.2-1.6x per sample of a lone run) and 8
      on an accelerator; 256 for ``method="linear"`` (there the per-call overhead dominates
      small blocks; use a `chunk_size` that is a multiple). The default is stored with the
      run, so resuming on another backend refuses rather than mixes. Results are
      bit-identical for any `chunk_size`, worker or device count at one `lanes`; another
      `lanes` agrees to the solver tolerance.
    - `duration`, `transient`, `sample_rate`: of each record (s, s, Hz); the transient is
      discarded.
    - `bands`: :class:`Band` sequence or ``[(low, high), ...]`` Hz; default ISO 15242 (needs
      ``sample_rate >= 20 kHz``).
    - `window`: spectral window of the band levels and line projections.
    - `store`: a directory: one ``chunk_NNNNNN.npz`` per finished chunk and ``manifest.json``
      (arguments, versions, completed chunks), written atomically. The same call into the same
      store resumes (finished chunks are read back, not recomputed); other arguments refuse.
    - `progress`: a tqdm bar over samples.
    - `workers`: run chunks in that many spawned processes on this machine.
    - `client`: a ``dask.distributed.Client``: chunks become Dask tasks (each writes its chunk
      file into `store` if given, so the store must be on a shared file system).
    - `devices`: run the blocks of each chunk on that many JAX devices at once.
      `device_strategy`: ``"dispatch"`` (each device runs the one-device program:
      bit-identical) or ``"shard_map"`` (a device mesh; agrees to the solver tolerance only, see
      :func:`run_chunk`).
    - `simulate_options`: extra keywords for :func:`simulate` (``solver``, ``rtol``, ...).
    - `method`: ``"time"`` (the time solve) or ``"linear"``: the first-order frequency-domain
      path (:func:`linearise` once, then each sample's lines; no time stepping, same columns;
      see ``bearingjax._mc_linear``). `model` may then be a :class:`LinearModel`. Raises
      :class:`SolverError` where the linearisation does not apply.

    **Returns:** :class:`MonteCarloResult`.
    """
    t0 = time.perf_counter()
    model, lin = split_linear(model, method)
    if isinstance(model, Spindle):
        model = prepare(model, damping=modal_damping(model, 0.02))
    if not isinstance(model, RotorModel):
        raise TypeError(f"model must be a RotorModel or Spindle, got {type(model).__name__}")
    if isinstance(distribution, WavinessDistribution):
        distribution = (distribution,) + (None,) * (len(model.spindle.bearings) - 1)
    distribution = tuple(distribution)
    if len(distribution) != len(model.spindle.bearings):
        raise ValueError(
            f"distribution has {len(distribution)} entries, the spindle "
            f"{len(model.spindle.bearings)} bearings"
        )
    for k, (d, b) in enumerate(zip(distribution, model.spindle.bearings)):
        if d is not None and d.n_balls != b.n_balls:
            raise ValueError(
                f"distribution[{k}] is for {d.n_balls} balls, bearing {k} has {b.n_balls}"
            )
    if lanes is None:
        lanes = _default_lanes(method)
    for name, v in (("n_samples", n_samples), ("chunk_size", chunk_size), ("lanes", lanes)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"{name} = {v!r} must be an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**32:
        raise ValueError(f"seed = {seed!r} must be an integer in [0, 2^32)")
    if devices is not None and (
        isinstance(devices, bool) or not isinstance(devices, (int, np.integer)) or devices < 1
    ):
        raise ValueError(f"devices = {devices!r} must be an integer >= 1")
    if device_strategy not in ("dispatch", "shard_map"):
        raise ValueError(f"device_strategy = {device_strategy!r} must be 'dispatch' or 'shard_map'")
    if devices and devices > len(jax.devices()):
        raise ValueError(f"devices = {devices} but JAX sees {len(jax.devices())}")
    if workers is not None and client is not None:
        raise ValueError("give workers= or client=, not both")
    spec = _summary_spec(
        model, distribution, duration, transient, sample_rate, bands, window, simulate_options
    )
    if method == "linear":  # the chunks run a LinearMCModel (sample_summary dispatches on it)
        model = linear_model_for(model, lin)
    n_chunks = -(-int(n_samples) // int(chunk_size))
    chunks = {}
    if store is not None:
        arguments = {
            "method": method,
            "n_samples": int(n_samples),
            "seed": int(seed),
            "chunk_size": int(chunk_size),
            "lanes": int(lanes),
            "spec": json.loads(json.dumps(dataclasses.asdict(spec), default=str)),
            "model": _fingerprint(model),
            "distribution": _fingerprint(distribution),
        }
        man = _open_store(store, arguments, n_chunks)
        for c in man["completed_chunks"]:
            chunks[c] = read_chunk(store, c)
    todo = [c for c in range(n_chunks) if c not in chunks]
    bar = _bar(progress, n_samples, sum(len(v["index"]) for v in chunks.values()))

    def done(c, data):
        chunks[c] = data
        if bar is not None:
            bar.update(len(data["index"]))
        if store is not None:
            _update_manifest(store, chunks)

    store_arg = None if store is None else str(store)

    def payload(c):
        return (
            model,
            distribution,
            spec,
            int(seed),
            c,
            int(chunk_size),
            int(n_samples),
            store_arg,
            int(lanes),
        )

    try:
        if client is not None:
            from dask.distributed import as_completed

            futs = [client.submit(_worker_task, payload(c), pure=False) for c in todo]
            for fut in as_completed(futs):
                done(*fut.result())
        elif workers is not None and workers > 1 and todo:
            import concurrent.futures as cf
            import multiprocessing as mp

            with cf.ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as ex:
                for fut in cf.as_completed([ex.submit(_worker_task, payload(c)) for c in todo]):
                    done(*fut.result())
        else:
            for c in todo:
                data = run_chunk(
                    model,
                    distribution,
                    spec,
                    seed,
                    c,
                    chunk_size,
                    n_samples,
                    devices,
                    lanes,
                    device_strategy,
                )
                if store is not None:
                    write_chunk(store, c, data)
                done(c, data)
    finally:
        if bar is not None:
            bar.close()
    keys = chunks[0].keys()
    table = {k: np.concatenate([chunks[c][k] for c in range(n_chunks)]) for k in keys}
    return MonteCarloResult(table, int(seed), spec, int(chunk_size), time.perf_counter() - t0)


def _default_lanes(method: str) -> int:
    """Samples per compiled call when `lanes` is not given: 256 for the linear path; for the
    time solve 1 on a CPU (measured 1.2-1.6x the cost per sample of a lone run for a block of
    8, paper spindle, 20 orders per component; with the sequential XLA:CPU scheduler about 1x,
    as the vector field's cost grows with the batch width) and 8 on an accelerator."""
    if method == "linear":
        return 256
    return 1 if jax.default_backend() == "cpu" else 8


def _bar(progress, total, initial):
    if not progress:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    return tqdm(
        total=int(total),
        initial=int(initial),
        unit="sample",
        desc="monte_carlo",
        disable=os.environ.get("BEARINGJAX_NO_PROGRESS") == "1",
    )


# --------------------------------------------------------------------------- sensitivity


def mean_level(model, distribution, spec: SummarySpec, column: str, keys, limit=None, width=None):
    """Mean of summary `column` over the samples of `keys` (or, with `limit` and `width`, the
    smoothed exceedance probability ``mean(sigmoid((level - limit) / width))``); the function
    whose gradient :func:`sensitivity` takes. Differentiable in `distribution`."""
    vals = jax.vmap(lambda k: sample_summary(model, distribution, spec, k)[column])(keys)
    if limit is not None:
        vals = jax.nn.sigmoid((vals - limit) / width)
    return jnp.mean(vals)


@eqx.filter_jit
def _value_and_grad(model, distribution, spec, column, keys, limit, width):
    f = lambda d: mean_level(model, d, spec, column, keys, limit, width)  # noqa: E731
    return eqx.filter_value_and_grad(f)(distribution)


def sensitivity(
    model,
    distribution,
    column: str,
    n_samples: int,
    seed: int = 0,
    *,
    duration=0.01,
    transient=0.005,
    sample_rate=20_000.0,
    bands=None,
    window="hann",
    limit=None,
    width=None,
    simulate_options=None,
    method: str = "time",
):
    """Pathwise derivative of the mean of `column` (or of the smoothed exceedance probability
    of `limit`, with sigmoid `width`) with respect to every parameter of `distribution`, at
    fixed keys ``sample_key(seed, i)``, through the vmapped simulation and the implicit ball
    equilibria.

    **Returns:** ``(value, gradient, table)``: the value, the gradient (a distribution-shaped
    pytree) and a list of ``(parameter name, derivative, derivative x parameter)`` rows sorted
    by ``|derivative x parameter|`` (the effect of a 100 % change of a tolerance, to first
    order): the order whose tolerance to tighten comes first.

    `method`: ``"time"`` or ``"linear"`` (the first-order path, as :func:`monte_carlo`).
    """
    from ._distributions import flat_parameters, parameter_names

    model, lin = split_linear(model, method)

    if isinstance(distribution, WavinessDistribution):
        distribution = (distribution,) + (None,) * (len(model.spindle.bearings) - 1)
    distribution = tuple(distribution)
    spec = _summary_spec(
        model, distribution, duration, transient, sample_rate, bands, window, simulate_options
    )
    keys = jax.vmap(lambda i: sample_key(seed, i))(jnp.arange(n_samples, dtype=jnp.uint32))
    lim = None if limit is None else jnp.asarray(limit, float)
    wid = None if width is None else jnp.asarray(width, float)
    if method == "linear":
        model = linear_model_for(model, lin)
    value, grad = _value_and_grad(model, distribution, spec, column, keys, lim, wid)
    g, p = flat_parameters(grad), flat_parameters(distribution)
    rows = sorted(zip(parameter_names(distribution), g, g * p), key=lambda r: -abs(r[2]))
    return float(value), grad, [(n, float(a), float(b)) for n, a, b in rows]


def plot_sensitivity(rows, ax=None, top: int = 15):
    """Bar plot of the sensitivity table (``derivative x parameter``), largest first."""
    import matplotlib.pyplot as plt

    rows = [r for r in rows if r[2] != 0][:top]
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 0.3 * len(rows) + 1))
    ax.barh([r[0] for r in rows][::-1], [r[2] for r in rows][::-1])
    ax.set_xlabel("d level / d log(parameter)")
    return ax
