"""Monte Carlo job run in a subprocess by tests/test_montecarlo.py (kill-and-resume, devices,
processes). Usage: python tests/_mc_job.py STORE N_SAMPLES [devices|workers] OUT.npz"""

import sys

import numpy as np

import bearingjax as bj
from bearingjax._distributions import OrderLaw, WavinessDistribution
from bearingjax._montecarlo import modal_damping, monte_carlo

SEED, CHUNK = 77, 2
OPTIONS = dict(
    duration=0.005,
    transient=0.004,
    sample_rate=10_000.0,
    bands=[(50.0, 1000.0), (1000.0, 5000.0)],
    progress=False,
)


def setup():
    sp = bj.presets.jang_jeong_2004()
    model = bj.prepare(sp, damping=modal_damping(sp, 0.05))
    dist = WavinessDistribution(16, inner_radial=OrderLaw((16,), "lognormal", 0.1e-6, 2.0))
    return model, (dist, None)


def main():
    store, n, mode, out = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
    model, dist = setup()
    kw = dict(OPTIONS)
    if mode == "devices":
        kw["devices"] = 2
    elif mode == "workers":
        kw["workers"] = 2
    res = monte_carlo(
        model, dist, n, SEED, chunk_size=CHUNK, store=None if store == "-" else store, **kw
    )
    np.savez(out, **res.table)


if __name__ == "__main__":
    main()
