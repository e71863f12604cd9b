"""rfog: scale-factor and noise analysis for resonator fiber optic gyros, in Python.

* :mod:`rfog.allan`: the Allan family (allantools-compatible functions and our richer curve
  with confidence intervals and noise terms), computed by the Rust core.
* :func:`load_config`, :func:`simulate`, :func:`analyze`: the configuration, the digital twin
  and the scale-factor analysis on NumPy arrays (:class:`ConfigError` for a bad
  configuration, ``ValueError`` for bad arrays).
"""

from . import allan
from ._rfog import __version__
from .twin import Analysis, Config, ConfigError, Simulation, analyze, load_config, simulate

__all__ = [
    "Analysis",
    "Config",
    "ConfigError",
    "Simulation",
    "__version__",
    "allan",
    "analyze",
    "load_config",
    "simulate",
]
