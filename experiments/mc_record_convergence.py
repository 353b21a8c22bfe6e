"""How far the time-solve Monte Carlo's band levels are from the steady state, per record setting.

Issue 20: with the old defaults (a 10 ms record after a 5 ms transient, started at rest) the
band levels were far off the steady state and nothing said so. This table compares, on the same
samples, each record setting against a reference: the time solve started on the spectral
engine's steady state, run `REF_TRANSIENT` s before a `REF_DURATION` s record at rtol 1e-8,
its record's own levels (`levels="record"`). Settings: `levels="record"` from rest (old
defaults, 20 ms after 30 ms, the new record default of 0.1 s after the settle time) or from the
engine's state; `levels="steady"` (the new default: the engine's start and its lines as the
record's control variate) with records of 10-50 ms and two tolerances.

Two spindles: a 15-ball angular-contact pair at 20000 rpm (inner-race waviness orders 2-20, ball
orders 2-11 with oversize, about 0.1 um) and the paper's spindle (`bj.presets.jang_jeong_2004()`,
16 balls, 10000 rpm; inner and outer race and balls, 20 orders each). 2 % modal damping. The
error of a setting is the worst relative error over the samples and the band levels at or above
1e-3 of their channel's strongest band (radial / axial rotor velocity and bearing force at each
bearing; ISO 15242 bands), and apart the worst over the weaker bands.

    python experiments/mc_record_convergence.py [--samples 3] [--cost 16] [--quick] [--no-table]

Prints the table (cost per sample, warm, the once-per-study spectral model taken off, against the
reference's) and a cost table (`--cost` samples: old defaults against the new, warm, in the same
process); writes ``experiments/out/mc_record_convergence.json`` atomically.
"""

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import bearingjax as bj
from bearingjax.io import write_json

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench import header, provenance  # noqa: E402

OUT = Path(__file__).resolve().parent / "out" / "mc_record_convergence.json"
REF_DURATION, REF_TRANSIENT = 0.4, 0.05


def pair():
    b = bj.BallBearing.from_mm(15, 11.112, 62.0, 0.52 * 11.112, 0.53 * 11.112, 0.12)
    rotor = bj.Rotor(mass=2.0, transverse_inertia=2e-2, polar_inertia=1e-3)
    sp = bj.Spindle.two_bearing(rotor, b, span=0.12, preload=500.0, speed_rpm=20000.0)
    d = bj.WavinessDistribution(
        15,
        inner_radial=bj.OrderLaw.power_law(tuple(range(2, 21)), 1.0, 0.1e-6),
        balls=bj.OrderLaw(tuple(range(2, 12)), "rayleigh", 0.05e-6),
        oversize_std=0.1e-6,
    )
    return bj.prepare(sp, damping=bj.modal_damping(sp, 0.02)), (d, d)


def paper():
    sp = bj.presets.jang_jeong_2004()
    d = bj.WavinessDistribution(
        16,
        inner_radial=bj.OrderLaw.power_law(tuple(range(2, 42, 2)), 1.0, 0.1e-6),
        outer_radial=bj.OrderLaw.power_law(tuple(range(3, 43, 2)), 1.0, 0.1e-6),
        balls=bj.OrderLaw.power_law(tuple(range(2, 22)), 1.0, 0.05e-6),
        oversize_std=0.1e-6,
    )
    return bj.prepare(sp, damping=bj.modal_damping(sp, 0.02)), (d, d)


def run(model, dist, n, levels, duration, transient, opts, setup=0.0):
    """`(result, first call s, warm s per sample)`; `setup`: the warm cost of the study's
    once-per-study work (the spectral model), taken off the per-sample cost."""
    kw = dict(
        duration=duration,
        transient=transient,
        sample_rate=25_000.0,
        progress=False,
        chunk_size=n,
        simulate_options=opts,
        levels=levels,
    )
    t0 = time.perf_counter()
    bj.monte_carlo(model, dist, n, seed=0, **kw)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    mc = bj.monte_carlo(model, dist, n, seed=0, **kw)
    engine = levels == "steady" or (opts or {}).get("y0") == "steady"
    warm = (time.perf_counter() - t0 - (setup if engine else 0.0)) / n
    return mc, first, warm


def band_error(mc, ref):
    """Worst relative error over samples and resolved bands (>= 1e-3 of the channel's
    strongest), and the worst over the weaker bands."""
    worst, weak = 0.0, 0.0
    chans = {k.rsplit(".", 1)[0] for k in ref.table if "_radial." in k or "_axial." in k}
    for ch in sorted(chans):
        if ".line." in ch:
            continue
        cols = [k for k in ref.table if k.rsplit(".", 1)[0] == ch]
        r = np.stack([ref.table[k] for k in cols], 1)  # (n, bands)
        x = np.stack([mc.table[k] for k in cols], 1)
        rel = np.abs(x - r) / r
        strong = r >= 1e-3 * r.max(1, keepdims=True)
        worst = max(worst, float(np.max(np.where(strong, rel, 0.0))))
        weak = max(weak, float(np.max(np.where(strong, 0.0, rel), initial=0.0)))
    return worst, weak


