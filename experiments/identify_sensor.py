"""Identification from sensor-like records (issue 18): cost and coverage.

The case of `tests/test_identify_sensor.py`: a 15-ball angular-contact pair at 20000 rpm, radial
waviness of order 16 (inner) and 14 (outer) on bearing 0, a 50 ms record of the time solve on
the rotor (`x`) and two load cells (`Fx[0]`, `Fz[0]`, the axial one seeing none of these lines)
with white sensor noise added to the time signals. Fitted by the spectral engine from 40-60 %
off. Prints the cold and warm cost of one fit, the estimate by each misfit, and the coverage of
the 95 % intervals over `--records` noisy records at 10-40 dB; then, with the model's speed
0.75 % off the record's (20150 rpm for 20000), the fit with the speed held and with the speed,
gains and damping as nuisances, and the coverage of the amplitudes' and the speed's intervals
over `--speed-records` records with the speed fitted.

    python experiments/identify_sensor.py [--records 200] [--speed-records 200]
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from _bench import header, provenance

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import test_identify_sensor as case  # noqa: E402  (the test's record, noise and unknowns)

import bearingjax as bj  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--records", type=int, default=200)
    ap.add_argument("--speed-records", type=int, default=200)
    args = ap.parse_args()
    print(header("identify_sensor", provenance()), flush=True)
    t0 = time.perf_counter()
    model, clean = case.pair_record.__wrapped__()
    print(f"record by the time solve: {time.perf_counter() - t0:.1f} s (with compilation)")
    start = case.waviness(*case.START)
    meas = case.sensor(clean, 0)
    for label in ("cold", "warm"):
        t0 = time.perf_counter()
        out = bj.identify(model, meas, case.UNKNOWNS, start, **case.FIT)
        print(f"{label} fit (likelihood, 2 unknowns, 3 channels): {time.perf_counter() - t0:.2f} s")
    print(out.table())
    print("information share:", {k: {c: round(v, 4) for c, v in s.items()}
                                 for k, s in out.information["share"].items()})  # fmt: skip
    for misfit in ("log", "linear"):
        try:
            o = bj.identify(model, meas, case.UNKNOWNS, start, misfit=misfit, **case.FIT)
            print(f"misfit {misfit!r}: values {o.values * 1e6} um")
        except ValueError as e:
            print(f"misfit {misfit!r}: refused: {str(e)[:110]}...")
    lined = case.sensor(clean, 0, lines=True)
    ex = bj.Exclusions(shaft_orders=(1, 2), mains=50.0, mains_harmonics=4)
    o = bj.identify(model, lined, case.UNKNOWNS, start, exclude=ex, **case.FIT)
    print(f"with 1x, 2x and mains lines, excluded: {o.values * 1e6} um "
          f"(shift {(o.values - out.values) / out.standard_errors} standard errors)")  # fmt: skip

    rng = np.random.default_rng(123)
    rows = []
    t0 = time.perf_counter()
    for i in range(args.records):
        db = rng.uniform(10, 40)
        o = bj.identify(model, case.sensor(clean, 1000 + i, 10 ** ((37 - db) / 20)),
                        case.UNKNOWNS, start, **case.FIT)  # fmt: skip
        for ok, v, se, tv in zip(o.identifiable, o.values, o.standard_errors, case.TRUTH):
            rows.append((db, ok, abs(v - tv) / se if ok else np.nan))
    dt = time.perf_counter() - t0
    rows = np.array(rows, float)
    print(f"\n{args.records} records in {dt:.1f} s ({dt / args.records:.2f} s a fit)")
    print(f"{'SNR (dB)':>10s} {'cases':>6s} {'held':>5s} {'95 % covers':>12s} {'68 % covers':>12s}")
    for lo, hi in ((10, 15), (15, 20), (20, 30), (30, 40), (10, 40)):
        sel = (rows[:, 0] >= lo) & (rows[:, 0] < hi)
        ok = sel & (rows[:, 1] > 0)
        z = rows[ok, 2]
        print(f"{lo:4d}-{hi:<5d} {sel.sum():6d} {int((sel & (rows[:, 1] == 0)).sum()):5d} "
              f"{np.mean(z < 1.96):12.3f} {np.mean(z < 1.0):12.3f}")  # fmt: skip
    speed_section(model, clean, start, args.speed_records)


def speed_section(model, clean, start, records):
    """The model's speed 0.75 % off: held, then fitted as a nuisance (with gains and damping)."""
    off = bj.prepare(model.spindle.with_speed_rpm(20150.0), damping=case._extra_damping(model))
    true = 20000.0 / 20150.0
    meas = case.sensor(clean, 0, lines=True)
    ex = bj.Exclusions(shaft_orders=(1, 2), mains=50.0, mains_harmonics=4)
    print("\nthe model's speed 0.75 % off (20150 rpm; the record's is 20000 rpm):")
    held = bj.identify(off, meas, case.UNKNOWNS, start, exclude=ex, **case.FIT)
    print("  speed held:  error " + ", ".join(
        f"{100 * (v - t) / t:+.2f} % ({(v - t) / e:+.1f} s.e.)"
        for v, e, t in zip(held.values, held.standard_errors, case.TRUTH)))  # fmt: skip
    everything = bj.Nuisance(speed=0.01, gains=0.1, damping=0.5)
    for label, nu in (("speed", bj.Nuisance(speed=0.01)), ("speed, gains, damping", everything)):
        for run in ("cold", "warm"):
            t0 = time.perf_counter()
            o = bj.identify(off, meas, case.UNKNOWNS, start, exclude=ex, nuisance=nu, **case.FIT)
            dt = time.perf_counter() - t0
        sp = o.nuisance["speed"]
        print(f"  {label} fitted ({dt:.2f} s warm): error " + ", ".join(
            f"{100 * (v - t) / t:+.2f} % ({(v - t) / e:+.2f} s.e., s.e. {100 * e / t:.2f} %)"
            for v, e, t in zip(o.values, o.standard_errors, case.TRUTH))
            + f"; speed {sp['speed_rpm']:.2f} rpm +- {sp['standard_error'] * 20150:.2f} (search "
            f"{sp['search'] * 20150:.1f}), scaling error {sp['scaling_error']:.1e}")  # fmt: skip
    rng = np.random.default_rng(7)
    z, zs = [], []
    t0 = time.perf_counter()
    nu = bj.Nuisance(speed=0.01)
    for i in range(records):
        scale = 10 ** ((37 - rng.uniform(10, 40)) / 20)
        o = bj.identify(off, case.sensor(clean, 2000 + i, scale), case.UNKNOWNS, start,
                        nuisance=nu, **case.FIT)  # fmt: skip
        for ok, v, e, t in zip(o.identifiable, o.values, o.standard_errors, case.TRUTH):
            z += [abs(v - t) / e] if ok else []
        sp = o.nuisance["speed"]
        zs.append(abs(sp["value"] - true) / sp["standard_error"])
    dt = time.perf_counter() - t0
    z, zs = np.array(z), np.array(zs)
    print(f"  {records} records with the speed fitted, {dt / max(records, 1):.2f} s a fit: 95 % "
          f"intervals hold the amplitudes in {np.mean(z < 1.96):.3f} ({len(z)} cases), the "
          f"speed in {np.mean(zs < 1.96):.3f}; 68 %: {np.mean(z < 1):.3f}, "
          f"{np.mean(zs < 1):.3f}")  # fmt: skip


if __name__ == "__main__":
    main()
