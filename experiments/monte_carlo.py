"""Monte Carlo of random waviness on the paper's spindle: ISO 15242 band levels of the rotor
velocity at each bearing, their percentiles with intervals, exceedance of a limit, exceedance
versus tolerance, and which order's tolerance to tighten (pathwise sensitivities).

Writes experiments/out/monte_carlo/{table.npz, summary.json, sensitivity.json, *.png}.
Usage: python experiments/monte_carlo.py [--samples 32] [--chunk 8] [--workers N]
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import bearingjax as bj  # noqa: E402
from bearingjax.io import save_figure, write_json  # noqa: E402

OUT = Path(__file__).parent / "out" / "monte_carlo"


def distribution():
    """A grinding-like tolerance: inner and outer race radial waviness with a l^-1 power-law
    spectrum over orders 2-40 (0.05 um RMS each), axial waviness at l = Z, ball waviness of
    even orders 2-8 (uniform up to 0.05 um) and 0.1 um ball oversize scatter."""
    z = 16
    return bj.WavinessDistribution(
        z,
        inner_radial=bj.OrderLaw.power_law(range(2, 41), 1.0, 0.05e-6),
        outer_radial=bj.OrderLaw.power_law(range(2, 41), 1.0, 0.05e-6),
        inner_axial=bj.OrderLaw((z,), "rayleigh", 0.05e-6),
        balls=bj.OrderLaw((2, 4, 6, 8), "uniform", 0.05e-6),
        oversize_std=0.1e-6,
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=32)
    ap.add_argument("--chunk", type=int, default=8)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--duration", type=float, default=0.02)
    ap.add_argument("--transient", type=float, default=0.01)
    ap.add_argument("--sensitivity-samples", type=int, default=2)
    args = ap.parse_args()
    sp = bj.presets.jang_jeong_2004()
    model = bj.prepare(sp, damping=bj.modal_damping(sp, 0.02))
    d = distribution()
    dist = (d, d)
    kw = dict(duration=args.duration, transient=args.transient, sample_rate=20_000.0)
    res = bj.monte_carlo(
        model,
        dist,
        args.samples,
        0,
        chunk_size=args.chunk,
        store=OUT / "store",
        workers=args.workers,
        **kw,
    )
    col = "b0.velocity_radial.high"
    ok = res.success
    x = res.table[col][ok] * 1e6  # um/s
    limit = float(np.percentile(x, 75)) if x.size else 1.0
    np.savez(OUT / "table.npz", **res.table)
    write_json(
        OUT / "summary.json",
        {
            "wall_time_s": res.wall_time,
            "n": res.n_samples,
            "summary": res.summary({col: limit * 1e-6}),
        },
    )
    # Histogram and CDF with the limit.
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.2))
    a1.hist(x, bins=max(5, x.size // 4))
    a1.axvline(limit, color="r", label="limit")
    a1.set_xlabel(f"{col} (um/s)")
    a1.legend()
    xs = np.sort(x)
    a2.step(xs, np.arange(1, xs.size + 1) / xs.size, where="post")
    a2.axvline(limit, color="r")
    a2.set_xlabel(f"{col} (um/s)")
    a2.set_ylabel("CDF")
    save_figure(fig, OUT / "levels.png", dpi=120)
    # Exceedance versus tolerance: in the linear range a level scales with a common factor s
    # of every tolerance, so P(level(s) > limit) = P(level > limit / s) from the same samples.
    s = np.linspace(0.5, 2.0, 16)
    ex = [bj.exceedance(x, limit / si) for si in s]
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.plot(s, [e["p"] for e in ex], "o-")
    ax.fill_between(s, [e["low"] for e in ex], [e["high"] for e in ex], alpha=0.3)
    ax.set_xlabel("tolerance factor (linear range)")
    ax.set_ylabel("P(level > limit)")
    save_figure(fig, OUT / "exceedance_vs_tolerance.png", dpi=120)
    # Sensitivities (a few samples: the gradient costs several forward runs).
    if args.sensitivity_samples:
        value, _, rows = bj.sensitivity(model, dist, col, args.sensitivity_samples, 0, **kw)
        write_json(OUT / "sensitivity.json", {"column": col, "value": value, "rows": rows})
        ax = bj.plot_sensitivity(rows)
        ax.set_title(f"d mean({col}) / d log(tolerance)")
        save_figure(ax.figure, OUT / "sensitivity.png", dpi=120, bbox_inches="tight")
        print("tolerances to tighten first:")
        for r in rows[:8]:
            print(f"  {r[0]:40s} {r[2]:+.3e}")
    print(res.summary({col: limit * 1e-6})[col])


if __name__ == "__main__":
    main()
