"""Monte Carlo runner: failed samples masked, linear line amplitudes, store resume (in process
and after SIGKILL), processes, Dask, devices, modal damping, pathwise sensitivities vs
finite differences with common random numbers."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import _mc_job as job  # noqa: E402

import bearingjax as bj  # noqa: E402
from bearingjax import modal_damping, monte_carlo  # noqa: E402
from bearingjax._cache import active_cache  # noqa: E402
from bearingjax._montecarlo.distributions import (  # noqa: E402
    OrderLaw,
    WavinessDistribution,
    sample_key,
    sample_waviness,
)
from bearingjax._montecarlo.runner import RunRecord, _start_worker  # noqa: E402

ROOT = Path(__file__).parent.parent
N = 3  # seed 354: inner l=2 amplitudes 51 um, 0.05 and 0.03 um; l=16 0.18, 0.15, 0.07 um


@pytest.fixture(scope="module")
def setup():
    return job.setup()


@pytest.fixture(scope="module")
def mc(setup, tmp_path_factory):
    store = tmp_path_factory.mktemp("mc")
    model, dist = setup
    res = monte_carlo(model, dist, N, job.SEED, chunk_size=job.CHUNK, store=store, **job.OPTIONS)
    return res, store


def amplitudes(dist, n=N):
    return np.array(
        [
            float(sample_waviness(dist, sample_key(job.SEED, i))[0].inner_radial.amplitudes[0])
            for i in range(n)
        ]
    )


def test_modal_damping_gives_the_ratios(paper_spindle):
    c = modal_damping(paper_spindle, 0.02)
    m = np.asarray(paper_spindle.rotor.mass_matrix)
    k = np.asarray(bj.rotor_stiffness(paper_spindle))
    lam, phi = np.linalg.eigh(np.linalg.inv(np.sqrt(m)) @ k @ np.linalg.inv(np.sqrt(m)))
    phi = np.linalg.inv(np.sqrt(m)) @ phi
    zeta = np.diag(phi.T @ c @ phi) / (2 * np.sqrt(lam))
    np.testing.assert_allclose(zeta, 0.02, rtol=1e-8)
    assert np.allclose(c, c.T) and np.min(np.linalg.eigvalsh(c)) > -1e-9 * np.abs(c).max()


@pytest.fixture(scope="module")
def mc_fail():
    """Without F_c and M_G, at 1 kN and 1000 rpm, inner-race l = 3 waviness (which the rotor
    cannot follow: 16 balls pass no net force for l = 3) of some 10 um takes a ball off its
    races: there is no equilibrium. (With F_c a ball wedges outward and keeps both contacts, so
    the paper's case does not unload even at 100 um.) Amplitudes uniform up to 40 um: the
    larger ones fail, the smaller ones run."""
    sp = bj.presets.jang_jeong_2004(
        speed_rpm=1000.0, preload=1000.0, centrifugal=False, gyroscopic=False
    )
    model = bj.prepare(sp, damping=modal_damping(sp, 0.05))
    dist = WavinessDistribution(16, inner_radial=OrderLaw((3,), "uniform", 40e-6))
    res = monte_carlo(model, (dist, None), 6, 3, chunk_size=job.CHUNK, **job.OPTIONS)
    return res, (dist, None)


# Slow (its own spindle without F_c/M_G compiles a second Monte Carlo): under 5 min.
@pytest.mark.slow
def test_failed_sample_is_masked_not_poisoning(mc_fail):
    res, dist = mc_fail
    f = res.failures
    ok = res.success
    amp = np.array(
        [
            float(sample_waviness(dist, sample_key(3, i))[0].inner_radial.amplitudes[0])
            for i in range(res.n_samples)
        ]
    )
    assert 0 < f["count"] < res.n_samples, (f, amp)
    assert set(f["codes"]) == {"contact_lost"}, f
    assert list(f["indices"]) == list(np.flatnonzero(~ok))
    # The physics orders them: every failed sample has more waviness than every good one.
    assert amp[~ok].min() > amp[ok].max(), (amp, ok)
    for k in res.levels():
        assert np.all(np.isnan(res.table[k][~ok])), k
        assert np.all(np.isfinite(res.table[k][ok])), k
    # Stopped within a few hundred steps of failing, not after max_steps (19000 here).
    assert res.table["steps"][~ok].max() < 1000, res.table["steps"]


def test_line_amplitude_is_linear_in_the_waviness(mc, setup):
    """Inner l = Z waviness gives the axial line Z (f - f_c) (Table 3); in the linear range its
    velocity amplitude is proportional to the sampled waviness amplitude (so a Rayleigh
    tolerance gives a Rayleigh line amplitude). In these 5 ms records after 4 ms the start-up
    transient (phase-dependent) still leaks into the line: the ratio agrees within 35 % only
    (measured 1.50e4 vs 1.17e4 (m/s)/m); the closed-form Rayleigh statistics are tested on
    synthetic draws in test_distributions.py."""
    res, _ = mc
    a = amplitudes(setup[1])
    name = [k for k in res.levels() if k.startswith("b0.line.I.axial")]
    assert len(name) == 1, res.levels()
    ratio = res.table[name[0]][1:] / a[1:]
    assert ratio[0] == pytest.approx(ratio[1], rel=0.35), ratio
    assert 5e3 < ratio[0] < 5e4
    assert float(name[0].split("axial.")[1][:-2]) == pytest.approx(
        16 * (10_000 / 60 - float(setup[0].bearings[0].cage_speed) / (2 * np.pi)), rel=1e-3
    )


def test_plots_show_the_statistics(mc):
    """The histogram/CDF plot marks the P90 and the limit with the values of summary()."""
    import matplotlib

    matplotlib.use("Agg")
    res, _ = mc
    col = [k for k in res.levels() if k.startswith("b0.velocity_axial.")][0]
    limit = float(np.nanmedian(res.table[col]))
    axes = res.plot([col], limits={col: limit})
    s = res.summary(limits={col: limit})[col]
    labels = [t.get_text() for t in axes[0][1].get_legend().get_texts()]
    assert labels[0] == f"P90 {s['percentiles'][90][0]:.3g}"
    assert f"P(exceed) {s['exceedance']['p']:.3f}" in labels[1]
    ax = bj.plot_exceedance([1.0, 2.0], [res, res], col, limit)
    assert np.allclose(ax.lines[0].get_ydata(), s["exceedance"]["p"])
    with pytest.raises(ValueError, match="unknown columns"):
        res.plot(["nope"])


def test_results_do_not_depend_on_the_chunk_size(mc, setup):
    """Chunks of 1 instead of 2: other blocks of `lanes` samples (each sample beside a copy of
    itself instead of its neighbour), bitwise the same table (the chunk is the unit of storage
    and work, not of computation)."""
    res, _ = mc
    model, dist = setup
    other = monte_carlo(model, dist, N, job.SEED, chunk_size=1, **job.OPTIONS)
    assert_same_tables(other.table, res.table)


@pytest.mark.slow
def test_one_lane_runs_without_vmap_and_agrees(mc, setup):
    """lanes=1 (the CPU default): one sample per call, no vmap; chunk-size independent
    bitwise, and equal to the 2-lane blocks to the solver tolerance (codes exactly)."""
    res, _ = mc
    model, dist = setup
    opts = dict(job.OPTIONS, lanes=1)
    one = monte_carlo(model, dist, N, job.SEED, chunk_size=1, **opts)
    assert_same_tables(monte_carlo(model, dist, N, job.SEED, chunk_size=3, **opts).table, one.table)
    assert_agree_to_solver_tolerance(one.table, res.table)


def test_resume_reads_back_and_recomputes_only_missing_chunks(mc, setup):
    res, store = mc
    model, dist = setup
    again = monte_carlo(model, dist, N, job.SEED, chunk_size=job.CHUNK, store=store, **job.OPTIONS)
    assert again.wall_time < 0.5 * res.wall_time
    (store / "chunk_000001.npz").unlink()
    redo = monte_carlo(model, dist, N, job.SEED, chunk_size=job.CHUNK, store=store, **job.OPTIONS)
    for k in res.table:
        np.testing.assert_array_equal(again.table[k], res.table[k])
        np.testing.assert_array_equal(redo.table[k], res.table[k])
    with pytest.raises(ValueError, match="other arguments"):
        monte_carlo(model, dist, N, job.SEED + 1, chunk_size=job.CHUNK, store=store, **job.OPTIONS)
    s = res.summary(limits={k: 0.0 for k in res.levels()})
    assert s["_failures"]["count"] == res.failures["count"] == 0  # F_c keeps the balls loaded
    row = s[res.levels()[0]]
    assert row["exceedance"]["n"] == N and row["exceedance"]["p"] == 1.0


def test_bad_arguments_refused(setup):
    model, dist = setup
    with pytest.raises(ValueError, match="20 kHz"):
        monte_carlo(model, dist, 2, 0, sample_rate=10_000.0)
    with pytest.raises(ValueError, match="n_samples"):
        monte_carlo(model, dist, 0, 0, **job.OPTIONS)
    with pytest.raises(ValueError, match="entries"):
        monte_carlo(model, dist + (None,), 2, 0, **job.OPTIONS)
    # Options that cannot combine are refused by name, never silently dropped (devices= used
    # to be ignored with workers= or client=).
    with pytest.raises(ValueError, match="devices = 2 cannot combine with workers = 2"):
        RunRecord(seed=0, n_samples=4, devices=2, workers=2)
    with pytest.raises(ValueError, match="devices = 2 cannot combine with client="):
        monte_carlo(model, dist, 2, 0, devices=2, client=object(), **job.OPTIONS)
    with pytest.raises(ValueError, match="workers= or client="):
        monte_carlo(model, dist, 2, 0, workers=2, client=object(), **job.OPTIONS)
    with pytest.raises(ValueError, match="seed"):
        bj.sample_key(-1, 0)


def test_settle_time_and_the_record_warnings(setup):
    """The settle time is the slowest free mode's decay to 1e-3: `ln(1000) / (zeta omega)`
    for modal damping without gyroscopic coupling (two uncoupled oscillators here). A record
    too short for the bands, or read before the start-up transient has died, is warned about
    (levels="record"); levels="steady" chooses the start itself and refuses another."""
    from types import SimpleNamespace

    from bearingjax._montecarlo.summary import settle_time, study_setup

    w = np.array([2 * np.pi * 300.0, 2 * np.pi * 800.0, 1e4, 2e4, 3e4])
    zeta = np.array([0.05, 0.01, 0.5, 0.5, 0.5])  # decay rates 94, 50, ... 1/s
    m = np.diag([2.0, 2.0, 2.0, 0.1, 0.1])
    toy = SimpleNamespace(
        stiffness=m @ np.diag(w**2), damping=m @ np.diag(2 * zeta * w), gyro=np.zeros((5, 5)),
        mass_inv=np.linalg.inv(m),
    )  # fmt: skip
    assert settle_time(toy) == pytest.approx(np.log(1e3) / (0.01 * w[1]), rel=1e-12)
    model, dist = setup
    settle = settle_time(model)
    assert 0.01 < settle < 1.0
    args = (20_000.0, None, "hann", None)
    with pytest.warns(UserWarning) as rec:
        _, spec = study_setup(model, None, dist, "time", "record", 0.01, 0.005, *args)
    text = " ".join(str(r.message) for r in rec)
    assert "holds 2.5 bins" in text and "the start-up transient" in text
    _, spec = study_setup(model, None, dist, "time", "record", None, None, *args)
    assert spec.duration == 0.1 and spec.transient == pytest.approx(settle)
    with pytest.raises(ValueError, match="levels='record' to choose the start"):
        study_setup(model, None, dist, "time", "steady", None, None, 20_000.0, None, "hann",
                    {"y0": "steady"})  # fmt: skip
    with pytest.raises(ValueError, match="levels = 'bins'"):
        monte_carlo(model, dist, 2, 0, levels="bins")


def _job(store, n, mode, out, env=None, wait=True):
    cmd = [sys.executable, str(ROOT / "tests" / "_mc_job.py"), str(store), str(n), mode, str(out)]
    e = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
    p = subprocess.Popen(cmd, cwd=ROOT, env=e, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    if wait:
        out_, _ = p.communicate(timeout=900)
        assert p.returncode == 0, out_.decode()[-3000:]
    return p


def assert_same_tables(a, b):
    assert set(a) == set(b)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.mark.slow
def test_sigkill_and_resume_is_bit_identical(tmp_path, setup):
    """A run killed after its first chunk file and restarted ends identical to an
    uninterrupted run (in this process). 16 samples in 8 chunks, so that the kill lands while
    chunks remain."""
    model, dist = setup
    n = 16
    ref = monte_carlo(model, dist, n, job.SEED, chunk_size=job.CHUNK, **job.OPTIONS)
    store = tmp_path / "store"
    p = _job(store, n, "plain", tmp_path / "a.npz", wait=False)
    t0 = time.time()
    while not (store / "chunk_000000.npz").exists():
        assert p.poll() is None, p.stdout.read().decode()[-3000:]
        assert time.time() - t0 < 900
        time.sleep(0.05)
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    assert not (tmp_path / "a.npz").exists()
    done = sorted(store.glob("chunk_*.npz"))
    assert 1 <= len(done) < n // job.CHUNK, done  # killed with chunks left
    _job(store, n, "plain", tmp_path / "b.npz")
    assert_same_tables(dict(np.load(tmp_path / "b.npz")), ref.table)


@pytest.mark.slow
def test_two_processes_match_in_process(tmp_path, mc):
    res, _ = mc
    _job(tmp_path / "s", N, "workers", tmp_path / "w.npz")
    assert_same_tables(dict(np.load(tmp_path / "w.npz")), res.table)


def test_worker_processes_are_pinned_and_share_the_cache(tmp_path):
    """What `monte_carlo(workers=...)` starts each spawned worker with: one CPU of the
    parent's (so XLA sizes its thread pools to one core), and the persistent compilation
    cache folder it is given (read by the workers, written by whichever compiles first)."""
    import concurrent.futures as cf
    import multiprocessing as mp

    cpus = sorted(os.sched_getaffinity(0))
    ctx = mp.get_context("spawn")
    with cf.ProcessPoolExecutor(
        2, mp_context=ctx, initializer=_start_worker, initargs=(str(tmp_path), True)
    ) as ex:
        got = [ex.submit(os.sched_getaffinity, 0).result() for _ in range(4)]
        caches = {ex.submit(active_cache).result() for _ in range(4)}
    assert caches == {str(tmp_path)}
    for a in got:
        assert a <= set(cpus) and len(a) == (1 if len(cpus) > 1 else len(cpus)), (a, cpus)
    with cf.ProcessPoolExecutor(1, mp_context=ctx, initializer=_start_worker,
                                initargs=(None, False)) as ex:  # fmt: skip
        assert ex.submit(os.sched_getaffinity, 0).result() == set(cpus)
    with pytest.raises(ValueError, match="pin_workers"):
        monte_carlo(None, None, 1, pin_workers=1)
    with pytest.raises(ValueError, match="worker_cache"):
        monte_carlo(None, None, 1, worker_cache=3)


@pytest.mark.slow
def test_two_devices_match_in_process(tmp_path):
    env = {"XLA_FLAGS": "--xla_force_host_platform_device_count=2", "JAX_PLATFORMS": "cpu"}
    _job("-", N, "devices", tmp_path / "d.npz", env=env)
    _job("-", N, "plain", tmp_path / "p.npz", env=env)
    d, p = dict(np.load(tmp_path / "d.npz")), dict(np.load(tmp_path / "p.npz"))
    # Each device runs the one-device program on its blocks: bitwise equal.
    assert_same_tables(d, p)
    # Through a shard_map over a 2-device mesh XLA compiles the partitioned program to other
    # fused arithmetic; the adaptive step sequence carries the last-bit differences to the
    # solver tolerance. Levels agree to 1e-6 of the largest level of their kind; codes exactly.
    assert_agree_to_solver_tolerance(dict(np.load(tmp_path / "d_shard_map.npz")), p)


def assert_agree_to_solver_tolerance(m, p):
    """Codes and indices equal; levels to 1e-3 relative or 1e-6 of the largest level of their
    kind (velocity, force, line, min): the radial levels of an axial-only excitation are
    round-off (1e-11 N) and differ at their own scale."""
    np.testing.assert_array_equal(m["result"], p["result"])
    np.testing.assert_array_equal(m["index"], p["index"])
    for k in p:
        if k in ("result", "index", "steps"):
            continue
        kind = k.split(".")[1].split("_")[0]
        scale = max(
            np.nanmax(np.abs(p[j]))
            for j in p
            if j.split(".")[1:2] and j.split(".")[1].split("_")[0] == kind
        )
        np.testing.assert_allclose(m[k], p[k], rtol=1e-3, atol=1e-6 * scale, err_msg=k)


@pytest.mark.slow
def test_dask_local_cluster_matches_in_process(tmp_path, mc, setup):
    distributed = pytest.importorskip("dask.distributed")
    res, _ = mc
    model, dist = setup
    with (
        distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1) as cl,
        distributed.Client(cl) as client,
    ):
        out = monte_carlo(
            model,
            dist,
            N,
            job.SEED,
            chunk_size=job.CHUNK,
            store=tmp_path / "s",
            client=client,
            **job.OPTIONS,
        )
    assert_same_tables(out.table, res.table)
    assert sorted(p.name for p in (tmp_path / "s").glob("chunk_*.npz")) == [
        "chunk_000000.npz",
        "chunk_000001.npz",
    ]


@pytest.mark.slow
def test_sensitivity_matches_central_differences(setup):
    """d mean(line level) / d(median) by the pathwise derivative through the vmapped
    simulation equals central differences with the same keys (common random numbers)."""
    from bearingjax._montecarlo.distributions import OrderLaw, WavinessDistribution
    from bearingjax._montecarlo.sensitivities import mean_level, sensitivity

    model, _ = setup
    d = WavinessDistribution(
        16, inner_radial=OrderLaw((16,), "rayleigh", 0.2e-6), oversize_std=0.05e-6
    )
    column = "b0.velocity_axial.band1"
    kw = dict(
        duration=0.005,
        transient=0.004,
        sample_rate=10_000.0,
        bands=[(50.0, 1000.0), (1000.0, 5000.0)],
    )
    value, grad, rows = sensitivity(model, (d, None), column, 2, 3, levels="record", **kw)
    names = [r[0] for r in rows]
    assert set(names) == {
        "b0.inner_radial.scale[l=16]",
        "b0.inner_radial.spread[l=16]",
        "b0.oversize_std",
    }
    g = float(grad[0].inner_radial.scale[0])
    spec = _spec(model, (d, None), kw)
    keys = jax.vmap(lambda i: sample_key(3, i))(jnp.arange(2, dtype=jnp.uint32))
    f = jax.jit(
        lambda s: mean_level(
            model,
            (
                WavinessDistribution(
                    16, inner_radial=OrderLaw((16,), "rayleigh", s), oversize_std=0.05e-6
                ),
                None,
            ),
            spec,
            column,
            keys,
        )
    )
    h = 1e-3 * 0.2e-6
    fd = (float(f(jnp.asarray(0.2e-6 + h))) - float(f(jnp.asarray(0.2e-6 - h)))) / (2 * h)
    assert g == pytest.approx(fd, rel=1e-3)
    # Forward value inside the gradient program vs a plain jit: measured 6e-9 relative apart.
    assert value == pytest.approx(float(f(jnp.asarray(0.2e-6))), rel=1e-7)
    assert names[0] == "b0.inner_radial.scale[l=16]"  # the tolerance that matters here


def _spec(model, dist, kw):
    from bearingjax._montecarlo.summary import SummarySpec, _bands, _lines

    names, edges = _bands(kw["bands"], kw["sample_rate"])
    return SummarySpec(
        kw["duration"],
        kw["transient"],
        kw["sample_rate"],
        names,
        edges,
        _lines(model, dist, kw["duration"], kw["sample_rate"]),
    )
