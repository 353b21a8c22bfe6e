import os
from pathlib import Path

import jax
import pytest

import bearingjax  # noqa: F401  (enables float64)

jax.config.update("jax_numpy_dtype_promotion", "strict")

# XLA compilation is most of the suite's time (the statics programs take 5-7 s each to compile,
# a simulation 10-20 s), and each test file clears the in-memory caches (below), so the same
# programs are compiled again by the next file and by the other xdist worker. JAX's persistent
# compilation cache keeps them on disk (keyed by the program, JAX version and flags, so a stale
# entry is never reused): a program is compiled once per run on a cold cache, and a rerun after
# a change compiles only what changed. Tracing is not cached, so trace-count guards still see
# every trace. BEARINGJAX_TEST_COMPILATION_CACHE=off disables it; =DIR moves it.
_cache = os.environ.get(
    "BEARINGJAX_TEST_COMPILATION_CACHE",
    str(Path(__file__).resolve().parent.parent / ".pytest_cache" / "jax-compilation-cache"),
)
if _cache != "off":
    jax.config.update("jax_compilation_cache_dir", _cache)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    # The subprocesses (notebook kernels, the Monte Carlo jobs of test_montecarlo, the README
    # snippets) share it: JAX reads these options from the environment. A child whose XLA
    # flags differ gets other keys, so nothing compiled under one flag set serves another.
    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", _cache)
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.2")
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "0")


@pytest.fixture(scope="session")
def paper_bearing():
    return bearingjax.presets.jang_jeong_2004_bearing()


@pytest.fixture(scope="session")
def paper_spindle():
    return bearingjax.presets.jang_jeong_2004()


@pytest.fixture(autouse=True, scope="module")
def _free_compiled_programs():
    """Drop compiled programs after each test file: a long session otherwise holds every
    executable it ever compiled (several GB)."""
    yield
    jax.clear_caches()
