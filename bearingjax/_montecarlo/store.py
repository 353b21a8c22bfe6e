"""The resumable store of a Monte Carlo run: one `chunk_NNNNNN.npz` per finished chunk and a
`manifest.json` (store version, arguments, package versions, completed chunks), every file
written atomically, so that a killed run resumes where it stopped and ends bit-identical.
"""

import hashlib
import io
import json
from pathlib import Path

import jax
import numpy as np

from .._io import atomic_write_bytes

STORE_VERSION = 2  # 2: results depend on `lanes` (part of the arguments)
# Versions whose chunks this code reads and extends: the layout of the stored arguments and
# chunks has not changed since version 2 (the package's modules moved, the files did not).
COMPATIBLE_VERSIONS = frozenset({2})


def fingerprint(tree) -> str:
    """SHA-256 of a pytree's structure and array bytes (model or distribution identity)."""
    h = hashlib.sha256()
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    h.update(str(treedef).encode())
    for x in leaves:
        a = np.asarray(x)
        if a.dtype == object:
            h.update(repr(x).encode())
        else:
            h.update(str(a.dtype).encode() + str(a.shape).encode() + a.tobytes())
    return h.hexdigest()


def chunk_path(store, chunk):
    return Path(store) / f"chunk_{chunk:06d}.npz"


def write_chunk(store, chunk, data: dict):
    buf = io.BytesIO()
    np.savez(buf, **data)
    atomic_write_bytes(chunk_path(store, chunk), buf.getvalue())


def read_chunk(store, chunk) -> dict | None:
    p = chunk_path(store, chunk)
    if not p.exists():
        return None
    with np.load(p) as z:
        return {k: z[k] for k in z.files}


def versions():
    import diffrax

    from .. import __version__

    return {
        "bearingjax": __version__,
        "jax": jax.__version__,
        "diffrax": diffrax.__version__,
        "numpy": np.__version__,
    }


def open_store(store, arguments, n_chunks):
    store = Path(store)
    man_path = store / "manifest.json"
    if man_path.exists():
        man = json.loads(man_path.read_text())
        found = man.get("store_version")
        if found not in COMPATIBLE_VERSIONS:
            raise ValueError(
                f"store {store}: written by store version {found} (bearingjax "
                f"{man.get('versions', {}).get('bearingjax', '?')}); this bearingjax reads "
                f"versions {sorted(COMPATIBLE_VERSIONS)}: use a new store directory (or the "
                "bearingjax that wrote it) to resume"
            )
        if man.get("arguments") != arguments:
            diff = sorted(
                k
                for k in set(arguments) | set(man.get("arguments", {}))
                if arguments.get(k) != man.get("arguments", {}).get(k)
            )
            raise ValueError(
                f"store {store}: holds a run with other arguments (differing: {diff}); use a new "
                "store directory or the same arguments to resume"
            )
    else:
        man = {
            "store_version": STORE_VERSION,
            "arguments": arguments,
            "versions": versions(),
            "completed_chunks": [],
        }
    done = sorted(c for c in range(n_chunks) if chunk_path(store, c).exists())
    man["completed_chunks"] = done
    atomic_write_bytes(man_path, json.dumps(man, indent=1).encode())
    return man


def update_manifest(store, done):
    p = Path(store) / "manifest.json"
    man = json.loads(p.read_text())
    man["completed_chunks"] = sorted(done)
    atomic_write_bytes(p, json.dumps(man, indent=1).encode())
