"""The steady-state spectral engine against the time solve and the first-order path, in one run.

Cost per sample (vmapped lanes of 64 for the engine; the time solve one sample at a time, as the
Monte Carlo runs it on a CPU) and the accuracy of every ISO band level (radial and axial rotor
velocity and bearing force at each bearing) against the time solve on the same seeds, for three
waviness distributions on a 15-ball angular-contact pair at 20000 rpm with 2 % modal damping:
inner race (orders 2-20, power law), outer race radial + axial (orders 2-20), balls (orders 2-6)
with oversize; amplitudes about 0.1 um.

    python experiments/benchmark_spectral.py [--samples 3] [--duration 0.1] [--transient 0.1]
        [--accuracy 7]

The reference is the time solve started on the steady state (`simulate_options={"y0":
"steady"}`, no transient); the engine reproduces the record it analyses (window, mean removal)
from its lines. A third column is the time solve started from rest after `--transient` s, the
Monte Carlo's present way, against the same reference: the start-up transient it has not waited
out. Prints a cost table (with the ratio against the time solve in the same process) and an
accuracy table per distribution and band.

`--accuracy N` adds the issue's accuracy table: on the pair and on the paper's spindle (two
sizes and ball counts), for each of the three distributions at three amplitude scales (0.05,
0.15 and 0.5 um: `N` samples each), against the time solve started on the engine's steady
state and run 0.3 s before its record, at rtol 1e-9 (see SETTLE):
- lines: the worst relative error of the engine's lines above 1e-3 of their channel's strongest
  (a least-squares fit of the time record minus the engine's record, at the engine's line
  frequencies: exact line projection, not window bins), and as a bound on what is left, the
  RMS of the engine's lines under that level and of the difference record the fit does not
  explain (both relative to the channel's strongest line); lines within 1.5 bins of another
  (which the record cannot tell apart) are counted in `close` and not scored;
- band levels: the Monte Carlo's ISO band levels of rotor velocity and bearing forces, engine
  against time solve, on 0.1 s records and on 0.02 s records (the short records of a Monte
  Carlo: the engine reproduces their leakage and mean removal from its lines), the worst
  relative error over the bands at or above 1e-3 of their channel's strongest band and, apart,
  over the bands below (where third-order lines the engine lacks can dominate).
"""

import argparse

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from _bench import clock, header, provenance

import bearingjax as bj
from bearingjax._montecarlo.distributions import sample_key, sample_waviness
from bearingjax._spectral import _spectral


def pair():
    b = bj.BallBearing.from_mm(15, 11.112, 62.0, 0.52 * 11.112, 0.53 * 11.112, 0.12)
    rotor = bj.Rotor(mass=2.0, transverse_inertia=2e-2, polar_inertia=1e-3)
    sp = bj.Spindle.two_bearing(rotor, b, span=0.12, preload=500.0, speed_rpm=20000.0)
    return bj.prepare(sp, damping=bj.modal_damping(sp, 0.02))


