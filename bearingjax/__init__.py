# ruff: noqa: I001  (imports are grouped in the order the physics flows, not alphabetically)
"""bearingjax: differentiable vibration of rotors on wavy ball bearings (Jang & Jeong 2004).

The public names, in the order the physics flows: precision and result codes; geometry and
Hertz contact; one ball's equilibrium; one bearing on the rotor; the rotor, spindle and its
operating point; waviness and its frequency families; the time solve and the frequency-domain
path; spectra, peaks and bands; measured data and identification; Monte Carlo; linearised
coefficients and the edges (files, other tools). File-writing helpers live in ``bearingjax.io``.
"""

import importlib.metadata

# Precision policy (enables float64 before anything computes) and result codes.
from . import _config as _config
from ._config import PrecisionError as PrecisionError
from ._results import RESULTS as RESULTS
from ._results import SolverError as SolverError
from ._results import code_counts as code_counts
from ._results import code_names as code_names

# Geometry, material, Hertz contact (Table 2, Eq 13).
from ._geometry import BallBearing as BallBearing
from ._geometry import Material as Material
from ._hertz import ellipk_ellipe as ellipk_ellipe
from ._hertz import ellipticity as ellipticity
from ._hertz import hertz_constant as hertz_constant

# One ball's equilibrium (Eqs 9-20).
from ._ball import BallContext as BallContext
from ._ball import BallInputs as BallInputs
from ._ball import BallState as BallState
from ._ball import context_from_bearing as context_from_bearing
from ._ball import solve_balls as solve_balls
from ._ball import solve_balls_optimistix as solve_balls_optimistix

# One bearing on the rotor: Eq 10, Eqs 21-22, the preload.
from ._bearing import ContactPerturbation as ContactPerturbation
from ._bearing import ball_inputs as ball_inputs
from ._bearing import preload_offset as preload_offset
from ._bearing import rotor_load as rotor_load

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
from ._solvers import get_solver as get_solver
from ._dynamics import AliasingWarning as AliasingWarning
from ._dynamics import RotorModel as RotorModel
from ._dynamics import SimulationResult as SimulationResult
from ._dynamics import bearing_loads_at as bearing_loads_at
from ._dynamics import prepare as prepare
from ._dynamics import simulate as simulate
from ._dynamics import vector_field as vector_field
from ._linear import LinearModel as LinearModel
from ._linear import LinearResponse as LinearResponse
from ._linear import LineSpectrum as LineSpectrum
from ._linear import linear_response as linear_response
from ._linear import linearise as linearise

# Spectra (one jnp core), peaks and labels, band levels.
from ._spectrum import Band as Band
from ._spectrum import Spectrum as Spectrum
from ._spectrum import amplitude_core as amplitude_core
from ._spectrum import amplitude_spectrum as amplitude_spectrum
from ._spectrum import band_rms as band_rms
from ._spectrum import iso15242_bands as iso15242_bands
from ._spectrum import spectrum_core as spectrum_core
from ._peaks import Peak as Peak
from ._peaks import candidate_lines as candidate_lines
from ._peaks import find_peaks as find_peaks
from ._peaks import label_peaks as label_peaks
from ._peaks import labelled_peaks as labelled_peaks
from ._peaks import line_contexts as line_contexts
from ._peaks import peak_table as peak_table
from ._peaks import plot_spectrum as plot_spectrum

# Measured data and identification.
from ._formats import ChannelMap as ChannelMap
from ._formats import MeasuredSignals as MeasuredSignals
from ._formats import convert_quantity as convert_quantity
from ._formats import read_measured as read_measured
from ._formats import rotor_signal as rotor_signal
from ._identify import IdentificationResult as IdentificationResult
from ._identify import MeasuredSpectrum as MeasuredSpectrum
from ._identify import Unknown as Unknown
from ._identify import identify as identify

# Monte Carlo of random waviness.
from ._distributions import OrderLaw as OrderLaw
from ._distributions import WavinessDistribution as WavinessDistribution
from ._distributions import sample_key as sample_key
from ._distributions import sample_waviness as sample_waviness
from ._mc_statistics import exceedance as exceedance
from ._mc_statistics import percentiles as percentiles
from ._montecarlo import MonteCarloResult as MonteCarloResult
from ._montecarlo import modal_damping as modal_damping
from ._montecarlo import monte_carlo as monte_carlo
from ._montecarlo import plot_exceedance as plot_exceedance
from ._montecarlo import plot_sensitivity as plot_sensitivity
from ._montecarlo import sensitivity as sensitivity

# Linearised coefficients, configuration files, exports (ROSS is imported only when called).
from ._coefficients import BearingCoefficients as BearingCoefficients
from ._coefficients import bearing_coefficients as bearing_coefficients
from ._files import ConfigError as ConfigError
from ._files import Study as Study
from ._files import load_config as load_config
from ._files import save_config as save_config
from ._files import to_toml as to_toml
from ._ross import to_ross as to_ross

from . import io as io
from . import presets as presets

try:
    __version__ = importlib.metadata.version("bearingjax")
except importlib.metadata.PackageNotFoundError:  # pragma: no cover
    __version__ = "0.0.0"
