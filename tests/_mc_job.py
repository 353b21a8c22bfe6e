"""Monte Carlo job run in a subprocess by tests/test_montecarlo.py (kill-and-resume, devices,
processes). Usage: python tests/_mc_job.py STORE N_SAMPLES [devices|workers] OUT.npz"""

import sys

import numpy as np

import bearingjax as bj
from bearingjax import modal_damping, monte_carlo
from bearingjax._montecarlo.distributions import OrderLaw, WavinessDistribution

SEED, CHUNK = 354, 2
OPTIONS = dict(
    duration=0.005,
    transient=0.004,
    sample_rate=10_000.0,
    lanes=2,
    bands=[(50.0, 1000.0), (1000.0, 5000.0)],
    progress=False,
    levels="record",  # the runner's mechanics, on the cheapest program (no spectral engine)
)


def setup():
    sp = bj.presets.jang_jeong_2004()
    model = bj.prepare(sp, damping=modal_damping(sp, 0.05))
    # Inner race l = 2 (lognormal, wide) and l = Z (Rayleigh): seed 354 draws l = 2 amplitudes
    # 51 um, 0.05 um and 0.03 um (the large one runs too: F_c keeps the balls loaded).
    law = OrderLaw((2, 16), ("lognormal", "rayleigh"), (0.05e-6, 0.2e-6), (2.5, 0.0))
    dist = WavinessDistribution(16, inner_radial=law)
    return model, (dist, None)


def main():
    store, n, mode, out = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
    model, dist = setup()
    kw = dict(OPTIONS)
    if mode == "devices":
        kw["devices"] = 2
        # the same samples through a device mesh too (agrees only to the solver tolerance)
        mesh = monte_carlo(
            model, dist, n, SEED, chunk_size=CHUNK, device_strategy="shard_map", **kw
        )
        np.savez(out.replace(".npz", "_shard_map.npz"), **mesh.table)
    elif mode == "workers":
        kw["workers"] = 2
    res = monte_carlo(
        model, dist, n, SEED, chunk_size=CHUNK, store=None if store == "-" else store, **kw
    )
    np.savez(out, **res.table)


if __name__ == "__main__":
    main()
