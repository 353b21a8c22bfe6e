"""Progress of chunked work (a host-side tqdm bar over samples)."""

import os


def bar(progress, total, initial):
    if not progress:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    return tqdm(
        total=int(total),
        initial=int(initial),
        unit="sample",
        desc="monte_carlo",
        disable=os.environ.get("BEARINGJAX_NO_PROGRESS") == "1",
    )
