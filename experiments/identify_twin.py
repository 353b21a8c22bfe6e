"""Twin experiments of waviness identification (issue: identify waviness from spectra).

"Measured" spectra come from bearingjax itself with known waviness, plus noise; identification
starts from a wrong guess and must recover the truth.

1. case 1: left ball l=2 and right inner race l=16 amplitudes, magnitude spectra, 1 % noise,
   start 50 % off;
2. four unknowns across both bearings (left inner l=15, 17; right outer l=16, 17);
3. phase: relative phase with complex (order-tracked) spectra; with magnitude spectra the
   result must say the phase is not identifiable;
4. 10 % noise over several seeds: do the standard errors cover the truth?

    python experiments/identify_twin.py [--experiments 1,3] [--duration 0.03]
"""

import argparse
import dataclasses
import sys
from pathlib import Path

import jax.numpy as jnp
import numpy as np

import bearingjax as bj

CHANNELS = ("Fz[0]", "Fx[0]", "Fz[1]", "Fx[1]")


def measure(model, truth, args, noise, seed, is_complex=False):
    res = bj.simulate(
        model, truth, duration=args.duration, transient=args.transient, sample_rate=args.sample_rate
    )
    ch = res.channels()
    m = bj.MeasuredSpectrum.from_signals(
        {k: np.asarray(ch[k]) for k in CHANNELS}, args.sample_rate, is_complex=is_complex
    )
    rng = np.random.default_rng(seed)
    noisy = {k: v * (1 + noise * rng.normal(size=v.shape)) for k, v in m.channels.items()}
    return dataclasses.replace(m, channels=noisy)  # keeps the sample rate


def experiment_1(model, args, noise=0.01, seed=0):
    """Case 1: left ball l=2 and right inner race l=16 amplitudes (1 um), magnitude spectra,
    start 50 % off. Returns (measured, unknowns, template, initial, true values)."""
    truth = bj.presets.jang_jeong_2004_case(1)
    meas = measure(model, truth, args, noise, seed)
    unk = [bj.Unknown(0, "balls", 2), bj.Unknown(1, "inner_radial", 16)]
    return meas, unk, truth, np.array([1.5e-6, 0.5e-6]), np.array([1e-6, 1e-6])


def experiment_2(model, args, noise=0.01, seed=1):
    """Four amplitudes across both bearings: left inner race l=15, 17, right outer race l=16,
    17 (1.0, 0.6, 0.8, 0.5 um), magnitude spectra, starts 40-50 % off."""
    amps = np.array([1.0e-6, 0.6e-6, 0.8e-6, 0.5e-6])
    race = lambda orders, a: bj.RaceWaviness(orders, jnp.array(a), jnp.zeros(2))  # noqa: E731
    truth = (
        bj.Waviness(16, inner_radial=race((15, 17), amps[:2])),
        bj.Waviness(16, outer_radial=race((16, 17), amps[2:])),
    )
    meas = measure(model, truth, args, noise, seed)
    unk = [
        bj.Unknown(0, "inner_radial", 15),
        bj.Unknown(0, "inner_radial", 17),
        bj.Unknown(1, "outer_radial", 16),
        bj.Unknown(1, "outer_radial", 17),
    ]
    return meas, unk, truth, amps * [1.5, 0.5, 1.4, 0.6], amps


