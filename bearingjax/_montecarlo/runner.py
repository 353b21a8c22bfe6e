"""Monte Carlo of random waviness: per-sample summaries, a chunked runner with a resumable
store, processes / Dask / devices, and pathwise sensitivities.

Each sample `i` draws its waviness from `fold_in(key(seed), i)`, runs [`bearingjax.simulate`][]
and keeps only summaries (never the time series): band RMS of the rotor velocity at each
bearing (radial, axial) and of the bearing forces, the amplitude of every Table 3 line of the
sampled components, the smallest ball contact load and the result code. Failed samples keep
their code and have NaN summaries; they never poison the batch.

Samples run in chunks (the unit of storage and of work for processes and Dask workers), each
computed as blocks of exactly `lanes` samples by one compiled vmapped program per structure
(the last block padded, not recompiled). A sample's result depends only on (seed, index,
lanes): bit-identical whatever the chunk size, process, Dask worker, device count or resume
(see `run_chunk`).

Levels. By default (`levels="steady"`) the band levels and lines are the steady state's: each
sample starts on the spectral engine's steady state and its record's leakage is corrected by
the engine's lines (`sample_summary`). `levels="record"` keeps each record's own levels.

Damping. With the paper's numerical damping alone the rocking modes barely decay: pass a
physical damping, e.g. `prepare(spindle, damping=modal_damping(spindle, 0.02))` (2 % modal
damping, what a `Spindle` gets here). A sample started at rest is read after the settle time
`settle_time(model)`, about `7 / (zeta omega_n)` of the slowest mode.
"""

import concurrent.futures as cf
import dataclasses
import json
import multiprocessing as mp
import os
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._cache import active_cache, cache_dir, enable_compilation_cache
from .._model import RotorModel, modal_damping, prepare
from .._optional import optional_import
from .._progress import progress as progress_bar
from .._results import RESULTS
from .._rotor import Spindle
from .distributions import WavinessDistribution, sample_key
from .linear import split_linear
from .result import MonteCarloResult
from .store import fingerprint, open_store, read_chunk, update_manifest, write_chunk
from .summary import TimeMCModel, sample_summary, study_setup


