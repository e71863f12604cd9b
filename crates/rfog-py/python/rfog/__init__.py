"""rfog: scale-factor and noise analysis for resonator fiber optic gyros, in Python.

* :mod:`rfog.allan`: the Allan family (allantools-compatible functions and our richer curve
  with confidence intervals and noise terms), computed by the Rust core.
* :func:`load_config`, :func:`saw`, :func:`simulate`, :func:`analyze`: the configuration,
  the sawtooth calculator, the digital twin and the scale-factor analysis on NumPy arrays
  (:class:`ConfigError` for a bad configuration, ``ValueError`` for bad arrays).
* :class:`Run`: a run directory of ``rfog test`` (plan, journal, samples, results).
"""

from . import allan
from ._rfog import __version__
from .run import Run
from .twin import Analysis, Config, ConfigError, Simulation, analyze, load_config, saw, simulate

__all__ = [
    "Analysis",
    "Config",
    "ConfigError",
    "Run",
    "Simulation",
    "__version__",
    "allan",
    "analyze",
    "load_config",
    "saw",
    "simulate",
]
