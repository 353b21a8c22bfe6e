"""Identification of waviness from measured spectra, one concern a file:

- `measured`: measured spectra and their files (CSV/NPZ, the sample rate as metadata);
- `misfit`: unknowns, the bands around their lines, the misfit and its compiled programs;
- `identifiability`: what the data cannot say (band, noise floor, phases), standard errors;
- `noise`: the noise floor, the lines the model lacks, the likelihood (Rice, Gaussian) and the
  standard errors' sandwich;
- `nuisance`: the shaft speed and the channels' gains fitted beside the unknowns (priors, the
  speed search, the kinematic scaling);
- `optimisers`: Levenberg-Marquardt, optax L-BFGS/Adam, checks of the first evaluation;
- `driver`: `identify`, the driver and its result;
- `posterior`: the fit's likelihood sampled by NUTS (BlackJAX, an extra), curvature-adjusted.
"""

from .driver import IdentificationResult as IdentificationResult
from .driver import Unknown as Unknown
from .driver import identify as identify
from .measured import MeasuredSpectrum as MeasuredSpectrum
from .noise import Exclusions as Exclusions
from .noise import NoiseFloor as NoiseFloor
from .noise import estimate_noise as estimate_noise
from .nuisance import Nuisance as Nuisance
from .posterior import Posterior as Posterior
from .posterior import sample_posterior as sample_posterior
