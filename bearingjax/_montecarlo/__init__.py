"""Monte Carlo of random waviness, one concern a file:

- `distributions`: waviness distributions (order laws), sampling, the seed-to-key rule;
- `summary`: what each sample keeps (band levels, Table 3 lines, contact loads);
- `linear`: the same summaries by the first-order frequency-domain path;
- `runner`: the run record, blocks of lanes, chunks, processes, Dask, devices;
- `store`: the resumable per-chunk store and its manifest;
- `result`: the per-sample table, its summary and plots; `statistics`: percentiles and
  exceedance with intervals; `sensitivities`: pathwise derivatives. Progress over samples
  comes from `bearingjax._progress`.
"""

from .distributions import OrderLaw as OrderLaw
from .distributions import WavinessDistribution as WavinessDistribution
from .distributions import sample_key as sample_key
from .distributions import sample_waviness as sample_waviness
from .result import MonteCarloResult as MonteCarloResult
from .result import plot_exceedance as plot_exceedance
from .runner import RunRecord as RunRecord
from .runner import monte_carlo as monte_carlo
from .sensitivities import plot_sensitivity as plot_sensitivity
from .sensitivities import sensitivity as sensitivity
from .statistics import exceedance as exceedance
from .statistics import pass_rate as pass_rate
from .statistics import percentiles as percentiles
