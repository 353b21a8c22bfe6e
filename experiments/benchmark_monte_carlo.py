"""Monte Carlo cost: per-sample wall time in a vmapped chunk vs a single run, 1 vs 2 worker
processes, and memory per sample (peak RSS growth / chunk). Small sizes; run once.
Usage: python experiments/benchmark_monte_carlo.py [--samples 8] [--chunk 4]"""

import argparse
import resource
import time

import jax.numpy as jnp

import bearingjax as bj
from bearingjax._distributions import OrderLaw, WavinessDistribution


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=8)
    ap.add_argument("--chunk", type=int, default=4)
    ap.add_argument("--duration", type=float, default=0.005)
    args = ap.parse_args()
    sp = bj.presets.jang_jeong_2004()
    model = bj.prepare(sp, damping=bj.modal_damping(sp, 0.02))
    d = WavinessDistribution(
        16,
        inner_radial=OrderLaw(tuple(range(2, 41)), "rayleigh", 0.02e-6),
        balls=OrderLaw((2, 4), "uniform", 0.05e-6),
        oversize_std=0.05e-6,
    )
    kw = dict(duration=args.duration, transient=0.003, sample_rate=20_000.0, progress=False)
    rows = []
    # Single run (one sample, no vmap): compile, then a timed second call.
    w = (bj.sample_waviness(d, bj.sample_key(0, 0)), None)
    sim = dict(duration=kw["duration"], transient=kw["transient"], sample_rate=20_000.0)
    t = time.perf_counter()
    bj.simulate(model, w, **sim).q.block_until_ready()
    t_first = time.perf_counter() - t
    t = time.perf_counter()
    bj.simulate(model, w, **sim).q.block_until_ready()
    rows.append(("single run (no vmap)", t_first, time.perf_counter() - t))
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t = time.perf_counter()
    bj.monte_carlo(model, (d, None), args.chunk, 1, chunk_size=args.chunk, **kw)
    t_first = time.perf_counter() - t
    t = time.perf_counter()
    r = bj.monte_carlo(model, (d, None), args.samples, 2, chunk_size=args.chunk, **kw)
    per = (time.perf_counter() - t) / args.samples
    rss = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0) / 1024
    rows.append((f"vmapped chunk of {args.chunk}, per sample", t_first, per))
    t = time.perf_counter()
    bj.monte_carlo(model, (d, None), args.samples, 2, chunk_size=args.chunk, workers=2, **kw)
    t2 = time.perf_counter() - t
    rows.append(
        (f"2 processes, {args.samples} samples (incl. compile in each)", t2, t2 / args.samples)
    )
    print(f"{'what':55s} {'first call s':>12s} {'per sample s':>12s}")
    for name, a, b in rows:
        print(f"{name:55s} {a:12.2f} {b:12.3f}")
    print(
        f"peak RSS growth during the chunk compile + runs: {rss:.0f} MB "
        f"(~{rss / args.chunk:.0f} MB per sample of a chunk, compile included)"
    )
    print("failures:", r.failures["count"], "steps mean", float(jnp.mean(r.table["steps"])))


if __name__ == "__main__":
    main()
