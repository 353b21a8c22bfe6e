"""Long records by their Welch spectra (issue 18): accuracy against one segment, and the fit's
cost against the record's length.

The 15-ball pair of `tests/test_identify_sensor.py` at 20000 rpm (2 % modal damping), the two
radial unknowns started 40-60 % off, the three channels (`x`, `Fx[0]`, and the silent `Fz[0]`)
with 3x the sensor test's noise, segments of 50 ms (1000 samples) at 50 % overlap.

1. **Accuracy.** A 0.3 s record of the time solve: fitted from its first 50 ms segment and from
   its Welch spectrum (11 segments), errors and standard errors.
2. **Cost against length.** Records of 0.3 s to 10 s synthesised from the spectral engine's
   lines at the true values (the accuracy is checked on the time solve above; here only the
   cost matters), warm: the fit's wall time splits into the optimisation, whose cost is the
   segment's (the model's Welch spectrum from its lines: segments or, once they outnumber
   the lines, the closed-form pair average), and the standard errors' sandwich, which draws
   whole records of noise (`WELCH_DRAWS` of them).

    python experiments/identify_long.py
"""

import sys
import time
from pathlib import Path

import numpy as np
from _bench import header, provenance

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import test_identify_sensor as case  # noqa: E402

import bearingjax as bj  # noqa: E402
from bearingjax._identify.nuisance import response  # noqa: E402
from bearingjax._spectral import spectral_model  # noqa: E402

SEGMENT = 1000
NOISE = {k: 3.0 * case.NOISE[k] for k in case.CHANNELS}


def noisy(clean, seed):
    rng = np.random.default_rng(seed)
    return {k: v + NOISE[k] * rng.normal(size=v.size) for k, v in clean.items()}


def fit(model, meas, **kw):
    t0 = time.perf_counter()
    out = bj.identify(model, meas, case.UNKNOWNS, case.waviness(*case.START), method="spectral",
                      progress=False, final_check=False, **kw)  # fmt: skip
    return out, time.perf_counter() - t0


def main():
    print(header("identify_long", provenance()), flush=True)
    model, _ = case.pair_record.__wrapped__()
    t0 = time.perf_counter()
    res = bj.simulate(model, case.waviness(*case.TRUTH), duration=0.3, transient=0.05,
                      sample_rate=case.RATE, rtol=1e-9, atol=1e-11)  # fmt: skip
    print(f"0.3 s record by the time solve: {time.perf_counter() - t0:.1f} s")
    ch = res.channels()
    clean = {k: np.asarray(ch[k], float) for k in case.CHANNELS}
    sig = noisy(clean, 0)
    one = bj.MeasuredSpectrum.from_signals({k: v[:SEGMENT] for k, v in sig.items()}, case.RATE,
                                           is_complex=False)  # fmt: skip
    welch = bj.MeasuredSpectrum.from_signals(sig, case.RATE, segment=SEGMENT)
    print("\naccuracy (time-solve record, truth 0.8 and 0.5 um)")
    print(f"{'spectrum':>22s} {'segments':>8s} {'err %':>14s} {'s.e. %':>14s} {'z':>12s}")
    for name, meas in (("one 50 ms segment", one), ("Welch of 0.3 s", welch)):
        fit(model, meas)  # compile
        out, _ = fit(model, meas)
        err = 100 * (out.values / case.TRUTH - 1)
        se = 100 * out.standard_errors / case.TRUTH
        z = (out.values - case.TRUTH) / out.standard_errors
        print(
            f"{name:>22s} {meas.averages:8d} {err[0]:7.2f}{err[1]:7.2f} {se[0]:7.2f}"
            f"{se[1]:7.2f} {z[0]:6.2f}{z[1]:6.2f}"
        )

    print("\ncost against the record's length (engine-synthesised records, warm)")
    resp = response(spectral_model(model), case.waviness(*case.TRUTH))
    print(
        f"{'record s':>9s} {'segments':>8s} {'fit s':>7s} {'of it sandwich s':>17s}"
        f" {'err % (0.8, 0.5)':>18s}"
    )
    base = None
    for dur in (0.3, 1.0, 3.0, 10.0):
        n = int(round(dur * case.RATE))
        ts = 0.05 + np.arange(n) / case.RATE
        sig = noisy({k: np.asarray(v, float) for k, v in resp.signals(ts).items()
                     if k in case.CHANNELS}, 1)  # fmt: skip
        meas = bj.MeasuredSpectrum.from_signals(sig, case.RATE, segment=SEGMENT)
        fit(model, meas)  # compile (the shapes change with the segments)
        import bearingjax._identify.identifiability as idf

        spent = []
        orig = idf.welch_sandwich

        def timed(*a, **k):
            t = time.perf_counter()
            r = orig(*a, **k)
            spent.append(time.perf_counter() - t)
            return r

        idf.welch_sandwich = timed
        out, wall = fit(model, meas)
        idf.welch_sandwich = orig
        err = 100 * (out.values / case.TRUTH - 1)
        base = base or wall - sum(spent)
        print(
            f"{dur:9.1f} {meas.averages:8d} {wall:7.2f} {sum(spent):17.2f}"
            f" {err[0]:9.2f}{err[1]:9.2f}"
        )
    print(f"\nthe optimisation alone at 0.3 s: {base:.2f} s")


if __name__ == "__main__":
    main()
