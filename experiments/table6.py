"""Reproduce the paper's Table 6 and the natural frequencies of Section 3.1.

Prints the paper's three columns (prior model, without F_c/M_G, with F_c/M_G) beside ours with
the differences in percent, the natural frequencies against 657/745/2361/3073 Hz, and writes
``experiments/out/table6.json`` and ``experiments/out/operating_point_vs_speed.png``.

    python experiments/table6.py [--out DIR]
"""

import argparse
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import bearingjax as bj

TABLE6 = bj.presets.JANG_JEONG_2004_TABLE6
NOTES = {
    "outer l=15 (radial)": (
        "paper: 16 x 72.06 = 1152.96, not 1146.52 (column copies the prior model)"
    ),
    "outer l=16 (axial)": "paper: copies the prior model's 1146.10",
    "outer l=17 (radial)": "paper: copies the prior model's 1146.10",
    "inner l=15 (radial)": "paper typo: 1650.47 should read 1350.47 (= 1517.15 - 166.67)",
}
PAPER_MODES = bj.presets.JANG_JEONG_2004_MODES


def prior_rows(bearing, rpm):
    c = bj.classic_frequencies(bearing, rpm)
    f, fc, fb, z = c["shaft"], c["cage"], c["ball_spin"], bearing.n_balls
    vals = [
        fc,
        fb,
        z * fc,
        z * fc,
        z * fc,
        z * (f - fc) - f,
        z * (f - fc),
        z * (f - fc) + f,
        2 * fb - fc,
        2 * fb,
        2 * fb + fc,
    ]
    return dict(zip(TABLE6, vals))


