"""rfog: scale-factor and noise analysis for resonator fiber optic gyros, in Python.

* :mod:`rfog.allan`: the Allan family (allantools-compatible functions and our richer curve
  with confidence intervals and noise terms), computed by the Rust core.
"""

from . import allan
from ._rfog import __version__

__all__ = ["allan", "__version__"]