def distributions(z=15):
    orders = tuple(range(2, 21))
    law = bj.OrderLaw.power_law(orders, 1.0, 0.1e-6)
    return {
        "inner power law": bj.WavinessDistribution(z, inner_radial=law),
        "outer radial+axial": bj.WavinessDistribution(
            z, outer_radial=law, outer_axial=bj.OrderLaw.power_law(orders, 1.0, 0.05e-6)
        ),
        "balls + oversize": bj.WavinessDistribution(
            z, balls=bj.OrderLaw((2, 3, 4, 5, 6), "rayleigh", 0.05e-6), oversize_std=0.1e-6
        ),
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=3, help="0: only the --accuracy table")
    ap.add_argument("--duration", type=float, default=0.1)
    ap.add_argument("--transient", type=float, default=0.1)
    ap.add_argument("--accuracy", type=int, default=0, help="samples per scale (0: skip)")
    args = ap.parse_args()
    print(header("benchmark_spectral", provenance()), flush=True)
    if args.samples == 0:  # the accuracy table alone
        return accuracy(args.accuracy)
    model = pair()
    kw = dict(
        duration=args.duration, transient=args.transient, sample_rate=20_000.0, progress=False
    )
    sm, t_sm, _ = clock(bj.spectral_model, model)
    rows = [("spectral_model (linearise + second derivatives, compile incl.) s", t_sm)]
    both = bj.WavinessDistribution(
        15,
        inner_radial=bj.OrderLaw.power_law(tuple(range(2, 21)), 1.0, 0.1e-6),
        balls=bj.OrderLaw(tuple(range(2, 12)), "rayleigh", 0.05e-6),
        oversize_std=0.1e-6,
    )

    def lanes(fn, n=64):
        keys = jax.vmap(lambda i: sample_key(0, i))(jnp.arange(n, dtype=jnp.uint32))
        f = jax.jit(jax.vmap(fn))
        _, t_first, _ = clock(f, keys)
        _, t, _ = clock(f, keys)
        return t_first, t / n

    def engine(key):
        w = sample_waviness(both, key)
        return _spectral(sm, (w, w), True, jnp.asarray(0.1)).q

    def first(key):
        w = sample_waviness(both, key)
        return bj.linear_response(sm.lin, (w, w)).q

    t1, per_spec = lanes(engine)
    w0 = sample_waviness(both, sample_key(0, 0))
    n_lines = int(bj.spectral_response(sm, (w0, w0)).frequencies.shape[0])
    rows.append(("engine: compile + first 64 samples s", t1))
    rows.append(
        (f"engine: ms per sample (64 lanes, {n_lines} lines, 2 x 30 orders)", 1e3 * per_spec)
    )
    t1, per_lin = lanes(first)
    rows.append(("first-order lines alone: us per sample (64 lanes)", 1e6 * per_lin))
    _, t_first, _ = clock(lambda: bj.simulate(model, (w0, w0), throw=False, **_sim(kw)))
    _, t_time, _ = clock(lambda: bj.simulate(model, (w0, w0), throw=False, **_sim(kw)))
    rows.append(
        (f"time solve: s per sample ({args.duration:g} s after {args.transient:g} s)", t_time)
    )
    rows.append(("speed-up of the engine over the time solve", t_time / per_spec))
    print(f"{'what':72s} {'value':>12s}")
    for name, v in rows:
        print(f"{name:72s} {v:12.4g}")

    print(f"\nband levels against the time solve, {args.samples} samples each (same seeds)")
    print(
        f"{'distribution':20s} {'band':30s} {'steady (median)':>15s} {'spectral err':>13s} "
        f"{'linear err':>11s} {'from rest err':>14s}"
    )
    worst = 0.0
    k0 = dict(kw, transient=0.0)
    steady = {"y0": "steady"}
    for name, dist in distributions().items():
        d = (dist, None)
        n = args.samples
        ref = bj.monte_carlo(model, d, n, 3, chunk_size=n, simulate_options=steady, **k0)
        spc = bj.monte_carlo(sm, d, n, 3, chunk_size=n, method="spectral", **k0)
        lin = bj.monte_carlo(model, d, n, 3, chunk_size=n, method="linear", **k0)
        rest = bj.monte_carlo(model, d, n, 3, chunk_size=n, **kw)
        codes = np.asarray(spc.table["result"])
        for c in sorted(ref.table):
            if ".velocity_" not in c and ".force_" not in c:
                continue
            t = np.asarray(ref.table[c])
            es = np.max(np.abs(np.asarray(spc.table[c]) / t - 1))
            el = np.max(np.abs(np.asarray(lin.table[c]) / t - 1))
            er = np.max(np.abs(np.asarray(rest.table[c]) / t - 1))
            worst = max(worst, es)
            print(f"{name:20s} {c:30s} {np.median(t):15.4e} {es:13.2e} {el:11.2e} {er:14.2e}")
        print(f"{name:20s} engine result codes {sorted(set(codes.tolist()))}")
    print(f"\nworst relative band error of the engine: {worst:.3e}")
    if args.accuracy:
        accuracy(args.accuracy)


