"""Type stubs of the compiled core (`crates/rfog-py/src`). Call the public API instead."""

from typing import Any, Dict, List, Optional, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

def compat_deviations(
    kind: str,
    data: npt.NDArray[np.float64],
    rate_hz: float,
    freq: bool,
    ms: List[int],
    overlapping: bool,
) -> Tuple[npt.NDArray[np.uint64], npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def curve(
    data: npt.NDArray[np.float64],
    rate_hz: float,
    kind: str,
    taus: str,
    per_decade: int,
    explicit_s: List[float],
    confidence: float,
    alpha: Optional[int],
    with_terms: bool,
) -> Dict[str, Any]: ...
