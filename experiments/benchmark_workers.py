"""Two worker processes against one process, on the pair of issue 20, in one run.

A 15-ball angular-contact pair at 20000 rpm, 2 % modal damping, random inner-race (orders
2-20) and ball waviness with oversize, the time solve's default levels (``levels="steady"``:
20 ms records started on the spectral engine's steady state). The engine's
``SpectralModel`` is computed once, up front, and passed as the model (a study computes it
once in the parent otherwise: about 5 s, the same for every row).

Rows, each a ``--samples`` (200) study with the same seed:

- in this process, warm (its first call, which compiles, is reported apart): the baseline;
- 2 workers, pinned (``pin_workers=True``, one CPU each), cold compilation cache (a new
  folder): each worker compiles, both at the same time;
- 2 workers, pinned, the same cache again (warm): each worker reads its programs;
- 2 workers, not pinned, warm cache: the XLA thread pools of both see every CPU;
- 2 workers, no cache (``worker_cache=False``): what the library did before;
- the start alone: ``--start-samples`` (8) with 2 pinned workers on the warm cache, against
  the same 8 in this process.

Speed-up: the baseline's wall time over the row's (target >= 1.8 for the warm pinned row).
Parent CPU: this process's CPU seconds over the row's wall seconds (it only waits). Worker
memory: the largest peak RSS of any worker process so far. Writes
``experiments/out/benchmark_workers.json`` atomically.

Usage: ``python experiments/benchmark_workers.py [--samples 200] [--quick]`` (``--quick``:
32 samples).
"""

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import bearingjax as bj
from bearingjax.io import write_json

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench import finish, header, print_table, provenance  # noqa: E402

OUT = Path(__file__).resolve().parent / "out" / "benchmark_workers.json"
TARGET_SPEEDUP = 1.8


def pair():
    b = bj.BallBearing.from_mm(15, 11.112, 62.0, 0.52 * 11.112, 0.53 * 11.112, 0.12)
    rotor = bj.Rotor(mass=2.0, transverse_inertia=2e-2, polar_inertia=1e-3)
    sp = bj.Spindle.two_bearing(rotor, b, span=0.12, preload=500.0, speed_rpm=20000.0)
    model = bj.prepare(sp, damping=bj.modal_damping(sp, 0.02))
    dist = bj.WavinessDistribution(
        15,
        inner_radial=bj.OrderLaw(tuple(range(2, 21)), "rayleigh", 0.1e-6),
        balls=bj.OrderLaw((2, 3, 4), "rayleigh", 0.1e-6),
        oversize_std=0.1e-6,
    )
    return model, (dist, None)


def study(model, dist, n, **kw):
    """One study: (result, wall s, parent CPU s)."""
    t0, c0 = time.perf_counter(), time.process_time()
    res = bj.monte_carlo(model, dist, n, 0, progress=False, **kw)
    return res, time.perf_counter() - t0, time.process_time() - c0


def worker_rss_mb():
    return resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--start-samples", type=int, default=8)
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    n = 32 if a.quick else a.samples
    prov = provenance()
    print(header("benchmark_workers", prov))
    model, dist = pair()
    t0 = time.perf_counter()
    sm = bj.spectral_model(model)
    engine_s = time.perf_counter() - t0
    first, first_s, _ = study(sm, dist, n)
    base, base_s, base_cpu = study(sm, dist, n)
    rows = [["in this process, warm (baseline)", base_s, base_cpu / base_s, None, 1.0]]
    print(f"  spectral model {engine_s:.1f} s, first call {first_s:.1f} s, warm {base_s:.1f} s")
    same = True
    with tempfile.TemporaryDirectory() as cache:
        for name, kw in (
            ("2 workers, pinned, cold cache", dict(worker_cache=cache)),
            ("2 workers, pinned, warm cache", dict(worker_cache=cache)),
            ("2 workers, not pinned, warm cache", dict(worker_cache=cache, pin_workers=False)),
            ("2 workers, no cache (before)", dict(worker_cache=False)),
        ):
            res, wall, cpu = study(sm, dist, n, workers=2, **kw)
            same &= all(np.array_equal(res.table[k], base.table[k], equal_nan=True)
                        for k in base.table)  # fmt: skip
            rows.append([name, wall, cpu / wall, worker_rss_mb(), base_s / wall])
            print(f"  {name}: {wall:.1f} s", flush=True)
        k = a.start_samples
        _, start_in, _ = study(sm, dist, k)
        _, start_w, start_cpu = study(sm, dist, k, workers=2, worker_cache=cache)
    print()
    print(
        f"{n} samples of the 15-ball pair at 20000 rpm, levels='steady' (20 ms records); "
        f"spectral model {engine_s:.1f} s once, first in-process call {first_s:.1f} s"
    )
    print_table(
        ["run", "wall s", "parent CPU / wall", "worker peak RSS MB", "speed-up"],
        rows,
        ["", ".1f", ".2f", ".0f", ".2f"],
    )
    print(f"\nthe start: {k} samples in 2 pinned workers on the warm cache {start_w:.1f} s, "
          f"in this process {start_in:.1f} s (warm)")  # fmt: skip
    speedup = base_s / rows[2][1]
    ok = speedup >= TARGET_SPEEDUP
    print(f"target: 2 pinned workers on a warm cache >= {TARGET_SPEEDUP}x one process: "
          f"{speedup:.2f}x {'met' if ok else 'NOT met'}; tables bit-identical to the "
          f"in-process run: {same}; load average now {os.getloadavg()}")  # fmt: skip
    write_json(
        OUT,
        {
            "provenance": finish(prov),
            "samples": n,
            "engine_s": engine_s,
            "first_in_process_s": first_s,
            "rows": [
                dict(zip(("run", "wall_s", "parent_cpu_fraction", "worker_rss_mb"), r))
                for r in rows
            ],  # fmt: skip
            "speedup_warm_pinned": speedup,
            "target": TARGET_SPEEDUP,
            "target_met": ok,
            "bit_identical": bool(same),
            "start": {
                "samples": k,
                "workers_s": start_w,
                "in_process_s": start_in,
                "parent_cpu_s": start_cpu,
            },  # fmt: skip
        },
    )


if __name__ == "__main__":
    main()