CHANNELS = ("x", "z", "theta_x", "Fx[0]", "Fz[0]", "Fx[1]", "Fz[1]")
# The reference starts on the engine's steady state and runs SETTLE s before its record: the
# engine's own error in that state starts a free vibration of the lightly damped rotor modes
# (2 %: decay times up to 40 ms; the pair's rocking modes at 204/220 Hz sit in the low band),
# which must die before the record is the steady state (measured: 0.1 s leaves the radial low
# band 2-80x high, 0.3 s within 3 %). Tolerances tighter than simulate's defaults: at rtol 1e-7
# the axial low band (1e-7 of the strongest) is 85 % high (the solve's own floor).
SETTLE = 0.3
REFERENCE = {"y0": "steady", "rtol": 1e-9, "atol": 1e-11}


def line_errors(res, sim, level=1e-3):
    """Worst relative error of the engine's lines above `level` of their channel's strongest, and
    the RMS (over the channel's strongest line) of the engine's lines under it and of what the fit
    leaves of the difference record."""
    ts = np.asarray(sim.ts)
    nyq = 0.5 / (ts[1] - ts[0])
    mine = res.signals(ts)
    worst, below, left, unresolved = 0.0, 0.0, 0.0, 0
    for ch in CHANNELS:
        table = [ln for ln in res.line_table(ch, 1e-7) if ln.frequency < 0.95 * nyq]
        if not table:
            continue
        peak = abs(table[0].amplitude)
        freqs = np.asarray([ln.frequency for ln in table])
        d = np.asarray(sim.channels()[ch]) - np.asarray(mine[ch])
        cols = [np.ones_like(ts)]
        for f in freqs:
            cols += [np.cos(2 * np.pi * f * ts), np.sin(2 * np.pi * f * ts)]
        a = np.stack(cols, axis=1)
        coef = np.linalg.lstsq(a, d, rcond=None)[0]
        err = coef[1::2] - 1j * coef[2::2]
        amp = np.abs([ln.amplitude for ln in table])
        big = amp >= level * peak
        # Lines closer than 1.5 bins (1.5 / record) to another line the fit holds cannot be
        # told apart by the record: their errors are not measured (counted apart).
        gap = np.abs(freqs[:, None] - freqs[None, :]) + np.diag(np.full(len(freqs), np.inf))
        alone = np.min(gap, axis=1) > 1.5 / (ts[-1] - ts[0])
        unresolved += int(np.sum(big & ~alone))
        sel = big & alone
        if np.any(sel):
            worst = max(worst, float(np.max(np.abs(err[sel]) / amp[sel])))
        rest = res.remainder(ch, level)  # every line under the level, their RMS
        below = max(below, rest.rms / rest.reference)
        left = max(left, float(np.sqrt(np.mean((d - a @ coef) ** 2)) / peak))
    return worst, below, left, unresolved


def _paper():
    sp = bj.presets.jang_jeong_2004()
    return bj.prepare(sp, damping=bj.modal_damping(sp, 0.02))


def _scaled(dist, s):
    """`dist` with every amplitude scale (and the oversize's standard deviation) times `s`."""
    laws = ("inner_radial", "outer_radial", "inner_axial", "outer_axial", "balls")
    present = [n for n in laws if getattr(dist, n) is not None]
    return eqx.tree_at(
        lambda d: [getattr(d, n).scale for n in present] + [d.oversize_std],
        dist,
        [getattr(dist, n).scale * s for n in present] + [dist.oversize_std * s],
    )


