"""rfog.allan against allantools, and its refusals of bad input."""

import json
import threading
import time

import allantools
import numpy as np
import pytest

import rfog
from powerlaw import NOISE_ALPHA, power_law_frequency

FUNCTIONS = ["oadev", "adev", "mdev", "tdev", "hdev", "ohdev", "totdev"]
TAU_SPECS = ["octave", "decade", "all", "log10", None, "explicit"]
EXPLICIT = [0.25, 0.5, 1.0, 1.3, 7.2, 64.0, 300.0, 1e9]
RTOL = 1e-9


def assert_same(ours, theirs):
    """Same taus and ns exactly, devs and errs within RTOL relative."""
    names = ("taus", "devs", "errs", "ns")
    for name, a, b in zip(names, ours, theirs):
        assert isinstance(a, np.ndarray) and a.dtype == np.float64, name
        assert a.shape == np.shape(b), f"{name}: {a.shape} vs {np.shape(b)}"
    np.testing.assert_array_equal(ours[0], theirs[0])
    np.testing.assert_array_equal(ours[3], theirs[3])
    np.testing.assert_allclose(ours[1], theirs[1], rtol=RTOL, atol=0)
    np.testing.assert_allclose(ours[2], theirs[2], rtol=RTOL, atol=0)


@pytest.mark.parametrize("noise", sorted(NOISE_ALPHA))
@pytest.mark.parametrize("function", FUNCTIONS)
@pytest.mark.parametrize("data_type", ["freq", "phase"])
@pytest.mark.parametrize("spec", TAU_SPECS)
def test_equals_allantools(noise, function, data_type, spec):
    n = 1500 if spec == "all" else 6000
    y = power_law_frequency(n, NOISE_ALPHA[noise], seed=len(noise) * 7 + n)
    # As phase data: the integrated record in seconds, so both data types see the same noise.
    data = y if data_type == "freq" else np.cumsum(y - 3.0) / 10.0
    taus = EXPLICIT if spec == "explicit" else spec
    ours = getattr(rfog.allan, function)(data, rate=10.0, data_type=data_type, taus=taus)
    theirs = getattr(allantools, function)(data, rate=10.0, data_type=data_type, taus=taus)
    assert_same(ours, theirs)
    assert len(ours[0]) >= 3


@pytest.mark.parametrize("spec", ["octave", "decade"])
def test_long_record_equals_allantools(spec):
    """A record past the two-thread threshold (2^20 samples): phase built as two halves, the
    sweep split, the large averaging factors strided and chained."""
    y = power_law_frequency((1 << 21) + 37, -1, seed=21)
    ours = rfog.allan.oadev(y, rate=10.0, data_type="freq", taus=spec)
    theirs = allantools.oadev(y, rate=10.0, data_type="freq", taus=spec)
    assert_same(ours, theirs)
    assert ours[0][-1] * 10.0 >= 1 << 19


@pytest.mark.parametrize("n", [5000, (1 << 20) + 5])
@pytest.mark.parametrize("kind", ["adev", "hdev", "totdev"])
def test_deviation_equals_cli_json(run_rfog, tmp_path, n, kind):
    """rfog.allan.deviation and noise_terms give `rfog allan FILE.npy --format json`'s curve and
    terms (the CLI sums the record while reading it, we from memory)."""
    y = 0.01 * power_law_frequency(n, 0, seed=n) + 0.002 * power_law_frequency(n, -2, seed=n + 1)
    path = tmp_path / "rate.npy"
    np.save(path, y)
    cli = json.loads(
        run_rfog("allan", str(path), "--sample-rate-hz", "50", "--kind", kind, "--format", "json").stdout
    )
    r = rfog.allan.deviation(y, rate=50.0, kind=kind)
    for name in ("kind", "n_samples", "m", "n_terms", "noise_alpha", "noise_identified"):
        assert np.array_equal(getattr(r, name), cli[name]), name
    for name in ("sample_rate_hz", "mean", "taus_s", "deviation", "edf", "confidence", "ci_low", "ci_high"):
        np.testing.assert_allclose(getattr(r, name), cli[name], rtol=1e-12, atol=0, err_msg=name)
    t = rfog.allan.noise_terms(y, rate=50.0, kind=kind)
    assert t.terms_from == cli["terms_from"]
    for name in ("angle_random_walk_deg_sqrt_h", "bias_instability_deg_h", "rate_random_walk_deg_h_sqrt_h"):
        ours, theirs = getattr(t, name), cli["terms"][name]
        assert (ours is None) == (theirs is None), name
        if ours is not None:
            np.testing.assert_allclose(
                [ours.value, ours.tau_from_s, ours.tau_to_s],
                [theirs["value"], theirs["tau_from_s"], theirs["tau_to_s"]],
                rtol=1e-12, atol=0, err_msg=name,
            )


