"""The NUTS posterior of an identification (issue 18): cost, and coverage beside Gauss-Newton.

The case of `tests/test_identify_sensor.py` (the 15-ball pair at 20000 rpm, radial waviness of
order 16 inner and 14 outer on bearing 0, a 50 ms time-solve record with sensor noise on three
channels, one of them noise alone). Each record is fitted by the spectral engine from 40-60 %
off, then sampled by `bj.sample_posterior` (2 chains x (warm-up + draws)). Prints the cost of a
posterior (cold: compilation, and warm) against the fit's in the same process, and over
`--records` records of 10-40 dB the coverage of the 95 % intervals: Gauss-Newton (sandwich),
the posterior curvature-adjusted to the sandwich (the default), and the raw composite posterior
(bins taken as independent), in all records and in the fainter half.

    python experiments/identify_posterior.py [--records 150] [--draws 300] [--warmup 200]
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from _bench import header, print_table, provenance

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import test_identify_sensor as case  # noqa: E402  (the test's record, noise and unknowns)

import bearingjax as bj  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--records", type=int, default=150)
    ap.add_argument("--draws", type=int, default=300)
    ap.add_argument("--warmup", type=int, default=200)
    args = ap.parse_args()
    print(header("identify_posterior", provenance()), flush=True)
    model, clean = case.pair_record.__wrapped__()
    start = case.waviness(*case.START)
    meas = case.sensor(clean, 0)
    rows = []
    for label in ("cold", "warm"):
        t0 = time.perf_counter()
        fit = bj.identify(model, meas, case.UNKNOWNS, start, **case.FIT)
        t_fit = time.perf_counter() - t0
        t0 = time.perf_counter()
        post = bj.sample_posterior(fit, draws=500, warmup=300, chains=4, progress=False)
        rows.append([f"{label}: fit", t_fit])
        rows.append([f"{label}: posterior (4 chains x 800)", time.perf_counter() - t0])
    print_table(["step", "seconds"], rows, ["", ".2f"], ratio=("x warm fit", 1, 2))
    print(post.table())

    rng = np.random.default_rng(11)
    hit = {"Gauss-Newton": [], "posterior (adjusted)": [], "posterior (raw)": []}
    snr, held, t0 = [], 0, time.perf_counter()
    for i in range(args.records):
        db = rng.uniform(10, 40)
        scale = 10 ** ((37 - db) / 20)
        fit = bj.identify(model, case.sensor(clean, 9000 + i, scale), case.UNKNOWNS, start,
                          **case.FIT)  # fmt: skip
        if not fit.identifiable.all():
            held += 1
            continue
        p = bj.sample_posterior(fit, draws=args.draws, warmup=args.warmup, chains=2, seed=i,
                                progress=False)  # fmt: skip
        lo, hi = p.interval().T
        q = np.exp(np.quantile(p.raw.reshape(-1, 2), [0.025, 0.975], axis=0))
        hit["Gauss-Newton"] += list(np.abs(fit.values - case.TRUTH) < 1.96 * fit.standard_errors)
        hit["posterior (adjusted)"] += list((lo <= case.TRUTH) & (case.TRUTH <= hi))
        hit["posterior (raw)"] += list((q[0] <= case.TRUTH) & (case.TRUTH <= q[1]))
        snr += [db, db]
        if (i + 1) % 25 == 0:
            print(f"  {i + 1}/{args.records} records, {time.perf_counter() - t0:.0f} s", flush=True)
    snr = np.array(snr)
    faint = snr < np.median(snr)
    print(f"\n{len(snr)} intervals ({held} records held under the floor), "
          f"{time.perf_counter() - t0:.0f} s")  # fmt: skip
    print_table(["95 % intervals", "coverage", "fainter half", "stronger half"],
                [[k, np.mean(v), np.mean(np.array(v)[faint]), np.mean(np.array(v)[~faint])]
                 for k, v in hit.items()], ["", ".3f", ".3f", ".3f"])  # fmt: skip


if __name__ == "__main__":
    main()