def accuracy(n):
    print(f"\naccuracy against the time solve on the steady state, {n} samples per scale")
    print(
        f"{'spindle':7s} {'distribution':20s} {'um':>5s} {'residual':>9s} {'lines':>9s} "
        f"{'below':>9s} {'left':>9s} {'bands 0.1s':>10s} {'weak 0.1s':>10s} "
        f"{'bands 0.02s':>11s} {'weak 0.02s':>10s} {'codes':>8s} {'close':>5s}"
    )
    worst = dict(lines=0.0, bands=0.0)
    for sname, model in (("pair", pair()), ("paper", _paper())):
        z = model.spindle.bearings[0].n_balls
        sm = bj.spectral_model(model)
        for dname, dist in distributions(z).items():
            jax.clear_caches()  # each distribution compiles its own programs: free the last ones
            for um in (0.05, 0.15, 0.5):
                d = (_scaled(dist, um / 0.1), None)
                lines = [0.0, 0.0, 0.0, 0]
                resid = []
                for i in range(n):
                    w = sample_waviness(d, sample_key(11, i))  # the Monte Carlo's sample i
                    res = bj.spectral_response(sm, w, throw=False)
                    resid.append(float(res.residual))
                    if res.result != bj.RESULTS.successful:
                        continue
                    sim = bj.simulate(model, w, duration=0.1, transient=SETTLE,
                                      sample_rate=20_000.0, **REFERENCE)  # fmt: skip
                    e = line_errors(res, sim)
                    lines = [max(a, b) for a, b in zip(lines[:3], e[:3])] + [lines[3] + e[3]]
                cols = []
                for dur in (0.1, 0.02):
                    kw = dict(duration=dur, transient=SETTLE, sample_rate=20_000.0,
                              progress=False)  # fmt: skip
                    ref = bj.monte_carlo(model, d, n, 11, chunk_size=n,
                                         simulate_options=REFERENCE, **kw)  # fmt: skip
                    spc = bj.monte_carlo(sm, d, n, 11, chunk_size=n, method="spectral",
                                         fallback=False, **kw)  # fmt: skip
                    ok = np.asarray(spc.table["result"]) == 0
                    strong, weak = 0.0, 0.0
                    for base in {c.rsplit(".", 1)[0] for c in ref.table if "." in c}:
                        if ".velocity_" not in base and ".force_" not in base:
                            continue
                        bands = [c for c in ref.table if c.rsplit(".", 1)[0] == base]
                        t = np.stack([np.asarray(ref.table[c]) for c in bands])
                        e = np.stack([np.asarray(spc.table[c]) for c in bands])
                        rel = np.abs(e / t - 1)[:, ok]
                        top = np.max(t, axis=0)[ok]
                        is_strong = t[:, ok] >= 1e-3 * top
                        if rel.size:
                            strong = max(strong, float(np.max(np.where(is_strong, rel, 0))))
                            weak = max(weak, float(np.max(np.where(is_strong, 0, rel))))
                    cols += [strong, weak]
                codes = sorted(set(np.asarray(spc.table["result"]).tolist()))
                worst["lines"] = max(worst["lines"], lines[0])
                worst["bands"] = max(worst["bands"], cols[0], cols[2])
                print(
                    f"{sname:7s} {dname:20s} {um:5.2f} {max(resid):9.2e} {lines[0]:9.2e} "
                    f"{lines[1]:9.2e} {lines[2]:9.2e} {cols[0]:10.2e} {cols[1]:10.2e} "
                    f"{cols[2]:11.2e} {cols[3]:10.2e} {str(codes):>8s} {lines[3]:5d}",
                    flush=True,
                )
    print(
        f"\nworst line error above 1e-3: {worst['lines']:.3e}; worst band error (bands at or "
        f"above 1e-3 of their channel's strongest): {worst['bands']:.3e}"
    )


def _sim(kw):
    return {k: v for k, v in kw.items() if k in ("duration", "transient", "sample_rate")}


if __name__ == "__main__":
    main()
