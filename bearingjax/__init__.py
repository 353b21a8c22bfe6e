# ruff: noqa: I001  (imports are grouped in the order the physics flows, not alphabetically)
"""bearingjax: differentiable vibration of rotors on wavy ball bearings (Jang & Jeong 2004).

The public names, in the order the physics flows: precision and result codes; geometry and
Hertz contact; one ball's equilibrium; one bearing on the rotor; the rotor, spindle and its
operating point; waviness and its frequency families; the time solve and the frequency-domain
path; spectra, peaks and bands; measured data and identification; Monte Carlo; linearised
coefficients and the edges (files, other tools). File-writing helpers live in `bearingjax.io`.
"""

import importlib.metadata as _metadata

# Precision policy (enables float64 before anything computes) and result codes.
from . import _config as _config
from ._config import PrecisionError as PrecisionError
from ._cache import enable_compilation_cache as enable_compilation_cache
from ._results import RESULTS as RESULTS
from ._results import SolverError as SolverError
from ._results import code_counts as code_counts
from ._results import code_names as code_names

# Geometry and material (Table 2).
from ._geometry import BallBearing as BallBearing
from ._geometry import Material as Material

# The rotor and spindle (Eq 23 linearised), their operating point.
from ._rotor import ARRANGEMENTS as ARRANGEMENTS
from ._rotor import NaturalMode as NaturalMode
from ._rotor import Rotor as Rotor
from ._rotor import Spindle as Spindle
from ._rotor import bearing_loads as bearing_loads
from ._rotor import bearing_stiffness as bearing_stiffness
from ._rotor import campbell as campbell
from ._rotor import natural_frequencies as natural_frequencies
from ._rotor import rotor_stiffness as rotor_stiffness
from ._housing import Housing as Housing
from ._loads import PointLoad as PointLoad
from ._loads import Unbalance as Unbalance
from ._loads import gravity as gravity
from ._operating_point import OperatingPoint as OperatingPoint
from ._operating_point import operating_point as operating_point
from ._operating_point import spindle_operating_point as spindle_operating_point

# Waviness (Eqs 1-6) and its frequency families (Tables 3-6).
from ._waviness import BallWaviness as BallWaviness
from ._waviness import RaceWaviness as RaceWaviness
from ._waviness import Waviness as Waviness
from ._waviness import paper_phase_convention as paper_phase_convention
from ._frequencies import SpectralLine as SpectralLine
from ._frequencies import classic_frequencies as classic_frequencies
from ._frequencies import principal_lines as principal_lines
from ._frequencies import sideband_lines as sideband_lines
from ._frequencies import table6_lines as table6_lines

# The time solve (Diffrax) and, beside it, the first-order frequency-domain path.
from ._solvers import RKF45 as RKF45
from ._dynamics import AliasingWarning as AliasingWarning
from ._model import RotorModel as RotorModel
from ._dynamics import SimulationResult as SimulationResult
from ._model import prepare as prepare
from ._model import modal_damping as modal_damping
from ._dynamics import simulate as simulate
from ._line_table import ChannelLine as ChannelLine
from ._line_table import LineRemainder as LineRemainder
from ._linear import LinearModel as LinearModel
from ._linear import LinearResponse as LinearResponse
from ._linear import LineSpectrum as LineSpectrum
from ._linear import linear_response as linear_response
from ._linear import linearise as linearise
from ._spectral import SpectralModel as SpectralModel
from ._spectral import spectral_model as spectral_model
from ._spectral import spectral_response as spectral_response

# Spectra (one jnp core), peaks and labels, band levels.
from ._spectrum import Band as Band
from ._spectrum import Spectrum as Spectrum
from ._spectrum import amplitude_spectrum as amplitude_spectrum
from ._spectrum import band_rms as band_rms
from ._spectrum import iso15242_bands as iso15242_bands
from ._peaks import Peak as Peak
from ._frequencies import candidate_lines as candidate_lines
from ._peaks import find_peaks as find_peaks
from ._peaks import label_peaks as label_peaks
from ._peaks import labelled_peaks as labelled_peaks
from ._frequencies import line_contexts as line_contexts
from ._peaks import peak_table as peak_table
from ._peaks import plot_spectrum as plot_spectrum

# Measured data and identification.
from ._readers import ChannelMap as ChannelMap
from ._readers import MeasuredSignals as MeasuredSignals
from ._readers import convert_quantity as convert_quantity
from ._readers import read_measured as read_measured
from ._readers import rotor_signal as rotor_signal
from ._identify import IdentificationResult as IdentificationResult
from ._identify import MeasuredSpectrum as MeasuredSpectrum
from ._identify import Unknown as Unknown
from ._identify import identify as identify
from ._identify import Exclusions as Exclusions
from ._identify import NoiseFloor as NoiseFloor
from ._identify import estimate_noise as estimate_noise
from ._identify import Nuisance as Nuisance
from ._identify import Posterior as Posterior
from ._identify import sample_posterior as sample_posterior

# Monte Carlo of random waviness.
from ._montecarlo import OrderLaw as OrderLaw
from ._montecarlo import WavinessDistribution as WavinessDistribution
from ._montecarlo import sample_key as sample_key
from ._montecarlo import sample_waviness as sample_waviness
from ._montecarlo import exceedance as exceedance
from ._montecarlo import pass_rate as pass_rate
from ._montecarlo import percentiles as percentiles
from ._montecarlo import MonteCarloResult as MonteCarloResult
from ._montecarlo import monte_carlo as monte_carlo
from ._montecarlo import plot_exceedance as plot_exceedance
from ._montecarlo import plot_sensitivity as plot_sensitivity
from ._montecarlo import sensitivity as sensitivity

# Linearised coefficients, configuration files, exports (ROSS is imported only when called).
from ._coefficients import BearingCoefficients as BearingCoefficients
from ._coefficients import bearing_coefficients as bearing_coefficients
from ._study import ConfigError as ConfigError
from ._study import Study as Study
from ._study import load_config as load_config
from ._study_toml import save_config as save_config
from ._study_toml import to_toml as to_toml
from ._ross import to_ross as to_ross

from . import io as io
from . import presets as presets

from . import internal as internal

# Names that moved to bearingjax.internal (ball-level and solver pieces): still reachable from
# the top level, with a DeprecationWarning naming the new home.
_MOVED_TO_INTERNAL = frozenset(
    (
        "BallContext",
        "BallInputs",
        "BallState",
        "context_from_bearing",
        "solve_balls",
        "solve_balls_optimistix",
        "ContactPerturbation",
        "ball_inputs",
        "preload_offset",
        "rotor_load",
        "ellipk_ellipe",
        "ellipticity",
        "hertz_constant",
        "bearing_loads_at",
        "vector_field",
        "amplitude_core",
        "spectrum_core",
        "get_solver",
    )
)


def __getattr__(name):
    if name in _MOVED_TO_INTERNAL:
        import warnings

        warnings.warn(
            f"bearingjax.{name} moved to bearingjax.internal.{name} (the top level holds the "
            "user API); import it from there",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(internal, name)
    raise AttributeError(f"module 'bearingjax' has no attribute {name!r}")


try:
    __version__ = _metadata.version("bearingjax")
except _metadata.PackageNotFoundError:  # pragma: no cover
    __version__ = "0.0.0"
