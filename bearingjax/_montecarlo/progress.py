"""Progress of chunked work (a host-side tqdm bar over samples)."""

from .._progress import progress as _progress


def bar(progress, total, initial):
    """Progress over `total` samples (`initial` done before): a tqdm bar on a terminal, plain
    lines elsewhere, None when `progress` is off (see ``bearingjax._progress``)."""
    return _progress("monte_carlo", int(total), "samples", initial=int(initial), enabled=progress)