def report(name, out, truth_values, tol):
    print(out.table())
    rel = np.abs(out.values - truth_values) / np.abs(truth_values)
    ok = bool(np.all(rel[out.identifiable] <= tol))
    print(
        f"  {name}: max error {100 * rel.max():.3f} % (target {100 * tol:.0f} %) -> "
        f"{'PASS' if ok else 'MISS'}; {out.evaluations} evaluations, {out.wall_seconds:.1f} s"
    )
    return {
        "name": name,
        "values": out.values,
        "truth": truth_values,
        "relative_error": rel,
        "standard_errors": out.standard_errors,
        "identifiable": out.identifiable,
        "wall_s": out.wall_seconds,
        "evaluations": out.evaluations,
        "pass": ok,
        "loss_history": out.loss_history,
        "notes": out.notes,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--experiments", default="1,3")
    ap.add_argument("--duration", type=float, default=0.03)
    ap.add_argument("--transient", type=float, default=0.01)
    ap.add_argument("--sample-rate", type=float, default=10000.0)
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument(
        "--optimiser",
        default="levenberg-marquardt",
        choices=["levenberg-marquardt", "lbfgs", "adam"],
    )
    ap.add_argument("--out", default=str(Path(__file__).parent / "out"))
    args = ap.parse_args(argv)
    which = {int(x) for x in args.experiments.split(",")}
    model = bj.prepare(bj.presets.jang_jeong_2004())
    results = []
    kw = dict(transient=args.transient, steps=25, optimiser=args.optimiser)
    if 1 in which:
        print("\n== 1: case 1 amplitudes, magnitude spectra, 1 % noise, start 50 % off")
        meas, unk, truth, initial, values = experiment_1(model, args)
        out = bj.identify(model, meas, unk, truth, initial=initial, **kw)
        results.append(report("experiment 1", out, values, 0.02))
    if 2 in which:
        print("\n== 2: four unknowns across both bearings, magnitude spectra, 1 % noise")
        meas, unk, truth, initial, values = experiment_2(model, args)
        out = bj.identify(model, meas, unk, truth, initial=initial, **kw)
        results.append(report("experiment 2", out, values, 0.05))
    if 3 in which:
        print(
            "\n== 3: phases of the left balls (l=2, common shift) and the right inner race "
            "(l=16): complex vs magnitude spectra"
        )
        base = bj.presets.jang_jeong_2004_case(1)
        truth = (base[0], bj.Waviness(16, inner_radial=bj.RaceWaviness.single(16, 1e-6, 0.7)))
        meas = measure(model, truth, args, 0.01, 2, is_complex=True)
        unk = [bj.Unknown(0, "balls", 2, "phase"), bj.Unknown(1, "inner_radial", 16, "phase")]
        true_phases = np.array([float(np.mean(np.asarray(base[0].balls.phases)[:, 0])), 0.7])
        out = bj.identify(model, meas, unk, truth, initial=true_phases + [0.5, -0.6], **kw)
        print(out.table())
        rel = np.degrees(
            np.angle(
                np.exp(1j * ((out.values[1] - out.values[0]) - (true_phases[1] - true_phases[0])))
            )
        )
        ok_c = abs(rel) < 5.0
        print(
            f"  complex: relative phase error {rel:.3f} deg (target 5) -> "
            f"{'PASS' if ok_c else 'MISS'}"
        )
        out_m = bj.identify(
            model, meas.magnitude(), unk, truth, initial=true_phases + [0.5, -0.6], **kw
        )
        print(out_m.table())
        ok = not np.any(out_m.identifiable) and np.all(np.isnan(out_m.standard_errors))
        print(
            f"  magnitude: reported {'not identifiable' if ok else 'a value'} -> "
            f"{'PASS' if ok else 'MISS'}"
        )
        results.append(
            {
                "name": "experiment 3",
                "relative_phase_error_deg": rel,
                "phase_values": out.values,
                "phase_se": out.standard_errors,
                "true_phases": true_phases,
                "magnitude_flagged": ok,
                "wall_s": out.wall_seconds + out_m.wall_seconds,
                "pass": ok and ok_c,
            }
        )
    if 4 in which:
        print(f"\n== 4: 10 % noise, {args.seeds} seeds: coverage of the standard errors")
        cover = []
        for s in range(args.seeds):
            meas, unk, truth, initial, values = experiment_1(model, args, 0.10, 100 + s)
            out = bj.identify(model, meas, unk, truth, initial=initial, progress=False, **kw)
            z = np.abs(out.values - values) / out.standard_errors
            cover.append(z)
            print(
                f"  seed {s}: values {np.round(out.values * 1e6, 4)} um, se "
                f"{np.round(out.standard_errors * 1e6, 4)} um, |err|/se {np.round(z, 2)}, "
                f"{out.wall_seconds:.1f} s",
                flush=True,
            )
        cover = np.array(cover)
        f1, f2 = float(np.mean(cover <= 1.0)), float(np.mean(cover <= 2.0))
        print(
            f"  fraction of estimates within 1 standard error: {f1:.2f} (Gaussian: 0.68), "
            f"within 2: {f2:.2f} (0.95); RMS |err|/se {np.sqrt(np.mean(cover**2)):.2f} (1)"
        )
        results.append(
            {
                "name": "experiment 4",
                "z": cover,
                "coverage_1se": f1,
                "coverage_2se": f2,
                "pass": f2 >= 0.75,
            }
        )
    bj.io.write_json(Path(args.out) / "identify_twin.json", results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