SETTINGS = [  # (label, levels, start, transient s, record s, rtol); None: the default
    ("record: old default, rest 5 ms + 10 ms", "record", None, 0.005, 0.01, 1e-7),
    ("record: rest 30 ms + 20 ms", "record", None, 0.03, 0.02, 1e-7),
    ("record: default, rest settle + 100 ms", "record", None, None, None, 1e-7),
    ("record: engine's start, 0 + 20 ms", "record", "steady", 0.0, 0.02, 1e-7),
    ("record: engine's start, 0 + 100 ms", "record", "steady", 0.0, 0.1, 1e-7),
    ("steady: 0 + 10 ms", "steady", None, 0.0, 0.01, 1e-7),
    ("steady: default, 0 + 20 ms", "steady", None, None, None, 1e-7),
    ("steady: 0 + 20 ms, rtol 1e-6", "steady", None, 0.0, 0.02, 1e-6),
    ("steady: 0 + 50 ms", "steady", None, 0.0, 0.05, 1e-7),
]


def main():
    warnings.simplefilter("ignore", UserWarning)  # the short records' warnings: the point here
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="the pair only, 3 settings")
    ap.add_argument("--cost", type=int, default=16, help="samples of the cost table (0: skip)")
    ap.add_argument("--no-table", action="store_true", help="only the cost table")
    args = ap.parse_args()
    prov = provenance()
    print(header("mc_record_convergence", prov), flush=True)
    cases = (
        {"15-ball pair, 20000 rpm": pair}
        if args.quick
        else {
            "15-ball pair, 20000 rpm": pair,
            "paper spindle, 10000 rpm": paper,
        }
    )
    settings = SETTINGS[::3] if args.quick else SETTINGS
    rows = []
    for name, make in {} if args.no_table else cases.items():
        model, dist = make()
        ref, _, t_ref = run(
            model,
            dist,
            args.samples,
            "record",
            REF_DURATION,
            REF_TRANSIENT,
            {"y0": "steady", "rtol": 1e-8},
        )
        bj.spectral_model(model)
        t0 = time.perf_counter()
        bj.spectral_model(model)
        setup = time.perf_counter() - t0
        print(f"\n{name}: reference {t_ref:.2f} s/sample; spectral model {setup:.2f} s", flush=True)
        print(f"{'setting':40s} {'worst %':>9s} {'weak %':>9s} {'s/sample':>9s} {'x ref':>6s}")
        for label, levels, y0, tr, dur, rtol in settings:
            opts = {"rtol": rtol} | ({"y0": y0} if y0 else {})
            mc, first, warm = run(model, dist, args.samples, levels, dur, tr, opts, setup)
            worst, weak = band_error(mc, ref)
            rows.append(
                dict(
                    case=name,
                    setting=label,
                    levels=levels,
                    transient=mc.spec.transient,
                    duration=mc.spec.duration,
                    rtol=rtol,
                    start=y0 or ("rest" if levels == "record" else "engine"),
                    worst_pct=100 * worst,
                    weak_pct=100 * weak,
                    s_per_sample=warm,
                    first_call_s=first,
                    ref_s_per_sample=t_ref,
                    fallbacks=int(np.sum(mc.table.get("fallback", 0))),
                )
            )
            print(
                f"{label:40s} {100 * worst:9.2f} {100 * weak:9.2f} {warm:9.3f} {warm / t_ref:6.2f}",
                flush=True,
            )
    costs = []
    if args.cost:
        print(f"\ncost per sample, warm, {args.cost} samples (the study's setup excluded)")
        print(f"{'case':28s} {'old default s':>14s} {'new default s':>14s} {'ratio':>6s}")
        for name, make in cases.items():
            model, dist = make()
            bj.spectral_model(model)  # compiles
            t0 = time.perf_counter()
            bj.spectral_model(model)
            setup = time.perf_counter() - t0
            _, _, old = run(model, dist, args.cost, "record", 0.01, 0.005, {})
            _, _, new = run(model, dist, args.cost, "steady", None, None, {}, setup)
            costs.append(dict(case=name, old_s=old, new_s=new, setup_s=setup))
            print(f"{name:28s} {old:14.3f} {new:14.3f} {new / old:6.2f}", flush=True)
    write_json(OUT, {"provenance": prov, "rows": rows, "costs": costs})


if __name__ == "__main__":
    main()
