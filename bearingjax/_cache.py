"""JAX's persistent compilation cache: one home for its folder and settings (the command line,
the Monte Carlo's worker processes and users call these)."""

from __future__ import annotations

import os
from pathlib import Path


def cache_dir() -> Path:
    """The default persistent compilation cache folder: `$BEARINGJAX_CACHE_DIR`, else
    `~/.cache/bearingjax/jax`."""
    env = os.environ.get("BEARINGJAX_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "bearingjax" / "jax"


def enable_compilation_cache(path=None) -> Path:
    """Turn on JAX's persistent compilation cache in `path` (default `cache_dir()`) for every
    compile (no minimum compile time or size), and return the folder.

    A structure (ball count, waviness orders, solver, channel set) compiled once is then read
    back from disk by every later process, a Jupyter kernel restarted, the command line, or the
    Monte Carlo's worker processes, instead of compiled again (tracing still runs). Keys hold
    the program, JAX's version and the XLA flags, so a stale entry is never used. Call it
    before the first compiled call: a program compiled before is not written."""
    import jax

    path = Path(path) if path is not None else cache_dir()
    path.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path


def active_cache() -> str | None:
    """The folder of the persistent compilation cache this process uses, or None."""
    import jax

    return jax.config.jax_compilation_cache_dir or None
