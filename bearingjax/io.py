"""File output of bearingjax: every write is atomic (a temporary file in the same folder,
fsync, rename), so an interrupted run never leaves a truncated file where a good one was."""

from ._io import atomic_write_bytes as atomic_write_bytes
from ._io import save_figure as save_figure
from ._io import write_json as write_json
