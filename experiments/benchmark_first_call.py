"""The first call of each structure, cold and warm, in fresh processes, in one run.

What a user waits for when a new Python process (a notebook kernel, a script, a worker)
calls a function the first time. Each task runs in its own new process, twice:

- **cold**: a new, empty persistent compilation cache: JAX traces and XLA compiles every
  program the call needs;
- **warm**: the same cache again (``bj.enable_compilation_cache(folder)``, what the command
  line does by default): JAX traces, XLA's programs are read from disk.

Tasks (the README's examples, at small sizes): ``simulate`` (the paper's case 1, 0.05 s),
``identify`` (the README's two-unknown twin by the time solve; the twin's own simulation is
made before the clock starts), ``monte_carlo`` by the time solve (4 samples, the default
steady levels: the spectral engine, then 20 ms records), by the spectral engine and by the
first-order path (4 samples each), on the paper's spindle with 2 % modal damping.

The import of bearingjax is timed apart. Ratio: cold over warm. Writes
``experiments/out/benchmark_first_call.json`` atomically.

Usage: ``python experiments/benchmark_first_call.py [--tasks simulate,identify,...]``.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench import finish, header, print_table, provenance  # noqa: E402

from bearingjax.io import write_json  # noqa: E402

OUT = Path(__file__).resolve().parent / "out" / "benchmark_first_call.json"
TASKS = ("simulate", "identify", "mc_time", "mc_spectral", "mc_linear")

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import numpy as np
import jax
import bearingjax as bj
bj.enable_compilation_cache(sys.argv[2])
import_s = time.perf_counter() - t0
task = sys.argv[1]
spindle = bj.presets.jang_jeong_2004()
case1 = bj.presets.jang_jeong_2004_case(1)
if task == "simulate":
    def call():
        r = bj.simulate(bj.prepare(spindle), case1, duration=0.05)
        return r.q
elif task == "identify":
    model = bj.prepare(spindle)
    sim = bj.simulate(model, case1, duration=0.03, transient=0.01, sample_rate=10_000)
    sig = {k: np.asarray(sim.channels()[k]) for k in ("Fz[0]", "Fx[0]", "Fz[1]", "Fx[1]")}
    measured = bj.MeasuredSpectrum.from_signals(sig, sample_rate=10_000, is_complex=False)
    unknowns = [bj.Unknown(0, "balls", 2), bj.Unknown(1, "inner_radial", 16)]
    def call():
        fit = bj.identify(model, measured, unknowns, template=case1,
                          initial=[1.5e-6, 0.5e-6], transient=0.01, progress=False)
        return fit.values
else:
    model = bj.prepare(spindle, damping=bj.modal_damping(spindle, 0.02))
    dist = bj.WavinessDistribution(
        16, inner_radial=bj.OrderLaw((15, 16, 17), "rayleigh", 0.1e-6),
        balls=bj.OrderLaw((2, 4), "rayleigh", 0.1e-6))
    method = task.removeprefix("mc_")
    def call():
        r = bj.monte_carlo(model, (dist, dist), 4, 0, method=method, progress=False)
        return r.table["result"]
t1 = time.perf_counter()
jax.block_until_ready(call())
print(json.dumps({"import_s": import_s, "call_s": time.perf_counter() - t1}))
"""


def run(task, cache):
    env = dict(os.environ, BEARINGJAX_NO_PROGRESS="1")
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    p = subprocess.run(
        [sys.executable, "-c", CHILD, task, cache], capture_output=True, text=True, env=env
    )
    if p.returncode != 0:
        raise RuntimeError(f"{task}: {p.stderr[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", default=",".join(TASKS))
    a = ap.parse_args()
    prov = provenance()
    print(header("benchmark_first_call", prov))
    rows, out = [], {}
    for task in a.tasks.split(","):
        with tempfile.TemporaryDirectory() as cache:
            cold = run(task, cache)
            warm = run(task, cache)
        out[task] = {"cold": cold, "warm": warm}
        rows.append([task, cold["import_s"], cold["call_s"], warm["call_s"],
                     cold["call_s"] / warm["call_s"]])  # fmt: skip
        print(f"  {task}: cold {cold['call_s']:.1f} s, warm {warm['call_s']:.1f} s", flush=True)
    print()
    print_table(
        ["first call of", "import s", "cold s", "warm s", "cold / warm"],
        rows,
        ["", ".1f", ".1f", ".1f", ".1f"],
    )
    write_json(OUT, {"provenance": finish(prov), "tasks": out})


if __name__ == "__main__":
    main()
