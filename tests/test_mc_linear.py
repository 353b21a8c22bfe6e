"""Monte Carlo by the first-order path (``monte_carlo(..., method="linear")``,
bearingjax._montecarlo.linear): the same columns as the time solve, agreement with it on the
same seeds at small waviness, exact linearity in the amplitudes, pathwise gradients against central
differences with common random numbers, the window treatment of band levels, and the refusal
of a linearisation that depends on the cage angle.

Sizes: the paper's spindle with 2 % modal damping, inner-race l = 15, 16, 17 Rayleigh 0.1 um
(the lines Z (f - f_c) axial and Z (f - f_c) -+ f radial, 1245-1578 Hz, in the upper band); one
time-solve run of 3 samples (10 ms after a 20 ms transient) shared by the tests, one compiled
linear chunk reused by every linear run (same structure, same chunk size).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import bearingjax as bj
import bearingjax.internal as bji
from bearingjax._montecarlo.distributions import OrderLaw, WavinessDistribution
from bearingjax._montecarlo.linear import LinearMCModel, band_weights, linear_model_for
from bearingjax._montecarlo.runner import RunRecord, run_chunk
from bearingjax._montecarlo.summary import summary_spec
from bearingjax._results import RESULTS, SolverError

N, SEED = 3, 1
ORDERS = (15, 16, 17)
AMP = 0.1e-6
KW = dict(
    chunk_size=N,
    lanes=N,
    duration=0.01,
    transient=0.02,
    sample_rate=10_000.0,
    bands=[(50.0, 1000.0), (1000.0, 5000.0)],
    progress=False,
    levels="record",  # the record's levels: what the window treatment reproduces
)


def dist(scale=AMP):
    law = OrderLaw(ORDERS, "rayleigh", jnp.asarray(scale, float) * jnp.ones(len(ORDERS)))
    return (WavinessDistribution(16, inner_radial=law), None)


@pytest.fixture(scope="module")
def model(paper_spindle):
    return bj.prepare(paper_spindle, damping=bj.modal_damping(paper_spindle, 0.02))


@pytest.fixture(scope="module")
def time_run(model):
    return bj.monte_carlo(model, dist(), N, SEED, **KW)


@pytest.fixture(scope="module")
def linear_model(model):
    return linear_model_for(model)


def linear_run(linear_model, scale=AMP, seed=SEED):
    return bj.monte_carlo(linear_model, dist(scale), N, seed, method="linear", **KW)


# A time-solve Monte Carlo run (55 s): slow. The linear path against the time solve is also in
# the default suite (tests/test_linear.py).
@pytest.mark.slow
def test_same_columns_and_agreement_with_time_solve(time_run, linear_model):
    """Same seeds, same columns. Measured (this file's sizes): lines within 2.4e-3 relative,
    upper-band levels within 4e-4 (the 20 ms transient has decayed there and the window
    treatment reproduces the record's leakage); the lower band of the time solve holds the
    start-up transient of the rocking modes (626, 714 Hz: time constant 1 / (zeta omega) = 12 ms)
    and is larger, 2-50x."""
    lin = linear_run(linear_model)
    t, tab = time_run.table, lin.table
    assert set(tab) == set(t)
    assert np.all(lin.success) and np.all(time_run.success)
    assert np.all(tab["steps"] == 0)
    lines = [k for k in t if ".line." in k]
    assert len(lines) == 3
    for k in lines:
        # Measured at most 2.4e-3 (a line 9x weaker than its neighbour 3.3 bins away, whose
        # leakage the time solve's windowed projection reads; 3e-4 for the others).
        np.testing.assert_allclose(tab[k], t[k], rtol=1e-2, err_msg=k)
    for k in t:
        if k.endswith("band1"):
            np.testing.assert_allclose(tab[k], t[k], rtol=2e-3, err_msg=k)  # measured <= 4e-4
        if k.endswith("band0") and "velocity" in k:
            assert np.all(t[k] > tab[k]), k  # the transient adds to the time solve's
    # Contact load: a first-order lower bound of the record minimum, close to it (measured
    # (time - bound) / (Q0 - bound) about 0.07).
    q0 = np.asarray(linear_model.balls.contact).min(axis=1)
    for k in range(2):
        c = f"b{k}.min_contact_load"
        assert np.all(tab[c] <= t[c]), (tab[c], t[c])
        swing = q0[k] - tab[c]
        assert np.all(swing > 0)
        assert np.all(t[c] - tab[c] < 0.25 * swing), (t[c], tab[c], swing)
    print(
        "max relative difference, lines:",
        max(np.max(np.abs(tab[k] / t[k] - 1)) for k in lines),
        "band1:",
        max(np.max(np.abs(tab[k] / t[k] - 1)) for k in t if k.endswith("band1")),
    )


def test_linear_in_the_amplitude(linear_model):
    """Double every tolerance: every level doubles, and the contact-load swing too (1e-9)."""
    a, b = linear_run(linear_model).table, linear_run(linear_model, 2 * AMP).table
    q0 = np.asarray(linear_model.balls.contact).min(axis=1)
    for k in a:
        if k in ("index", "result", "steps"):
            np.testing.assert_array_equal(a[k], b[k])
        elif k.endswith("min_contact_load"):
            i = int(k[1])
            np.testing.assert_allclose(q0[i] - b[k], 2 * (q0[i] - a[k]), rtol=1e-9, err_msg=k)
        else:
            np.testing.assert_allclose(b[k], 2 * a[k], rtol=1e-9, err_msg=k)


def test_gradient_matches_central_differences(model, linear_model):
    """d mean(upper-band radial velocity) / d(Rayleigh RMS) by the pathwise derivative through
    the vmapped first-order summaries, against central differences at the same keys."""
    column = "b0.velocity_radial.band1"
    kw = {k: v for k, v in KW.items() if k not in ("chunk_size", "lanes", "progress")}
    value, grad, rows = bj.sensitivity(linear_model, dist(), column, N, SEED, method="linear", **kw)
    g = np.asarray(grad[0].inner_radial.scale)
    assert {r[0] for r in rows} >= {f"b0.inner_radial.scale[l={o}]" for o in ORDERS}
    assert value == pytest.approx(np.mean(linear_run(linear_model).table[column]), rel=1e-10)
    h = 1e-4 * AMP
    for i in range(len(ORDERS)):
        plus = np.full(len(ORDERS), AMP)
        minus = plus.copy()
        plus[i] += h
        minus[i] -= h
        fp = np.mean(linear_run(linear_model, plus).table[column])
        fm = np.mean(linear_run(linear_model, minus).table[column])
        fd = (fp - fm) / (2 * h)
        assert g[i] == pytest.approx(fd, rel=1e-5), (ORDERS[i], g[i], fd)
    assert np.all(g > 0)


@pytest.mark.parametrize("f0", [300.0, 980.0, 1000.0, 1030.0, 1500.0, 3210.0])
def test_window_weights_reproduce_band_rms_of_a_line(model, f0):
    """A steady line's band levels by the window treatment equal band_rms of its sampled record
    within what is neglected: the record's mean of the line, which band_rms removes before the
    window (up to ``A / (pi b)`` at ``b`` bins, read in bins 0-1: here at most 0.3 % of the line's
    RMS) and the cross term with its negative-frequency image; its whole mean square A^2/2 is
    counted once over the bands, on an edge too."""
    spec = summary_spec(
        model, dist(), KW["duration"], KW["transient"], KW["sample_rate"], KW["bands"], "hann", {}
    )
    n = int(round(spec.duration * spec.sample_rate))
    ts = np.arange(n) / spec.sample_rate
    amp = 2.0
    x = amp * np.cos(2 * np.pi * f0 * ts + 0.3)
    ref = np.asarray(bj.band_rms(x, np.asarray(spec.band_edges), 1 / spec.sample_rate))
    w = np.asarray(band_weights(jnp.asarray([f0]), spec))[0]
    b = f0 * spec.duration
    tol = max(1e-3, 0.5 / (np.pi * b))
    np.testing.assert_allclose(amp * np.sqrt(w / 2), ref, atol=tol * amp / np.sqrt(2))
    assert w.sum() == pytest.approx(1.0, abs=2e-3)
    ideal = np.asarray(band_weights(jnp.asarray([f0, 0.0]), spec, "none"))
    expect = [(lo <= f0 < hi) * 1.0 for lo, hi in spec.band_edges]
    np.testing.assert_array_equal(ideal[0], expect)
    np.testing.assert_array_equal(ideal[1], 0.0)  # a static line is the mean: in no band


def test_refuses_cage_angle_dependent_linearisation(model, linear_model):
    """A radial static displacement loads the balls unequally: monte_carlo refuses with the
    reason, and a chunk run on such a linearisation returns the code with NaN summaries."""
    bad = bj.linearise(model, q0=jnp.asarray([5e-6, 0.0, 0.0, 0.0, 0.0]), throw=False)
    assert bad.result == RESULTS.linearisation_not_time_invariant
    with pytest.raises(SolverError, match="cage angle"):
        bj.monte_carlo(bad, dist(), N, SEED, method="linear", **KW)
    with pytest.raises(ValueError, match="method"):
        bj.monte_carlo(bad, dist(), N, SEED, **KW)
    with pytest.raises(ValueError, match="method"):
        bj.monte_carlo(model, dist(), N, SEED, method="lines", **KW)
    spec = summary_spec(
        model, dist(), KW["duration"], KW["transient"], KW["sample_rate"], KW["bands"], "hann", {}
    )
    record = RunRecord(seed=SEED, n_samples=N, chunk_size=N, lanes=8, method="linear")
    out = run_chunk(LinearMCModel(bad, linear_model.balls), dist(), spec, record, 0)
    assert np.all(out["result"] == int(RESULTS.linearisation_not_time_invariant._value))
    for k, v in out.items():
        if k not in ("index", "result", "steps"):
            assert np.all(np.isnan(v)), k


@pytest.mark.slow
def test_ball_contact_lines_are_first_derivative_of_ball_loads(model, linear_model):
    """The per-ball contact-load lines behind the bound equal the derivative of the ball
    equations' contact loads (public ball_inputs / solve_balls, the waviness's own
    perturbation) along the first-order motion, at random instants, every ball and contact."""
    import equinox as eqx
    import jax

    from bearingjax._linear import _cis
    from bearingjax._montecarlo.linear import _ball_terms

    lm, bl = linear_model.lin, linear_model.balls
    rng = np.random.default_rng(3)
    z = 16

    def race(orders):
        return bj.RaceWaviness(
            orders, rng.uniform(0.5, 1, len(orders)) * AMP, rng.uniform(0, 6, len(orders))
        )

    w = bj.Waviness(
        z,
        inner_radial=race((3, 15, 16, 17)),
        outer_radial=race((2, 16)),
        inner_axial=race((16, 5)),
        outer_axial=race((16,)),
        balls=bj.BallWaviness((2, 3), rng.uniform(0.5, 1, (z, 2)) * AMP, rng.uniform(0, 6, (z, 2))),
        oversize=rng.normal(0, AMP, z),
    )
    ws = (w, None)
    res = bj.linear_response(lm, ws)
    f, a = _ball_terms(lm, bl, res, 0, w)
    sp = model.spindle
    b, bm = sp.bearings[0], model.bearings[0]
    wi, wo = sp.race_speeds

    @eqx.filter_jit
    def first_order(t):
        def forces(e):
            q = lm.q0 + e * jnp.real(_cis(2 * jnp.pi * res.frequencies * t) @ res.q)
            psi = bm.cage_speed * t + 2 * jnp.pi * jnp.arange(z, dtype=float) / z
            we = eqx.tree_at(
                lambda x: (
                    x.inner_radial.amplitudes,
                    x.outer_radial.amplitudes,
                    x.inner_axial.amplitudes,
                    x.outer_axial.amplitudes,
                    x.balls.amplitudes,
                    x.oversize,
                ),
                w,
                (
                    e * w.inner_radial.amplitudes,
                    e * w.outer_radial.amplitudes,
                    e * w.inner_axial.amplitudes,
                    e * w.outer_axial.amplitudes,
                    e * w.balls.amplitudes,
                    e * w.oversize,
                ),
            )
            p = we.perturbation(psi, wi * t, wo * t, bm.spin_speed * t)
            p = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (z,)), p)
            inp = bji.ball_inputs(
                b,
                q,
                jnp.cos(psi),
                jnp.sin(psi),
                sp.positions[0],
                jnp.asarray(sp.contact_signs[0], float),
                bm.offset,
                perturbation=p,
                rotating=sp.rotating,
            )
            st = bji.solve_balls(inp, bm.ctx)
            return jnp.stack([st.inner_force, st.outer_force])

        return jax.jvp(forces, (jnp.zeros(()),), (jnp.ones(()),))[1]

    for t in rng.uniform(0.0, 0.05, 3):
        got = np.asarray(first_order(jnp.asarray(t)))  # (2, Z)
        pred = np.real(
            np.einsum("t,tcj->cj", np.exp(2j * np.pi * np.asarray(f) * t), np.asarray(a))
        )
        np.testing.assert_allclose(pred, got, atol=1e-8 * np.max(np.abs(got)))


# Slow (100 studies): default suite under 5 min.
@pytest.mark.slow
def test_statistics_cover_the_closed_form_on_simulated_lines(linear_model):
    """Inner race l = Z with a Rayleigh amplitude (RMS r): in the linear path the axial line
    Z (f - f_c) is c A, so its amplitude is Rayleigh with RMS c r (c measured from the samples,
    whose ratio must be one number). Over 100 studies of 100 simulated samples the P50/P90
    intervals and the exceedance interval of the closed-form P80 cover the closed-form values
    at the stated 95 % (>= 0.88 reads 95 % within 3 sigma for 100 studies)."""
    from scipy import stats

    from bearingjax._montecarlo.distributions import sample_key, sample_waviness
    from bearingjax._montecarlo.statistics import exceedance, percentiles

    r = 0.05e-6
    d = (WavinessDistribution(16, inner_axial=OrderLaw((16,), "rayleigh", r)), None)
    n, reps = 100, 100
    kw = dict(KW, chunk_size=2000, lanes=2000)
    res = bj.monte_carlo(linear_model, d, n * reps, 7, method="linear", **kw)
    col = [k for k in res.levels() if k.startswith("b0.line.") and ".axial." in k]
    assert len(col) == 1, res.levels()
    x = res.table[col[0]]
    a = jax.vmap(lambda i: sample_waviness(d, sample_key(7, i))[0].inner_axial.amplitudes[0])(
        jnp.arange(n * reps, dtype=jnp.uint32)
    )
    ratio = x / np.asarray(a)
    c = float(np.median(ratio))
    np.testing.assert_allclose(ratio, c, rtol=1e-9)
    rv = stats.rayleigh(scale=c * r / np.sqrt(2))
    limit = rv.ppf(0.8)
    hits = {50: 0, 90: 0, "p": 0}
    for s in np.split(x, reps):
        pc = percentiles(s, (50, 90))
        for q in (50, 90):
            hits[q] += pc[q][1] <= rv.ppf(q / 100) <= pc[q][2]
        e = exceedance(s, limit)
        hits["p"] += e["low"] <= 0.2 <= e["high"]
    for k, h in hits.items():
        assert h / reps >= 0.88, (k, h / reps)


def test_store_of_the_previous_layout_resumes(linear_model, tmp_path):
    """A store written before the package moved into wings (commit 640fd55, store version 2;
    ``tests/data/mc_store_v2``: a 6-sample linear run killed after its first chunk) resumes:
    the finished chunk is read back, the other computed, and the table equals, bit for bit,
    the one the old code gave for the whole run. A store of another version is refused with a
    message naming the version."""
    import json
    import shutil
    from pathlib import Path

    from bearingjax._montecarlo.store import fingerprint

    data = Path(__file__).parent / "data"
    store = tmp_path / "store"
    shutil.copytree(data / "mc_store_v2", store)
    man = json.loads((store / "manifest.json").read_text())
    # The manifest pins the model's fingerprint (its array bytes) on the machine that wrote it.
    # A CPU whose floating point gives other last bits (another vector width: measured on an
    # AMD EPYC, line frequencies 4 ulp apart) computes another model: the store refuses to
    # mix it in, naming what differs; the layout is then tested on this machine's own
    # arguments, the values to round-off instead of bit for bit.
    exact = fingerprint(linear_model) == man["arguments"]["model"]
    if not exact:
        with pytest.raises(ValueError, match="differing: .*'model'"):
            bj.monte_carlo(linear_model, dist(), 2 * N, SEED, method="linear", store=store, **KW)
        bj.monte_carlo(linear_model, dist(), 2 * N, SEED, method="linear",
                       store=tmp_path / "here", **KW)  # fmt: skip
        here_args = json.loads((tmp_path / "here" / "manifest.json").read_text())["arguments"]
        man["arguments"] = {**man["arguments"], "model": here_args["model"],
                            "spec": here_args["spec"]}  # fmt: skip
        (store / "manifest.json").write_text(json.dumps(man))
    res = bj.monte_carlo(linear_model, dist(), 2 * N, SEED, method="linear", store=store, **KW)
    with np.load(data / "mc_store_v2_full_table.npz") as old:
        assert set(old.files) == set(res.table)
        for k in old.files:
            if exact or not np.issubdtype(old[k].dtype, np.floating):
                np.testing.assert_array_equal(res.table[k], old[k], err_msg=k)
            else:
                np.testing.assert_allclose(res.table[k], old[k], rtol=1e-9, err_msg=k)
    assert json.loads((store / "manifest.json").read_text())["completed_chunks"] == [0, 1]
    man = json.loads((store / "manifest.json").read_text())
    man["store_version"] = 1
    (store / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(ValueError, match="store version 1"):
        bj.monte_carlo(linear_model, dist(), 2 * N, SEED, method="linear", store=store, **KW)


def test_table_as_dataframe_and_parquet(linear_model, tmp_path):
    """``to_pandas``: one row per sample, the table's columns and dtypes, the result code's
    name, attrs (seed, chunk size, spec); ``to_parquet``: the same values, read back exactly by
    pyarrow in a process without bearingjax, metadata in the key-value metadata; polars and
    DuckDB read it where installed."""
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    import json
    import subprocess
    import sys

    res = linear_run(linear_model)
    df = res.to_pandas()
    assert list(df.columns) == list(res.table) and len(df) == N
    assert df["index"].tolist() == list(range(N)) and df["index"].dtype == np.int64
    assert df["result"].tolist() == ["successful"] * N
    assert pd.api.types.is_string_dtype(df["result"])
    assert df["steps"].dtype == res.table["steps"].dtype
    for k in res.levels():
        assert df[k].dtype == np.float64, k
        np.testing.assert_array_equal(df[k].to_numpy(), res.table[k])
    assert df.attrs["seed"] == SEED and df.attrs["chunk_size"] == N
    assert df.attrs["spec"]["band_edges"] == [[50.0, 1000.0], [1000.0, 5000.0]]

    path = res.to_parquet(tmp_path / "table.parquet")
    assert path == tmp_path / "table.parquet" and sorted(p.name for p in tmp_path.iterdir()) == [
        "table.parquet"
    ]  # no temporary file left
    read = (
        "import json, sys\n"
        "import pyarrow.parquet as pq\n"
        f"t = pq.read_table({str(path)!r})\n"
        "meta = {k.decode(): v.decode() for k, v in t.schema.metadata.items()}\n"
        "print(json.dumps({'columns': t.to_pydict(), 'types': [str(x) for x in t.schema.types],\n"
        "                  'meta': meta, 'bj': 'bearingjax' in sys.modules}))\n"
    )
    r = subprocess.run([sys.executable, "-c", read], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    back = json.loads(r.stdout)
    assert back["bj"] is False
    assert list(back["columns"]) == list(res.table)
    assert back["columns"]["result"] == ["successful"] * N
    assert back["types"][list(res.table).index("result")] == "string"
    for k, v in res.table.items():
        if k != "result":
            np.testing.assert_array_equal(np.asarray(back["columns"][k], dtype=v.dtype), v)
    meta = back["meta"]
    assert int(meta["bearingjax.seed"]) == SEED and int(meta["bearingjax.chunk_size"]) == N
    assert json.loads(meta["bearingjax.spec"]) == df.attrs["spec"]
    assert meta["bearingjax.version"] == bj.__version__
    for name, read_with in (
        ("polars", lambda m: m.read_parquet(path)["b0.velocity_radial.band1"].to_numpy()),
        ("duckdb", lambda m: m.sql(f"select * from '{path}'").df()["b0.velocity_radial.band1"]),
    ):
        try:
            mod = __import__(name)
        except ImportError:
            continue
        np.testing.assert_array_equal(
            np.asarray(read_with(mod)), res.table["b0.velocity_radial.band1"]
        )
