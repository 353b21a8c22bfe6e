"""The steady-state spectral engine against the time solve and the first-order path, in one run.

Cost per sample (vmapped lanes of 64 for the engine; the time solve one sample at a time, as the
Monte Carlo runs it on a CPU) and the accuracy of every ISO band level (radial and axial rotor
velocity and bearing force at each bearing) against the time solve on the same seeds, for three
waviness distributions on a 15-ball angular-contact pair at 20000 rpm with 2 % modal damping:
inner race (orders 2-20, power law), outer race radial + axial (orders 2-20), balls (orders 2-6)
with oversize; amplitudes about 0.1 um.

    python experiments/benchmark_spectral.py [--samples 3] [--duration 0.1] [--transient 0.1]

The reference is the time solve started on the steady state (`simulate_options={"y0":
"steady"}`, no transient); the engine reproduces the record it analyses (window, mean removal)
from its lines. A third column is the time solve started from rest after `--transient` s, the
Monte Carlo's present way, against the same reference: the start-up transient it has not waited
out. Prints a cost table (with the ratio against the time solve in the same process) and an
accuracy table per distribution and band.
"""

import argparse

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


def distributions():
    orders = tuple(range(2, 21))
    law = bj.OrderLaw.power_law(orders, 1.0, 0.1e-6)
    z = 15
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
    ap.add_argument("--samples", type=int, default=3)
    ap.add_argument("--duration", type=float, default=0.1)
    ap.add_argument("--transient", type=float, default=0.1)
    args = ap.parse_args()
    print(header("benchmark_spectral", provenance()), flush=True)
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


def _sim(kw):
    return {k: v for k, v in kw.items() if k in ("duration", "transient", "sample_rate")}


if __name__ == "__main__":
    main()
