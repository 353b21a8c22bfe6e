"""Monte Carlo cost of method="linear" (the first-order path) against the time solve: the paper's
spindle, 20 orders per race component and of the balls on both bearings plus oversize, at small
waviness. Rows: compile + first chunk, then microseconds per sample of a vmapped chunk over 1000
and 10000 samples; the time solve's per-sample cost on a few samples and the largest relative
difference of the two methods' columns on those samples (same seeds). Run once.
Writes ``experiments/out/benchmark_mc_linear.json`` (atomically).
Usage: python experiments/benchmark_mc_linear.py [--time-samples 4] [--chunk 1000]"""

import argparse
import sys
from pathlib import Path

import numpy as np

import bearingjax as bj
from bearingjax.internal import linear_model_for

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench import clock, finish, header, provenance  # noqa: E402

OUT = Path(__file__).resolve().parent / "out" / "benchmark_mc_linear.json"


def distribution(orders=tuple(range(2, 22)), rms=0.02e-6):
    law = bj.OrderLaw(orders, "rayleigh", rms)
    return bj.WavinessDistribution(
        16,
        inner_radial=law,
        outer_radial=law,
        inner_axial=law,
        outer_axial=law,
        balls=bj.OrderLaw(orders, "rayleigh", 0.5 * rms),
        oversize_std=0.02e-6,
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--time-samples", type=int, default=4)
    ap.add_argument("--chunk", type=int, default=1000)
    args = ap.parse_args()
    prov = provenance()
    print(header("benchmark_mc_linear", prov), flush=True)
    sp = bj.presets.jang_jeong_2004()
    model = bj.prepare(sp, damping=bj.modal_damping(sp, 0.02))
    d = (distribution(), distribution())
    kw = dict(duration=0.01, transient=0.01, sample_rate=20_000.0, progress=False)
    rows = []
    lin, t, _ = clock(linear_model_for, model)
    rows.append(("linearise + balls' contact linearisation (compile incl.)", t))
    _, t, _ = clock(
        lambda: bj.monte_carlo(lin, d, args.chunk, 0, chunk_size=args.chunk, method="linear", **kw)
    )
    rows.append((f"linear: compile + first chunk of {args.chunk}", t))
    per = {}
    for n in (1000, 10000):
        r, dt, _ = clock(
            lambda: bj.monte_carlo(lin, d, n, 1, chunk_size=args.chunk, method="linear", **kw)
        )
        per[n] = dt / n
        rows.append((f"linear: {n} samples, chunks of {args.chunk}: us per sample", 1e6 * dt / n))
    assert r.failures["count"] == 0, r.failures
    nt = args.time_samples
    _, t_first, _ = clock(lambda: bj.monte_carlo(model, d, nt, 2, chunk_size=nt, **kw))
    rt, t, _ = clock(lambda: bj.monte_carlo(model, d, nt, 2, chunk_size=nt, **kw))
    t_time = t / nt
    rows.append((f"time solve: compile + first chunk of {nt}", t_first))
    rows.append((f"time solve: {nt} samples vmapped, us per sample", 1e6 * t_time))
    rows.append(("speed-up of linear (10000 samples) over the time solve", t_time / per[10000]))
    rl = bj.monte_carlo(lin, d, nt, 2, chunk_size=args.chunk, method="linear", **kw)
    print(f"{'what':64s} {'value':>12s}")
    for name, v in rows:
        print(f"{name:64s} {v:12.4g}")
    print("\nlargest relative difference linear vs time on the same seeds, by column kind")
    kinds = {}
    for k in rt.table:
        if k in ("index", "result", "steps"):
            continue
        kind = k.split(".", 1)[1].split(".")[0] if ".line." not in k else "line"
        if k.endswith("min_contact_load"):
            kind = "min_contact_load (bound - record min, relative to the record min)"
        a, b = rl.table[k], rt.table[k]
        rel = np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))
        kinds.setdefault((kind, k.rsplit(".", 1)[-1] if "_" in kind else ""), []).append(rel)
    for (kind, band), v in sorted(kinds.items()):
        print(
            f"  {kind:30s} {band:10s} max {max(v):.2e}  median {np.median(v):.2e}  ({len(v)} cols)"
        )
    differences = [
        dict(kind=kind, band=band, max=float(max(v)), median=float(np.median(v)), columns=len(v))
        for (kind, band), v in sorted(kinds.items())
    ]
    result = dict(
        arguments=vars(args),
        rows=[dict(what=name, value=v) for name, v in rows],
        linear_vs_time=differences,
        provenance=finish(prov),
    )
    bj.io.write_json(OUT, result)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
