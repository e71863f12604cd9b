"""Benchmark: overlapping Allan deviation of 1e7 rate samples at octave taus, rfog.allan
against allantools in the same process, side by side; then the peak memory each adds, each
in a fresh process.

    python tests/python/bench_allan.py [--samples N] [--repeat R]
"""

import argparse
import resource
import subprocess
import sys
import time

import numpy as np


def data(n: int) -> np.ndarray:
    """White rate noise of 0.01 per sample on a bias of 3, built in place (one array)."""
    y = np.random.default_rng(1).standard_normal(n)
    y *= 0.01
    y += 3.0
    return y


def best_time(f, repeat: int) -> tuple:
    """Best wall time and best CPU time (all threads) of `repeat` calls, s: on a loaded
    machine the CPU time is the steadier of the two."""
    wall = cpu = float("inf")
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        f()
        wall = min(wall, time.perf_counter() - w)
        cpu = min(cpu, time.process_time() - c)
    return wall, cpu


def peak_rss_mb() -> float:
    """This process's peak resident memory, MiB (Linux VmHWM: unlike ru_maxrss, not inherited
    from the parent across exec)."""
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def peak_extra_mb(library: str, n: int) -> float:
    """Peak resident memory added by one oadev call, MiB (call it in a fresh process)."""
    y = data(n)
    if library == "rfog":
        import rfog.allan as lib
    else:
        import allantools as lib
    before = peak_rss_mb()
    lib.oadev(y, rate=100.0, data_type="freq", taus="octave")
    return peak_rss_mb() - before


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--samples", type=int, default=10_000_000)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--memory", choices=["rfog", "allantools"], help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.memory:
        print(peak_extra_mb(a.memory, a.samples))
        return

    import allantools
    import rfog.allan

    y = data(a.samples)
    ours = rfog.allan.oadev(y, rate=100.0, data_type="freq", taus="octave")
    theirs = allantools.oadev(y, rate=100.0, data_type="freq", taus="octave")
    worst = np.max(np.abs(ours[1] / theirs[1] - 1))
    t_ours = best_time(lambda: rfog.allan.oadev(y, rate=100.0, data_type="freq", taus="octave"), a.repeat)
    t_theirs = best_time(lambda: allantools.oadev(y, rate=100.0, data_type="freq", taus="octave"), a.repeat)
    mem = {
        lib: float(
            subprocess.run(
                [sys.executable, __file__, "--samples", str(a.samples), "--memory", lib],
                check=True, capture_output=True, text=True,
            ).stdout
        )
        for lib in ("rfog", "allantools")
    }
    input_mb = y.nbytes / 2**20
    print(f"oadev of {a.samples:.0e} rate samples, {len(ours[0])} octave taus, best of {a.repeat}")
    print(f"{'':12} {'wall s':>8} {'CPU s':>8} {'peak +MiB':>9} {'input-sized buffers':>20}")
    for name, (wall, cpu) in (("allantools", t_theirs), ("rfog", t_ours)):
        print(f"{name:12} {wall:8.3f} {cpu:8.3f} {mem[name]:9.0f} {mem[name] / input_mb:20.2f}")
    print(
        f"speed-up {t_theirs[0] / t_ours[0]:.1f}x wall, {t_theirs[1] / t_ours[1]:.1f}x CPU; "
        f"largest relative difference {worst:.1e}"
    )


if __name__ == "__main__":
    main()
