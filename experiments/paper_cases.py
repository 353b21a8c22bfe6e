"""The paper's two-bearing cases (Section 3.3, Figs 5-11): spectra with labelled peaks.

Case 1: left bearing ball waviness order 2, right bearing inner race order 16.
Case 2: left bearing inner race order 15, right bearing outer race order 16.
1 um amplitude, 10000 rpm, 10 kN preload, face-to-face pair (see README).

Writes ``experiments/out/case{1,2}_*.png`` (radial force, axial force, moment of each bearing,
rotor displacements) and ``experiments/out/case{N}_peaks.json``, prints the strongest peaks
with labels and checks the paper's statements about each figure.

    python experiments/paper_cases.py [--case 1|2|both] [--duration 0.2] [--ball-phases random]
"""

import argparse
import sys
import time
from pathlib import Path

import jax
import numpy as np

import bearingjax as bj

CHANNELS = [
    ("Fr[0]", "radial force, left", "N"),
    ("Fz[0]", "axial force, left", "N"),
    ("M[0]", "moment, left", "N m"),
    ("Fr[1]", "radial force, right", "N"),
    ("Fz[1]", "axial force, right", "N"),
    ("M[1]", "moment, right", "N m"),
    ("x", "rotor radial displacement x", "m"),
    ("z", "rotor axial displacement z", "m"),
    ("theta_x", "rotor angular displacement theta_x", "rad"),
]


def signals(res):
    ch = res.channels()
    return {
        "Fr[0]": ch["Fx[0]"],
        "Fz[0]": ch["Fz[0]"],
        "M[0]": ch["Mx[0]"],
        "Fr[1]": ch["Fx[1]"],
        "Fz[1]": ch["Fz[1]"],
        "M[1]": ch["Mx[1]"],
        "x": ch["x"],
        "z": ch["z"],
        "theta_x": ch["theta_x"],
    }


def level(spec, f, bins=1):
    """Level (dB) of the line at f relative to the strongest line of the spectrum above 5 Hz
    (both true, fitted line amplitudes, so the strongest line reads 0 dB)."""
    strongest = bj.find_peaks(spec, fmin=5.0, max_peaks=1)
    ref = max([np.max(spec.amplitudes[spec.frequencies > 5])] + [p.amplitude for p in strongest])
    return 20 * np.log10(max(spec.amplitude_at(f, bins), 1e-300) / ref)


def run_case(case, args, out):
    spindle = bj.presets.jang_jeong_2004()
    model = bj.prepare(spindle)
    wav = bj.presets.jang_jeong_2004_case(case, ball_phases=args.ball_phases)
    t0 = time.perf_counter()
    print(
        f"\n=== case {case}: simulating {args.transient + args.duration:.3f} s "
        f"(compiles first, ~30 s) ...",
        flush=True,
    )
    res = bj.simulate(
        model, wav, duration=args.duration, transient=args.transient, sample_rate=args.sample_rate
    )
    jax.block_until_ready(res.q)
    wall = time.perf_counter() - t0
    print(
        f"    done in {wall:.1f} s: {int(res.steps)} steps, {int(res.rejected_steps)} rejected; "
        f"resolution {1 / args.duration:.2f} Hz",
        flush=True,
    )
    modes = bj.natural_frequencies(spindle)
    dt = float(res.dt)
    sig = signals(res)
    specs = {k: bj.amplitude_spectrum(sig[k], dt, name=n, unit=u) for k, n, u in CHANNELS}
    peaks = {
        k: bj.labelled_peaks(specs[k], model, wav, threshold_db=-60.0, natural_frequencies=modes)
        for k in specs
    }
    ctx = bj.line_contexts(model)[0]
    f, fc, fb, z = ctx.shaft_frequency, ctx.cage_frequency, ctx.ball_spin_frequency, 16
    print(f"    operating point: f = {f:.2f} Hz, f_c = {fc:.2f} Hz, f_b = {fb:.2f} Hz")
    for k, name, _ in CHANNELS:
        top = ", ".join(f"{p.frequency:.0f} {p.label}" for p in peaks[k][:8])
        print(f"    {name:36s}: {top}")
    checks = statements(case, specs, f, fc, fb, z)
    print("    paper's statements:")
    for text, ok, detail in checks:
        print(f"      [{'agrees' if ok else 'DIFFERS'}] {text} ({detail})")
    plot_case(case, specs, peaks, out)
    bj.io.write_json(
        out / f"case{case}_peaks.json",
        {
            "case": case,
            "duration_s": args.duration,
            "transient_s": args.transient,
            "resolution_hz": 1 / args.duration,
            "wall_s": wall,
            "steps": int(res.steps),
            "ball_phases": args.ball_phases,
            "frequencies_hz": {"shaft": f, "cage": fc, "ball_spin": fb},
            "peaks": {k: bj.peak_table(peaks[k][:20]) for k in peaks},
            "statements": [{"statement": t, "agrees": bool(o), "detail": d} for t, o, d in checks],
        },
    )
    return checks


