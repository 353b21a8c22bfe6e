"""Monte Carlo cost at the size of issue 10, in one run, with targets:

- the paper's spindle (``bj.presets.jang_jeong_2004()``, 10 kN, 10000 rpm) with 2 % modal
  damping; 20 random orders per component on both bearings (inner and outer race radial:
  power law over orders 2-40 by twos / 3-41; balls: orders 2-21; oversize 0.1 um std);
- records of ``--duration`` (0.1 s) after a discarded ``--transient`` (0.02 s, several time
  constants of the slowest damped mode), 25 kHz (ball order 20 at 10.4 kHz stays below
  Nyquist), ISO 15242 bands;
- (a) one sample alone (no vmap): first call (trace + compile + run) and a warm call;
- (b) a vmapped block of ``--lanes`` (8) samples: per-sample cost against (a) (target <= 0.3;
  on a CPU the lanes step together and every per-sample branch becomes a select, so (c) and
  (d) use the library's default, one lane without vmap);
- (c) the same samples in this process (warm) and in 2 spawned worker processes (each traces
  and compiles first, in parallel): steady throughput ratio with the compile time of (b)
  taken off (target >= 1.8), and the raw times;
- (d) ``--samples`` (1000) in ``--workers`` processes, including every compilation: total wall
  time (target < 300 s);
- memory: peak RSS growth of one in-process chunk per sample, and the bytes kept per sample;
- the frequency-domain path (``method="linear"``) per sample, if the library has it.

Only summaries are kept per sample (never the time series). Timings are wall seconds on this
machine; the load average is printed (other jobs inflate them). Writes
``experiments/out/benchmark_monte_carlo.json`` atomically.

Usage: ``python experiments/benchmark_monte_carlo.py [--samples 1000] [--duration 0.1]
[--quick]`` (``--quick``: 16 samples of 0.01 s, to check the script).
"""

import argparse
import inspect
import resource
import sys
from pathlib import Path

import numpy as np

import bearingjax as bj
from bearingjax.io import write_json

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench import clock, finish, header, provenance  # noqa: E402

OUT = Path(__file__).resolve().parent / "out" / "benchmark_monte_carlo.json"
TARGET_BATCH_FRACTION = 0.3
TARGET_TWO_PROCESS_SPEEDUP = 1.8
TARGET_TOTAL_S = 300.0


def distribution(z=16):
    return bj.WavinessDistribution(
        z,
        inner_radial=bj.OrderLaw.power_law(tuple(range(2, 42, 2)), 1.0, 0.1e-6),
        outer_radial=bj.OrderLaw.power_law(tuple(range(3, 43, 2)), 1.0, 0.1e-6),
        balls=bj.OrderLaw.power_law(tuple(range(2, 22)), 1.0, 0.05e-6),
        oversize_std=0.1e-6,
    )


def rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--duration", type=float, default=0.1)
    ap.add_argument("--transient", type=float, default=0.02)
    ap.add_argument("--lanes", type=int, default=8, help="vmap width of the (b) block")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--compare", type=int, default=16, help="samples for the 1 vs 2 processes")
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    if a.quick:
        a.samples, a.duration, a.transient, a.compare = 16, 0.01, 0.005, 8
    prov = provenance()
    print(header("benchmark_monte_carlo", prov), flush=True)
    sp = bj.presets.jang_jeong_2004()
    model = bj.prepare(sp, damping=bj.modal_damping(sp, 0.02))
    d = distribution()
    dist = (d, d)
    kw = dict(
        duration=a.duration,
        transient=a.transient,
        sample_rate=25_000.0,
        progress=False,
        chunk_size=a.lanes,
    )  # (c), (d): the library's default lanes (1 on a CPU: no vmap)
    rows, out = [], {"arguments": vars(a)}

    # (a) one sample alone
    w = tuple(bj.sample_waviness(x, bj.sample_key(0, 0)) for x in dist)
    sim = dict(duration=a.duration, transient=a.transient, sample_rate=25_000.0)
    _, single_first, _ = clock(lambda: bj.simulate(model, w, **sim))
    r, single, _ = clock(lambda: bj.simulate(model, w, **sim))
    rows.append(("(a) one sample, no vmap", single_first, single, int(r.steps), "", ""))

    # (b) one vmapped block of `lanes` samples, in this process
    rss0 = rss_mb()
    _, block_first, _ = clock(lambda: bj.monte_carlo(model, dist, a.lanes, 1, lanes=a.lanes, **kw))
    rss_chunk = rss_mb() - rss0
    res, t, _ = clock(lambda: bj.monte_carlo(model, dist, a.lanes, 2, lanes=a.lanes, **kw))
    per = t / a.lanes
    frac = per / single
    rows.append(
        (
            f"(b) vmapped block of {a.lanes}, per sample",
            block_first,
            per,
            float(np.mean(res.table["steps"])),
            f"{frac:.2f}x (a)",
            "ok" if frac <= TARGET_BATCH_FRACTION else f"MISSED (<= {TARGET_BATCH_FRACTION})",
        )
    )

    # (c) one vs two worker processes on the same samples. One process: this one, warm. Two:
    # spawned processes that each trace and compile first (in parallel), so the steady
    # throughput ratio is ``one / (two - compile)`` with `compile` from (b).
    compile_s = single_first - single  # the one-lane program of the default lanes on a CPU
    _, one, _ = clock(lambda: bj.monte_carlo(model, dist, a.compare, 3, **kw))
    _, two, _ = clock(lambda: bj.monte_carlo(model, dist, a.compare, 3, workers=2, **kw))
    speedup = one / max(two - compile_s, 1e-9)
    rows.append((f"(c) {a.compare} samples, 1 process (warm)", one, one / a.compare, "", "", ""))
    rows.append(
        (
            f"(c) {a.compare} samples, 2 processes (+compile)",
            two,
            two / a.compare,
            "",
            f"{speedup:.2f}x throughput (compile {compile_s:.0f} s apart)",
            "ok" if speedup >= TARGET_TWO_PROCESS_SPEEDUP else "MISSED (>= 1.8x)",
        )
    )

    # (d) the run: `samples` in `workers` processes, compilation included
    big, total, _ = clock(
        lambda: bj.monte_carlo(model, dist, a.samples, 4, workers=a.workers, **kw)
    )
    rows.append(
        (
            f"(d) {a.samples} samples, {a.workers} processes, total",
            total,
            total / a.samples,
            float(np.mean(big.table["steps"])),
            f"{big.failures['count']} failed",
            "ok" if total < TARGET_TOTAL_S else f"MISSED (< {TARGET_TOTAL_S:.0f} s)",
        )
    )
    kept = sum(v.nbytes for v in big.table.values()) / a.samples

    # the frequency-domain path, where the library has it
    if "method" in inspect.signature(bj.monte_carlo).parameters:
        lkw = dict(kw, lanes=1000, chunk_size=1000)
        _, lin_first, _ = clock(
            lambda: bj.monte_carlo(model, dist, 1000, 5, method="linear", **lkw)
        )
        _, t, _ = clock(lambda: bj.monte_carlo(model, dist, 1000, 6, method="linear", **lkw))
        lin = t / 1000
        rows.append(("frequency-domain path, per sample (1000)", lin_first, lin, 0, "", ""))

    out["rows"] = rows
    out["memory"] = {"chunk_rss_growth_mb": rss_chunk, "bytes_kept_per_sample": kept}
    out["provenance"] = prov = finish(prov)
    print(
        f"load average before {prov['load_average_start'][0]:.1f}, "
        f"after {prov['load_average_end'][0]:.1f}"
    )
    print(f"{'what':48s} {'first/total s':>13s} {'per sample s':>12s} {'steps':>7s}  ratio")
    for name, f, p, s, ratio, verdict in rows:
        st = f"{s:7.0f}" if s != "" else " " * 7
        print(f"{name:48s} {f:13.2f} {p:12.4f} {st}  {ratio} {verdict}")
    print(
        f"memory: peak RSS growth over the first in-process block (compile included) "
        f"{rss_chunk:.0f} MB, {rss_chunk / a.lanes:.0f} MB per lane; kept per sample "
        f"{kept:.0f} bytes ({len(big.table)} columns); the time series are never kept"
    )
    write_json(OUT, out)


if __name__ == "__main__":
    main()