def test_defaults_and_numpy_taus():
    y = power_law_frequency(3000, 0, seed=5)
    assert_same(rfog.allan.oadev(y), allantools.oadev(y))
    taus = np.array([3.0, 1.0, 3.0, 2.4, 2.6])
    assert_same(rfog.allan.mdev(y, taus=taus), allantools.mdev(y, taus=taus))
    assert_same(rfog.allan.totdev(y, taus=[]), allantools.totdev(y, taus=[]))


@pytest.mark.parametrize(
    "view",
    [
        lambda a: a[::3],
        lambda a: a[::-1],
        lambda a: np.asfortranarray(np.stack([a, a + 1.0], axis=1))[:, 1],
        lambda a: a.astype(np.float32),
        lambda a: a.astype(">f8"),
        lambda a: (a * 1000).astype(np.int64),
        lambda a: list(a[:500]),
    ],
    ids=["stride3", "reversed", "column", "float32", "big_endian", "int64", "list"],
)
@pytest.mark.parametrize("data_type", ["freq", "phase"])
def test_strided_and_other_dtypes(view, data_type):
    data = view(power_law_frequency(9000, -1, seed=2))
    reference = np.ascontiguousarray(data, dtype=np.float64)
    for function in ("oadev", "totdev", "hdev"):
        ours = getattr(rfog.allan, function)(data, rate=4.0, data_type=data_type, taus="octave")
        theirs = getattr(allantools, function)(reference, rate=4.0, data_type=data_type, taus="octave")
        assert_same(ours, theirs)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: rfog.allan.oadev(np.ones((10, 2))), "one-dimensional"),
        (lambda: rfog.allan.oadev(np.array(["a", "b", "c"])), "real numbers"),
        (lambda: rfog.allan.oadev([1.0, None, 2.0]), "real numbers"),
        (lambda: rfog.allan.oadev(np.ones(10) * 1j), "real numbers"),
        (lambda: rfog.allan.oadev([[1.0, 2.0], [3.0]]), "not an array of numbers"),
        (lambda: rfog.allan.oadev(np.array([1.0, 2.0, np.nan, 4.0] * 5)), "#2 is not finite"),
        (lambda: rfog.allan.oadev(np.array([1.0, np.inf] * 9), data_type="freq"), "#1 is not finite"),
        (lambda: rfog.allan.oadev(np.ones(100), rate=0.0), "rate = 0.0"),
        (lambda: rfog.allan.oadev(np.ones(100), rate=-1.0), "positive"),
        (lambda: rfog.allan.oadev(np.ones(100), rate="fast"), "must be a number"),
        (lambda: rfog.allan.oadev(np.ones(100), data_type="rate"), "data_type"),
        (lambda: rfog.allan.oadev(np.ones(100), taus="weekly"), "taus = 'weekly'"),
        (lambda: rfog.allan.oadev(np.ones(100), taus=[1e6]), "no averaging time"),
        (lambda: rfog.allan.hdev(np.ones(3)), "no averaging time"),
        (lambda: rfog.allan.totdev(np.ones(1)), "need at least 2"),
        (lambda: rfog.allan.oadev(np.ones(100), taus=np.ones((2, 2))), "taus: must be one-dimensional"),
        (lambda: rfog.allan.deviation(np.ones(100), kind="pdev"), "kind = 'pdev'"),
        (lambda: rfog.allan.deviation(np.ones(100), taus=0), "per decade"),
        (lambda: rfog.allan.deviation(np.ones(100), taus=[100.0]), "outside 1..=49"),
        (lambda: rfog.allan.deviation(np.ones(100), confidence=1.5), "confidence = 1.5"),
        (lambda: rfog.allan.deviation(np.ones(100), alpha=0.5), "alpha = 0.5"),
        (lambda: rfog.allan.deviation([1.0, np.nan, 3.0]), "sample #1 is not finite"),
        (lambda: rfog.allan.deviation(np.arange(9.0)[::3], kind="hdev"), "need at least 4"),
    ],
)
def test_bad_input_is_value_error(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_rich_curve_matches_compat_and_white_noise_truth():
    sigma = 0.02
    y = 1.5 + sigma * np.random.default_rng(4).standard_normal(200_000)
    r = rfog.allan.deviation(y, rate=100.0)
    taus, devs, _, ns = rfog.allan.oadev(y, rate=100.0, data_type="freq", taus=r.taus_s)
    np.testing.assert_array_equal(taus, r.taus_s)
    np.testing.assert_allclose(devs, r.deviation, rtol=1e-12)
    np.testing.assert_array_equal(ns, r.n_terms)
    assert r.kind == "adev" and r.n_samples == len(y) and abs(r.mean - 1.5) < 1e-3
    np.testing.assert_array_equal(r.m, np.round(r.taus_s * 100.0))
    # White FM: sigma/sqrt(m), alpha 0 identified, intervals around the value, EDF falling with m.
    truth = sigma / np.sqrt(r.m)
    assert np.all((r.m > 256) | (np.abs(r.deviation / truth - 1) < 0.1))
    assert np.all(r.noise_alpha[r.m <= 1024] == 0)
    assert np.all((r.ci_low < r.deviation) & (r.deviation < r.ci_high))
    assert np.all(np.diff(r.edf) < 0)
    inside = (r.ci_low <= truth) & (truth <= r.ci_high)
    assert inside.mean() > 0.5


def test_noise_terms_of_white_rate_noise():
    # White rate noise of s deg/s per sample at f_s: ARW = s/sqrt(f_s) deg/sqrt(s) = 60 s/sqrt(f_s) deg/sqrt(h).
    s, fs = 0.01, 100.0
    y = s * np.random.default_rng(8).standard_normal(500_000)
    t = rfog.allan.noise_terms(y, rate=fs)
    assert t.terms_from == "adev"
    arw = t.angle_random_walk_deg_sqrt_h
    assert arw is not None and abs(arw.value / (60 * s / np.sqrt(fs)) - 1) < 0.03
    assert arw.tau_from_s <= 1.0 <= arw.tau_to_s
    assert t.rate_random_walk_deg_h_sqrt_h is None
    t_mdev = rfog.allan.noise_terms(y, rate=fs, kind="mdev")
    assert t_mdev.terms_from == "adev" and t_mdev.angle_random_walk_deg_sqrt_h == arw
    assert rfog.allan.noise_terms(y, rate=fs, kind="totdev").terms_from == "totdev"


def test_explicit_and_per_decade_taus():
    y = power_law_frequency(10_000, 0, seed=3)
    r = rfog.allan.deviation(y, rate=10.0, kind="mdev", taus=[0.1, 1.0, 10.0], alpha=0)
    np.testing.assert_array_equal(r.m, [1, 10, 100])
    assert not r.noise_identified.any() and (r.noise_alpha == 0).all()
    r = rfog.allan.deviation(y, rate=10.0, taus=4)
    np.testing.assert_array_equal(r.m[:6], [1, 2, 3, 6, 10, 18])


def test_the_gil_is_released_while_computing():
    """This thread runs Python while another is inside one call (which, holding the GIL,
    would keep it out until the call returned): no clock involved."""
    y = np.random.default_rng(1).standard_normal(3_000_000)
    taus = np.arange(1, 41) / 1.0
    inside = threading.Event()
    returned = threading.Event()

    def work():
        inside.set()
        rfog.allan.mdev(y, data_type="freq", taus=taus)
        returned.set()

    worker = threading.Thread(target=work)
    worker.start()
    inside.wait()
    # While the call runs, this loop keeps counting; with the GIL held it could not.
    ran = 0
    while not returned.is_set():
        ran += 1
        time.sleep(0.0005)
    worker.join()
    assert ran > 10, ran