@dataclasses.dataclass(frozen=True)
class RunRecord:
    """How a Monte Carlo run is cut up and where it runs, passed whole to every chunk (a worker
    process and a Dask task receive the same record): `seed`, `n_samples`, `chunk_size`,
    `lanes` (samples per compiled call), `devices` and `device_strategy` (JAX devices of one
    process), `workers` (processes), `method`. Checked once, here; options that cannot combine
    are refused by name."""

    seed: int
    n_samples: int
    chunk_size: int = 8
    lanes: int = 1
    devices: int | None = None
    device_strategy: str = "dispatch"
    workers: int | None = None
    method: str = "time"
    fallback: bool = False

    def __post_init__(self):
        for name in ("n_samples", "chunk_size", "lanes"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name} = {v!r} must be an integer >= 1")
        s = self.seed
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or not 0 <= s < 2**32:
            raise ValueError(f"seed = {s!r} must be an integer in [0, 2^32)")
        d = self.devices
        if d is not None and (isinstance(d, bool) or not isinstance(d, (int, np.integer)) or d < 1):
            raise ValueError(f"devices = {d!r} must be an integer >= 1")
        if self.device_strategy not in ("dispatch", "shard_map"):
            raise ValueError(
                f"device_strategy = {self.device_strategy!r} must be 'dispatch' or 'shard_map'"
            )
        w = self.workers
        if w is not None and (isinstance(w, bool) or not isinstance(w, (int, np.integer)) or w < 1):
            raise ValueError(f"workers = {w!r} must be an integer >= 1")
        if d and d > 1 and w and w > 1:
            raise ValueError(
                f"devices = {d} cannot combine with workers = {w}: each worker process is one "
                "JAX process with its own devices; use devices= in one process or workers="
            )
        if d and d > len(jax.devices()):
            raise ValueError(f"devices = {d} but JAX sees {len(jax.devices())}")
        if self.fallback and self.method != "spectral":
            raise ValueError(f"fallback=True needs method='spectral', got {self.method!r}")

    @property
    def n_chunks(self) -> int:
        return -(-int(self.n_samples) // int(self.chunk_size))

    def stored_arguments(self) -> dict:
        """The part of the record that decides the results (the store refuses to mix runs that
        differ in it): not the devices, workers or strategy, which leave results bit-identical
        (`shard_map` agrees to the solver tolerance only; see `run_chunk`)."""
        out = {
            "method": self.method,
            "n_samples": int(self.n_samples),
            "seed": int(self.seed),
            "chunk_size": int(self.chunk_size),
            "lanes": int(self.lanes),
        }
        if self.fallback:  # only when set: stores of runs without it keep their arguments
            out["fallback"] = True
        return out


@eqx.filter_jit
def _chunk(model, distribution, spec, seed, indices):
    keys = jax.vmap(lambda i: sample_key(seed, i))(indices)
    if indices.shape[0] == 1:
        # One lane: no vmap at all. On a CPU a vmapped block costs at least as much per sample
        # as a lone run: the vector field's cost grows with the batch width (vmapped over 8
        # states it costs 8.6x one), so there is nothing to amortise
        # (experiments/benchmark_monte_carlo.py, benchmark_simulate.py).
        out = sample_summary(model, distribution, spec, keys[0])
        return jax.tree_util.tree_map(lambda x: jnp.asarray(x)[None], out)
    return jax.vmap(lambda k: sample_summary(model, distribution, spec, k))(keys)


def _chunk_sharded(model, distribution, spec, seed, indices, n_devices):
    """The block split over `n_devices` devices with `jax.shard_map` (explicit mesh), each
    device running `indices.size / n_devices` lanes. Not bit-identical to the one-device
    program (see `run_chunk`)."""
    from jax.sharding import NamedSharding
    from jax.sharding import PartitionSpec as P

    mesh = jax.make_mesh((n_devices,), ("batch",), devices=jax.devices()[:n_devices])
    params, static = eqx.partition((model, distribution), eqx.is_array)

    def body(params, seed, idx):
        m, d = eqx.combine(params, static)
        keys = jax.vmap(lambda i: sample_key(seed, i))(idx)
        return jax.vmap(lambda k: sample_summary(m, d, spec, k))(keys)

    f = jax.jit(
        jax.shard_map(
            body, mesh=mesh, in_specs=(P(), P(), P("batch")), out_specs=P("batch"), check_vma=False
        )
    )
    rep = NamedSharding(mesh, P())
    params = jax.device_put(params, rep)
    seed = jax.device_put(seed, rep)
    indices = jax.device_put(indices, NamedSharding(mesh, P("batch")))
    return f(params, seed, indices)


def _lane_blocks(start, stop, lanes):
    """Sample indices `start..stop-1` in blocks of `lanes`, the last padded with its last
    sample (the padding's results are dropped)."""
    idx = np.arange(start, stop)
    n_blocks = -(-idx.size // lanes)
    pad = np.full(n_blocks * lanes - idx.size, stop - 1)
    return np.concatenate([idx, pad]).reshape(n_blocks, lanes)


def run_chunk(model, distribution, spec, record: RunRecord, chunk: int):
    """Summaries of chunk number `chunk` (numpy dict, only the real samples, padding
    dropped).

    Bit-identity. Every sample is computed by the same compiled program: a vmap over exactly
    `lanes` samples. The chunk runs as `ceil(chunk_size / lanes)` such blocks, so a sample's
    result depends only on (seed, index, lanes), not on the chunk size, the process, the Dask
    worker, the device or a resume. Measured: lanes are independent of their position and of
    their neighbours within a block (shifted and reversed blocks agree bitwise), but a vmap of
    another width compiles to other fused arithmetic whose last-bit differences the adaptive
    step sequence carries up to the solver tolerance (widths 1, 2, 8 and 16 differ by ~1e-6
    relative and one step in ~100).

    Devices (`devices` > 1). `device_strategy="dispatch"` (default): blocks go round-robin to
    the devices, each running the same one-device program on its committed inputs
    (asynchronous dispatch, so the devices work at once): bit-identical to one device.
    `"shard_map"`: each group of `devices` blocks runs as one `jax.shard_map` over a
    device mesh; XLA compiles the partitioned program differently, so it agrees with one
    device only to the solver tolerance (measured ~1e-4 relative on the bands of the
    forces), not bitwise.
    """
    lanes = int(record.lanes)
    start = chunk * record.chunk_size
    stop = min(start + record.chunk_size, record.n_samples)
    blocks = _lane_blocks(start, stop, lanes)
    seed = jnp.asarray(record.seed, dtype=jnp.uint32)
    n_dev = int(record.devices or 1)
    if n_dev > 1 and record.device_strategy == "shard_map":
        groups = -(-len(blocks) // n_dev)
        fill = np.repeat(blocks[-1:], groups * n_dev - len(blocks), axis=0)
        grouped = np.concatenate([blocks, fill]).reshape(groups, n_dev * lanes)
        outs = [
            _chunk_sharded(model, distribution, spec, seed, jnp.asarray(g, jnp.uint32), n_dev)
            for g in grouped
        ]
    elif n_dev > 1:
        params, static = eqx.partition((model, distribution, seed), eqx.is_array)
        placed = [jax.device_put(params, d) for d in jax.devices()[:n_dev]]
        outs = []
        for i, b in enumerate(blocks):  # dispatched asynchronously, gathered below
            m, d, k = eqx.combine(placed[i % n_dev], static)
            idx = jax.device_put(jnp.asarray(b, dtype=jnp.uint32), jax.devices()[i % n_dev])
            outs.append(_chunk(m, d, spec, k, idx))
    else:
        outs = [
            _chunk(model, distribution, spec, seed, jnp.asarray(b, dtype=jnp.uint32))
            for b in blocks
        ]
    n = stop - start
    out = {k: np.concatenate([np.asarray(o[k]) for o in outs])[:n] for k in outs[0]}
    out["index"] = np.arange(start, stop)
    if record.method == "spectral":
        out["fallback"] = np.zeros(n, np.int8)
        if record.fallback:
            bad = out["result"] != int(RESULTS.successful._value)
            _fall_back(model.lin.model, distribution, spec, seed, out, bad)
    elif isinstance(model, TimeMCModel):
        out["fallback"] = np.zeros(n, np.int8)
        _fall_back(model, distribution, spec, seed, out, ~out.pop("steady"))
    return out


def spec_arguments(spec) -> dict:
    """The `SummarySpec` as the store records it; a record's levels (`levels="record"`) leave
    the arguments of earlier stores as they were."""
    out = dataclasses.asdict(spec)
    if out["levels"] == "record":
        del out["levels"], out["settle"]
    return out


def _fall_back(time_model, distribution, spec, seed, out, bad):
    """Samples the spectral engine refused (`bad`: any result code, or no steady state to
    start on) are computed again by the time solve, one lane each (the time solve's own
    program). With `levels="steady"`, or a time solve started on the engine's state, they start
    at rest and keep the record's levels after the settle time `spec.settle`: the same program
    for `method="spectral"` and `"time"`, so the two agree bit for bit. Their `fallback`
    column is 1."""
    if spec.levels == "steady" or isinstance(time_model, TimeMCModel):
        transient = max(spec.transient, spec.settle)
        spec = dataclasses.replace(spec, transient=transient, levels="record")
        time_model = getattr(time_model, "model", time_model)
    for i in np.nonzero(bad)[0]:
        idx = jnp.asarray([out["index"][i]], dtype=jnp.uint32)
        row = _chunk(time_model, distribution, spec, seed, idx)
        for k, v in row.items():
            if k in out:
                out[k][i] = np.asarray(v)[0]
        out["fallback"][i] = 1


def _start_worker(cache: str | None, pin: bool) -> None:
    """Initializer of each spawned worker process, before its first computation.

    - `pin`: bind the process to one of the parent's CPUs (the k-th worker to the k-th,
      cyclically). XLA sizes its CPU thread pools from the CPUs a process may run on when
      its backend starts, so each worker's intra-op threads then stay on its own core
      instead of competing with the other workers' for all of them.
    - `cache`: the persistent compilation cache folder (`enable_compilation_cache`): the
      workers read the programs compiled before (by an earlier study or another worker)
      instead of compiling them again."""
    if pin and hasattr(os, "sched_setaffinity"):
        cpus = sorted(os.sched_getaffinity(0))
        ident = mp.current_process()._identity
        if len(cpus) > 1 and ident:
            os.sched_setaffinity(0, {cpus[(ident[-1] - 1) % len(cpus)]})
    if cache is not None:
        enable_compilation_cache(cache)


def _worker_task(model, distribution, spec, record: RunRecord, chunk: int, store):
    """Module-level task for processes and Dask: compute one chunk, write it, return it."""
    import bearingjax  # noqa: F401  (float64)

    if store is not None:
        old = read_chunk(store, chunk)
        if old is not None:
            return chunk, old
    data = run_chunk(model, distribution, spec, record, chunk)
    if store is not None:
        write_chunk(store, chunk, data)
    return chunk, data


def monte_carlo(
    model,
    distribution,
    n_samples: int,
    seed: int = 0,
    *,
    chunk_size: int = 8,
    lanes: int | None = None,
    duration: float | None = None,
    transient: float | None = None,
    sample_rate: float = 20_000.0,
    bands=None,
    window: str = "hann",
    store=None,
    progress: bool = True,
    workers: int | None = None,
    pin_workers: bool = True,
    worker_cache: bool | str = True,
    client=None,
    devices: int | None = None,
    device_strategy: str = "dispatch",
    simulate_options: dict | None = None,
    fallback: bool | None = None,
    method: str = "time",
    levels: str = "steady",
) -> MonteCarloResult:
    """Run `n_samples` simulations with waviness drawn from `distribution`; keep summaries.

    **Arguments:**

    - `model`: a [`bearingjax.RotorModel`][] (e.g. `prepare(spindle,
      damping=modal_damping(spindle))`) or a [`bearingjax.Spindle`][] (prepared with 2 % modal
      damping); a [`bearingjax.SpectralModel`][] of it is reused (for `method="spectral"`, and
      for the time solve's steady levels) instead of computed again (seconds per study).
    - `distribution`: a [`bearingjax.WavinessDistribution`][] per bearing (tuple, None for a perfect
      bearing) or one for the first bearing.
    - `n_samples`, `seed`: sample `i` uses `fold_in(key(seed), i)`.
    - `chunk_size`: samples per chunk: per store file, per process / Dask task, per progress
      update.
    - `lanes`: samples per compiled call (a vmap of that many; 1: no vmap). Default: for the
      time solve 1 on a CPU (a vmapped block of 8 cost 1.2-1.6x per sample of a lone run) and 8
      on an accelerator; 256 for `method="linear"` (there the per-call overhead dominates
      small blocks; use a `chunk_size` that is a multiple). The default is stored with the
      run, so resuming on another backend refuses rather than mixes. Results are
      bit-identical for any `chunk_size`, worker or device count at one `lanes`; another
      `lanes` agrees to the solver tolerance.
    - `levels`: what the band levels and line amplitudes are. `"steady"` (default): the steady
      state's, as an infinitely long record would read them (every line's `A^2 / 2` in the
      band `[low, high)` holding its frequency). The time solve starts each sample on the
      spectral engine's steady state (no start-up transient) and its record's leakage is
      corrected by the engine's lines (`_montecarlo.summary.sample_summary`), so a short
      record is enough: on a 15-ball pair at 20000 rpm and on the paper's spindle the 20 ms
      default is within 3 % of a 0.4 s steady record in every band
      (`experiments/mc_record_convergence.py`). A sample the engine refuses starts at rest
      and is read after the settle time (`fallback` column 1); where the engine does not
      apply at all (e.g. external loads) a warning says so and `"record"` is used.
      `method="linear"` / `"spectral"` count each line in its band (`leakage="none"`).
      `"record"`: the levels of each record as a spectrum analyser would read them (the
      record's leakage and beating of close lines; the time solve from rest, or from
      `simulate_options["y0"]`; the frequency-domain paths reproduce that record's leakage).
    - `duration`, `transient`, `sample_rate`: of each record (s, s, Hz); the transient is
      discarded. Defaults: 0.02 s and 0 with `levels="steady"`; 0.1 s and the settle time
      (the slowest mode of the linearised rotor decays by 1e-3,
      `_montecarlo.summary.settle_time`) with `"record"`. A record with fewer than 8 bins in
      its narrowest band, or a transient shorter than the settle time, is warned about
      (`levels="record"`).
    - `bands`: [`bearingjax.Band`][] sequence or `[(low, high), ...]` Hz; default ISO 15242 (needs
      `sample_rate >= 20 kHz`).
    - `window`: spectral window of the band levels and line projections.
    - `store`: a directory: one `chunk_NNNNNN.npz` per finished chunk and `manifest.json`
      (arguments, versions, completed chunks), written atomically. The same call into the same
      store resumes (finished chunks are read back, not recomputed); other arguments refuse.
    - `progress`: progress over samples: a tqdm bar on a terminal, else plain lines (start,
      every 10 %, end); `BEARINGJAX_NO_PROGRESS=1` turns it off.
    - `workers`: run chunks in that many spawned processes on this machine.
      `pin_workers` (default True) binds each to one CPU of this process's, so that their
      XLA thread pools do not compete for the same cores. `worker_cache`: the persistent
      compilation cache the workers read and write (`True`, the default: this process's,
      see [`bearingjax.enable_compilation_cache`][], else `cache_dir()`,
      `$BEARINGJAX_CACHE_DIR` or `~/.cache/bearingjax/jax`; a folder; or `False`, none): a
      worker then reads the programs compiled before instead of compiling them (a cold
      cache: the workers compile at the same time, once each).
    - `client`: a `dask.distributed.Client`: chunks become Dask tasks (each writes its chunk
      file into `store` if given, so the store must be on a shared file system).
    - `devices`: run the blocks of each chunk on that many JAX devices at once.
      `device_strategy`: `"dispatch"` (each device runs the one-device program:
      bit-identical) or `"shard_map"` (a device mesh; agrees to the solver tolerance only, see
      `run_chunk`).
    - `simulate_options`: extra keywords for [`bearingjax.simulate`][] (`solver`, `rtol`, ...).
    - `method`: `"time"` (the time solve), `"spectral"` (the steady-state spectral engine,
      [`bearingjax.spectral_response`][]: every line to second order in the waviness, each
      sample checked against the exact equations, codes `series_not_converged` and
      `contact_lost` where it does not hold) or `"linear"` (its first-order lines only:
      Table 3). Both frequency methods linearise once, then read each sample's lines (no time
      stepping, the same columns, the record's window leakage; see
      `bearingjax._montecarlo.linear`); `model` may then be a [`bearingjax.LinearModel`][] (or
      [`bearingjax.SpectralModel`][]). Raises [`bearingjax.SolverError`][] where the
      linearisation does not apply.
    - `fallback`: with `method="spectral"` (default True there), a sample the engine refuses
      (any result code: `series_not_converged`, `contact_lost`, ...) is computed again by the
      time solve; the table's `fallback` column is 1 for those samples (with
      `levels="steady"`: started at rest, read after the settle time).

    **Returns:** [`bearingjax.MonteCarloResult`][].
    """
    if not isinstance(pin_workers, bool):
        raise ValueError(f"pin_workers = {pin_workers!r} must be True or False")
    if not isinstance(worker_cache, (bool, str, os.PathLike)):
        raise ValueError(f"worker_cache = {worker_cache!r} must be True, False or a folder")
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
    if workers is not None and client is not None:
        raise ValueError("give workers= or client=, not both")
    if client is not None and devices and devices > 1:
        raise ValueError(
            f"devices = {devices} cannot combine with client=: each Dask worker runs its chunks "
            "on its own devices; pass devices=None"
        )
    record = RunRecord(
        seed=seed,
        n_samples=n_samples,
        chunk_size=chunk_size,
        lanes=_default_lanes(method) if lanes is None else lanes,
        devices=devices,
        device_strategy=device_strategy,
        workers=workers,
        method=method,
        fallback=(method == "spectral") if fallback is None else bool(fallback),
    )
    # The chunks run a TimeMCModel, LinearMCModel or SpectralMCModel (sample_summary
    # dispatches on it); the record's defaults follow `levels`.
    model, spec = study_setup(
        model,
        lin,
        distribution,
        method,
        levels,
        duration,
        transient,
        sample_rate,
        bands,
        window,
        simulate_options,
    )
    n_chunks = record.n_chunks
    chunks = {}
    if store is not None:
        arguments = {
            **record.stored_arguments(),
            "spec": json.loads(json.dumps(spec_arguments(spec), default=str)),
            "model": fingerprint(model),
            "distribution": fingerprint(distribution),
        }
        man = open_store(store, arguments, n_chunks)
        for c in man["completed_chunks"]:
            chunks[c] = read_chunk(store, c)
    todo = [c for c in range(n_chunks) if c not in chunks]
    done_before = sum(len(v["index"]) for v in chunks.values())
    bar = progress_bar(
        "monte_carlo", int(n_samples), "samples", initial=done_before, enabled=progress
    )

    def done(c, data):
        chunks[c] = data
        if bar is not None:
            bar.update(len(data["index"]))
        if store is not None:
            update_manifest(store, chunks)

    task = (model, distribution, spec, record)
    store_arg = None if store is None else str(store)
    try:
        if client is not None:
            as_completed = optional_import("dask.distributed", "client=").as_completed

            futs = [client.submit(_worker_task, *task, c, store_arg, pure=False) for c in todo]
            for fut in as_completed(futs):
                done(*fut.result())
        elif workers is not None and workers > 1 and todo:
            if worker_cache is True:
                cache = active_cache() or str(cache_dir())
            elif worker_cache is False:
                cache = None
            else:
                cache = str(worker_cache)
            with cf.ProcessPoolExecutor(
                workers, mp_context=mp.get_context("spawn"), initializer=_start_worker,
                initargs=(cache, pin_workers),
            ) as ex:  # fmt: skip
                futs = [ex.submit(_worker_task, *task, c, store_arg) for c in todo]
                for fut in cf.as_completed(futs):
                    done(*fut.result())
        else:
            for c in todo:
                data = run_chunk(*task, c)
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
    if method == "spectral":
        return 64
    return 1 if jax.default_backend() == "cpu" else 8
