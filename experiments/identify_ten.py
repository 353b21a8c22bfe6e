"""Ten unknowns from a sensor record (issue 18's target: under 5 minutes, warm, on this CPU).

The 15-ball angular-contact pair of `tests/test_identify_sensor.py` at 20000 rpm (2 % modal
damping) with waviness on both bearings: inner race l=16 and outer race l=14 on bearing 0, inner
race l=14, outer race l=16 and balls l=2 on bearing 1 (one amplitude for all balls, their
phases scattered about a mean, the unknown). A 50 ms record of the
time solve after 50 ms, "measured" on the rotor (`x`, `y`) and by radial load cells under both
bearings (`Fx[0]`, `Fx[1]`), white sensor noise added to the time signals, order-tracked
(complex) spectra. The unknowns are the five amplitudes and their five phases, started 40-60 %
off in amplitude and 0.4-0.6 rad off in phase; the forward model is the spectral engine
(likelihood, Levenberg-Marquardt), the time solve the final check. Prints the cold and warm
wall times, the errors in percent and in standard errors.

    python experiments/identify_ten.py
"""

import sys
import time
from pathlib import Path

import numpy as np
from _bench import header, provenance

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import test_identify_sensor as case  # noqa: E402  (the pair, its noise levels)

import bearingjax as bj  # noqa: E402

COMPONENTS = [(0, "inner_radial", 16), (0, "outer_radial", 14), (1, "inner_radial", 14),
              (1, "outer_radial", 16), (1, "balls", 2)]  # fmt: skip
AMPS = np.array([0.8, 0.5, 0.6, 0.4, 0.3]) * 1e-6
PHASES = np.array([0.3, -1.0, 2.0, 0.7, -0.4])
NOISE = {"x": 4e-9, "y": 4e-9, "Fx[0]": 1.0, "Fx[1]": 1.0}


def waviness(amps, phases):
    ws = [{}, {}]
    for (k, comp, order), a, p in zip(COMPONENTS, amps, phases):
        if comp == "balls":  # one amplitude, phases scattered ball to ball about a mean p
            base = np.random.default_rng(1).uniform(-np.pi, np.pi, (15, 1))
            ws[k][comp] = bj.BallWaviness((order,), np.full((15, 1), a), base - base.mean() + p)
        else:
            ws[k][comp] = bj.RaceWaviness((order,), np.array([a]), np.array([p]))
    return tuple(bj.Waviness(15, **w) for w in ws)


def main():
    print(header("identify_ten", provenance()), flush=True)
    model, _ = case.pair_record.__wrapped__()
    t0 = time.perf_counter()
    res = bj.simulate(model, waviness(AMPS, PHASES), duration=case.DUR, transient=0.05,
                      sample_rate=case.RATE, rtol=1e-9, atol=1e-11)  # fmt: skip
    print(f"record by the time solve: {time.perf_counter() - t0:.1f} s")
    ch = res.channels()
    rng = np.random.default_rng(0)
    sig = {k: np.asarray(ch[k]) + s * rng.normal(size=np.asarray(ch[k]).size)
           for k, s in NOISE.items()}  # fmt: skip
    meas = bj.MeasuredSpectrum.from_signals(sig, case.RATE, is_complex=True)
    unknowns = [bj.Unknown(k, c, o) for k, c, o in COMPONENTS]
    unknowns += [bj.Unknown(k, c, o, "phase") for k, c, o in COMPONENTS]
    truth = np.concatenate([AMPS, PHASES])
    start_a = AMPS * np.array([1.5, 0.6, 1.4, 0.55, 1.6])
    start_p = PHASES + np.array([0.5, -0.4, 0.6, -0.5, 0.45])
    initial = np.concatenate([start_a, start_p])
    template = waviness(start_a, start_p)
    for label in ("cold", "warm"):
        t0 = time.perf_counter()
        out = bj.identify(model, meas, unknowns, template, initial, method="spectral",
                          transient=0.05, progress=False)  # fmt: skip
        dt = time.perf_counter() - t0
        print(f"{label}: {dt:.1f} s ({out.iterations} iterations, {out.evaluations} "
              f"evaluations; converged {out.converged}; target 300 s)", flush=True)  # fmt: skip
    print(out.table())
    print(f"{'unknown':45s} {'error':>10s} {'s.e.':>10s} {'error/s.e.':>11s}")
    for u, v, se, tv in zip(out.unknowns, out.values, out.standard_errors, truth):
        err = np.angle(np.exp(1j * (v - tv))) if u.kind == "phase" else (v - tv) / tv
        rel = se if u.kind == "phase" else se / tv
        unit = "rad" if u.kind == "phase" else ""
        print(f"{u.name:45s} {err:+10.4f}{unit:3s} {rel:10.4f} {err / rel:+11.2f}")
    print("final check, time solve vs the engine in the bands:",
          {k: round(v, 4) for k, v in out.check["difference"].items()})  # fmt: skip


if __name__ == "__main__":
    main()