def pct(a, b):
    return 100.0 * (a - b) / b


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).parent / "out"))
    ap.add_argument("--speeds", type=int, default=16, help="points of the speed sweep")
    args = ap.parse_args(argv)
    if args.speeds < 2:
        # An empty or one-point sweep would overwrite good results with nothing to plot.
        ap.error(f"--speeds must be >= 2 (points of the sweep), got {args.speeds}")
    out = Path(args.out)
    t0 = time.perf_counter()
    rpm = 10_000.0
    bearing = bj.presets.jang_jeong_2004_bearing()
    print("bearingjax: Table 6 of Jang & Jeong (2004), 10 kN preload, 10000 rpm", flush=True)
    print("  solving operating points (first call compiles, ~10 s) ...", flush=True)
    op_without = bj.operating_point(bearing, 10e3, rpm, centrifugal=False, gyroscopic=False)
    op_with = bj.operating_point(bearing, 10e3, rpm)
    ours = (prior_rows(bearing, rpm), bj.table6_lines(op_without), bj.table6_lines(op_with))

    hdr = (
        f"{'row':32s} | {'prior':>8s} {'ours':>8s} {'%':>6s} | {'w/o Fc,MG':>9s} {'ours':>8s} "
        f"{'%':>6s} | {'with Fc,MG':>10s} {'ours':>8s} {'%':>6s}"
    )
    print()
    print(hdr)
    print("-" * len(hdr))
    rows = []
    for name, paper in TABLE6.items():
        vals = [o[name] for o in ours]
        diffs = [pct(v, p) for v, p in zip(vals, paper)]
        print(
            f"{name:32s} | {paper[0]:8.2f} {vals[0]:8.2f} {diffs[0]:+6.2f} | {paper[1]:9.2f} "
            f"{vals[1]:8.2f} {diffs[1]:+6.2f} | {paper[2]:10.2f} {vals[2]:8.2f} {diffs[2]:+6.2f}"
            + ("  *" if name in NOTES else "")
        )
        rows.append(
            {
                "row": name,
                "paper": paper,
                "ours": vals,
                "diff_percent": diffs,
                "note": NOTES.get(name, ""),
            }
        )
    print()
    for k, v in NOTES.items():
        print(f"  * {k}: {v}")
    print("  The with-F_c/M_G column is not tuned to: ours follows Eqs 9-20 as printed, with")
    print("  M_G = I_p w_b w_c sin(zeta) and the signed w_b of Eq 17 (see README, 'Paper errata').")

    print("\nOperating point (per ball):")
    for label, op in (("without F_c, M_G", op_without), ("with F_c, M_G", op_with)):
        s = op.summary()
        print(
            f"  {label:17s} alpha_i {s['inner_contact_angle_deg']:6.2f} deg  alpha_o "
            f"{s['outer_contact_angle_deg']:6.2f} deg  Q_i {s['inner_force_n']:7.1f} N  Q_o "
            f"{s['outer_force_n']:7.1f} N  F_c {s['centrifugal_force_n']:6.1f} N  M_G "
            f"{s['gyroscopic_moment_nm']:+.3f} N m"
        )

    print("\nNatural frequencies of the spindle at 10000 rpm (face-to-face pair):", flush=True)
    spindle = bj.presets.jang_jeong_2004(speed_rpm=rpm)
    modes = {m.name: m.frequency for m in bj.natural_frequencies(spindle)}
    spindle0 = bj.presets.jang_jeong_2004(speed_rpm=rpm, centrifugal=False, gyroscopic=False)
    modes0 = {m.name: m.frequency for m in bj.natural_frequencies(spindle0)}
    print(f"  {'mode':18s} {'paper':>8s} {'ours':>9s} {'%':>7s} {'ours w/o Fc,MG':>15s}")
    mode_rows = []
    for name, paper in PAPER_MODES.items():
        print(
            f"  {name:18s} {paper:8.1f} {modes[name]:9.1f} {pct(modes[name], paper):+7.2f} "
            f"{modes0[name]:15.1f}"
        )
        mode_rows.append(
            {
                "mode": name,
                "paper_hz": paper,
                "ours_hz": modes[name],
                "diff_percent": pct(modes[name], paper),
                "ours_without_fc_mg_hz": modes0[name],
            }
        )
    k = np.asarray(bj.rotor_stiffness(spindle))
    print(
        f"  rotor stiffness: k_radial {k[0, 0]:.4g} N/m, k_axial {k[2, 2]:.4g} N/m, "
        f"k_tilt {k[3, 3]:.4g} N m/rad"
    )

    # Sweep over speed, vmapped in one compiled program.
    speeds = np.linspace(0.0, 15000.0, args.speeds)
    sweep = {}
    for label, kw in (("with", {}), ("without", dict(centrifugal=False, gyroscopic=False))):
        f = jax.vmap(lambda s: bj.operating_point(bearing, 10e3, s, throw=False, **kw))
        op = f(jnp.asarray(speeds))
        bad = ~np.asarray(op.success)
        if bad.any():
            raise SystemExit(
                f"operating point failed at {speeds[bad]} rpm: {bj.code_names(op.result)[bad]}"
            )
        sweep[label] = {
            "inner_contact_angle_deg": np.degrees(np.asarray(op.balls.inner_contact_angle[:, 0])),
            "outer_contact_angle_deg": np.degrees(np.asarray(op.balls.outer_contact_angle[:, 0])),
            "cage_frequency_hz": np.asarray(op.balls.cage_speed[:, 0]) / (2 * np.pi),
            "ball_spin_frequency_hz": np.abs(np.asarray(op.balls.ball_speed[:, 0])) / (2 * np.pi),
        }
    paths = [
        bj.io.write_json(
            out / "table6.json",
            {
                "table6": rows,
                "natural_frequencies": mode_rows,
                "operating_point_with": op_with.summary(),
                "operating_point_without": op_without.summary(),
                "speed_sweep": {"speed_rpm": speeds, **sweep},
            },
        )
    ]
    paths.append(plot_sweep(speeds, sweep, out / "operating_point_vs_speed.png"))
    print(f"\nwrote {', '.join(str(p) for p in paths)} in {time.perf_counter() - t0:.1f} s")
    return 0


def plot_sweep(speeds, sweep, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for label, ls in (("with", "-"), ("without", "--")):
        s = sweep[label]
        ax[0].plot(speeds, s["inner_contact_angle_deg"], "C0" + ls, label=f"alpha_i {label} Fc,MG")
        ax[0].plot(speeds, s["outer_contact_angle_deg"], "C1" + ls, label=f"alpha_o {label} Fc,MG")
        ax[1].plot(speeds, 10 * s["cage_frequency_hz"], "C2" + ls, label=f"10 f_c {label}")
        ax[1].plot(speeds, s["ball_spin_frequency_hz"], "C3" + ls, label=f"f_b {label}")
    ax[1].plot([10000], [767.2], "C2o", label="paper 10 f_c (with)")
    ax[1].plot([10000], [500.91], "C3o", label="paper f_b (with)")
    ax[0].set(xlabel="speed (rpm)", ylabel="contact angle (deg)", title="Contact angles, 10 kN")
    ax[1].set(xlabel="speed (rpm)", ylabel="frequency (Hz)", title="Cage and ball spin")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.tight_layout()
    p = bj.io.save_figure(fig, path, dpi=120)
    plt.close(fig)
    return p


if __name__ == "__main__":
    sys.exit(main())