def statements(case, s, f, fc, fb, z):
    out = []
    fi = z * (f - fc)
    if case == 1:
        b_rad = max(level(s["Fr[0]"], 2 * fb - fc), level(s["Fr[0]"], 2 * fb + fc))
        i_rad = level(s["Fr[0]"], fi)
        out.append(
            (
                "Fig 5: radial force carries the ball-waviness lines 2f_b +- f_c",
                b_rad > -20,
                f"{b_rad:.1f} dB re strongest",
            )
        )
        out.append(
            (
                "Fig 5: inner race l=16 gives no radial line at Z(f-f_c)",
                i_rad < b_rad - 20,
                f"Z(f-f_c) at {i_rad:.1f} dB vs 2f_b+-f_c at {b_rad:.1f} dB",
            )
        )
        for k in (0, 1):
            lb, li = level(s[f"Fz[{k}]"], 2 * fb), level(s[f"Fz[{k}]"], fi)
            out.append(
                (
                    f"Fig 6: axial force of bearing {k} carries 2f_b and Z(f-f_c)",
                    lb > -40 and li > -40,
                    f"2f_b {lb:.1f} dB, Z(f-f_c) {li:.1f} dB",
                )
            )
        sb = max(level(s["Fz[0]"], fi - 2 * fb), level(s["Fz[0]"], fi + 2 * fb))
        out.append(
            (
                "Fig 6: Table 4 sidebands Z(f-f_c) +- 2f_b in the axial force",
                sb > -80,
                f"{sb:.1f} dB",
            )
        )
        sb5 = max(
            level(s["Fr[0]"], fi - 2 * fb - fc),
            level(s["Fr[0]"], fi - 2 * fb + fc),
            level(s["Fr[0]"], fi + 2 * fb - fc),
            level(s["Fr[0]"], fi + 2 * fb + fc),
        )
        out.append(
            (
                "Fig 5: Table 5 sidebands Z(f-f_c) +- 2f_b +- f_c in the radial force",
                sb5 > -80,
                f"{sb5:.1f} dB",
            )
        )
        mom = level(s["M[0]"], 2 * fb - fc)
        out.append(
            (
                "Fig 7: the moment has the radial force's composition",
                mom > -20,
                f"2f_b - f_c at {mom:.1f} dB",
            )
        )
        h_ax = max(level(s["z"], 4 * fb), level(s["z"], 2 * fi))
        h_f = max(level(s["Fz[0]"], 4 * fb), level(s["Fz[0]"], 2 * fi))
        out.append(
            (
                "Fig 8b: axial displacement has principal lines, harmonics weaker than in "
                "the axial force",
                h_ax <= h_f + 3,
                f"harmonic {h_ax:.1f} dB vs {h_f:.1f} dB in Fz",
            )
        )
    else:
        i15 = fi - f
        r = level(s["Fr[0]"], i15)
        out.append(
            ("Fig 9a: left radial force has the l=15 line Z(f-f_c)-f", r > -10, f"{r:.1f} dB")
        )
        h = level(s["Fr[0]"], 2 * i15)
        out.append(("Fig 9a: ... and its harmonic", h > -80, f"{h:.1f} dB"))
        a = level(s["Fz[0]"], z * fc)
        out.append(
            (
                "Fig 9b: left axial force has the outer-race line Zf_c of the right bearing",
                a > -20,
                f"{a:.1f} dB",
            )
        )
        right_r = np.max(s["Fr[1]"].amplitudes[1:])
        right_a = np.max(s["Fz[1]"].amplitudes[1:])
        out.append(
            (
                "Fig 10: the right bearing shows essentially only axial force",
                right_a > 3 * right_r,
                f"max axial {right_a:.3g} N vs radial {right_r:.3g} N",
            )
        )
        sb = max(level(s["Fz[0]"], z * fc + i15), level(s["Fz[0]"], abs(z * fc - i15)))
        out.append(
            (
                "Figs 9-10: no (strong) sidebands between the two bearings' waviness",
                sb < -40,
                f"Zf_c +- (Z(f-f_c)-f) at {sb:.1f} dB",
            )
        )
    return out


def plot_case(case, specs, peaks, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = [
        ("forces", ["Fr[0]", "Fr[1]", "Fz[0]", "Fz[1]", "M[0]", "M[1]"]),
        ("displacements", ["x", "z", "theta_x"]),
    ]
    for gname, keys in groups:
        n = len(keys)
        fig, axes = plt.subplots(n, 1, figsize=(9, 2.3 * n))
        for ax, k in zip(np.atleast_1d(axes), keys):
            bj.plot_spectrum(specs[k], peaks[k], ax=ax, fmax=4000)
        fig.suptitle(f"Case {case}: spectra ({gname})")
        fig.tight_layout()
        bj.io.save_figure(fig, out / f"case{case}_{gname}.png", dpi=110)
        plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="both", choices=["1", "2", "both"])
    ap.add_argument("--duration", type=float, default=0.2, help="analysed time (s): 1/resolution")
    ap.add_argument("--transient", type=float, default=0.05)
    ap.add_argument("--sample-rate", type=float, default=20000.0)
    ap.add_argument("--ball-phases", default="random", choices=["random", "identical"])
    ap.add_argument("--out", default=str(Path(__file__).parent / "out"))
    args = ap.parse_args(argv)
    out = Path(args.out)
    cases = [1, 2] if args.case == "both" else [int(args.case)]
    allchecks = []
    for c in cases:
        allchecks += run_case(c, args, out)
    n_ok = sum(1 for _, ok, _ in allchecks if ok)
    print(f"\n{n_ok} of {len(allchecks)} of the paper's statements reproduced; files in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
