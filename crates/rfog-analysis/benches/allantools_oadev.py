#!/usr/bin/env python3
"""The Python reference on the benchmark's task: allantools.oadev of 1e7 white-noise samples
(offset 1e4) at octave taus, best of three, and the peak memory it added.

    pip install allantools numpy
    python3 crates/rfog-analysis/benches/allantools_oadev.py
"""
import resource
import time

import allantools as at
import numpy as np

n = 10_000_000
y = 1e4 + np.random.default_rng(1).standard_normal(n)
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
best = float("inf")
for _ in range(3):
    t = time.perf_counter()
    taus, dev, _, _ = at.oadev(y, rate=100.0, data_type="freq", taus="octave")
    best = min(best, time.perf_counter() - t)
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(f"allantools {at.__version__} oadev, {n} samples, {len(taus)} octave taus: {best:.3f} s, "
      f"peak RSS +{(peak - before) / 1024:.0f} MB over the input")
