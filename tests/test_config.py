"""Process-wide settings made on import: float64 and the XLA:CPU scheduler (bearingjax/_config.py).
Each case runs in a fresh interpreter, since both are fixed when JAX starts."""

import os
import subprocess
import sys

import pytest

PROBE = (
    "import os, jax, bearingjax as bj\n"
    "import jax.numpy as jnp\n"
    "print(bj._config.XLA_CPU_TUNING)\n"
    "print(os.environ.get('XLA_FLAGS', ''))\n"
    "print(jnp.zeros(()).dtype)\n"
)


def _run(code, **env):
    full = {
        k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "BEARINGJAX_XLA_CPU_TUNING")
    }
    full.update(env)
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=full, timeout=300
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout.splitlines()


FLAG = "--xla_cpu_enable_concurrency_optimized_scheduler=false"


@pytest.mark.parametrize(
    "env, status, flags",
    [
        ({}, "applied", FLAG),
        ({"BEARINGJAX_XLA_CPU_TUNING": "0"}, "off (BEARINGJAX_XLA_CPU_TUNING=0)", ""),
        (
            {"XLA_FLAGS": "--xla_cpu_enable_concurrency_optimized_scheduler=true"},
            "left to XLA_FLAGS (set by the user)",
            "--xla_cpu_enable_concurrency_optimized_scheduler=true",
        ),
        (
            {"XLA_FLAGS": "--xla_force_host_platform_device_count=2"},
            "applied",
            f"--xla_force_host_platform_device_count=2 {FLAG}",
        ),
    ],
)
def test_xla_cpu_scheduler_flag(env, status, flags):
    got_status, got_flags, dtype = _run(PROBE, **env)
    assert (got_status, got_flags, dtype) == (status, flags, "float64")


def test_xla_cpu_flag_not_applied_after_jax_started():
    # JAX reads XLA_FLAGS once, when its backend starts: too late to change, and said so.
    code = "import jax.numpy as jnp\njnp.ones(1).block_until_ready()\n" + PROBE
    status, flags, dtype = _run(code)
    assert status == "not applied (JAX had already started its backends)"
    assert flags == "" and dtype == "float64"


@pytest.mark.slow
def test_xla_cpu_flag_changes_no_bit_of_a_simulation():
    # The scheduler orders the kernels, it does not change them: case 1 bit for bit.
    code = (
        "import hashlib, numpy as np, bearingjax as bj\n"
        "m = bj.prepare(bj.presets.jang_jeong_2004())\n"
        "r = bj.simulate(m, bj.presets.jang_jeong_2004_case(1), duration=0.005, transient=0.0)\n"
        "print(hashlib.sha1(np.asarray(r.loads).tobytes()).hexdigest())\n"
    )
    assert _run(code) == _run(code, BEARINGJAX_XLA_CPU_TUNING="0")
