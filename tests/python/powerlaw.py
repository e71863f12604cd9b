"""Power-law noise for the Allan-family tests."""

import numpy as np

#: Power-law exponents of frequency noise, S_y(f) ~ f^alpha, by name.
NOISE_ALPHA = {
    "white_pm": 2,
    "flicker_pm": 1,
    "white_fm": 0,
    "flicker_fm": -1,
    "random_walk_fm": -2,
}


def power_law_frequency(n: int, alpha: int, seed: int) -> np.ndarray:
    """Frequency samples whose spectrum is f^alpha: white Gaussian noise shaped in the Fourier
    domain by f^(alpha/2) (the zero-frequency bin removed), plus an offset of 3 (a bias)."""
    rng = np.random.default_rng(seed)
    spectrum = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n)
    shape = np.zeros_like(f)
    shape[1:] = f[1:] ** (alpha / 2.0)
    y = np.fft.irfft(spectrum * shape, n)
    return 3.0 + y / np.std(y)
