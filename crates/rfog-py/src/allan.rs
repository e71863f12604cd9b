//! The Allan family on NumPy arrays: allantools-compatible deviations and the rich curve.

use numpy::ndarray::ArrayView1;
use numpy::{IntoPyArray, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rfog_analysis::allan::phase_buffer;
use rfog_analysis::allan::Deviation;
use rfog_analysis::{
    allan_phase, noise_terms, phase_deviations, AllanOptions, AllanResult, AnalysisError, Kind,
    NoiseModel, NoiseTerms, Phase, Sampling, Taus,
};

use crate::value_error;

/// The kind named by allantools' or our function name.
fn kind_of(name: &str) -> PyResult<Kind> {
    Ok(match name {
        "adev" => Kind::Adev,
        "mdev" => Kind::Mdev,
        "hdev" => Kind::Hdev,
        "tdev" => Kind::Tdev,
        "totdev" => Kind::Totdev,
        _ => {
            return Err(value_error(format!(
                "kind `{name}`: must be adev, mdev, hdev, tdev or totdev"
            )))
        }
    })
}

/// The phase of a rate (fractional frequency) record: its only input-sized buffer. A strided
/// array is copied once into the buffer the phase is then integrated in.
fn phase_of_rate(y: &ArrayView1<'_, f64>, rate_hz: f64) -> Result<Phase, AnalysisError> {
    if let Some(s) = y.as_slice() {
        return Phase::from_rate_in(s, rate_hz, phase_buffer(s.len()));
    }
    let mut data = phase_buffer(y.len());
    data.extend(y.iter().copied());
    Phase::from_rate_vec(data, rate_hz)
}

/// An allantools-style result: the averaging factors kept, their deviations and term counts.
struct Kept {
    ms: Vec<usize>,
    devs: Vec<f64>,
    ns: Vec<f64>,
}

impl Kept {
    /// The averaging factors of `candidates` that allantools keeps (more than one term) for
    /// `len` phase values, with their deviations from `compute`.
    fn compute(
        kind: Kind,
        sampling: Sampling,
        len: usize,
        candidates: &[usize],
        compute: impl FnOnce(&[usize]) -> Result<Vec<Deviation>, AnalysisError>,
    ) -> Result<Self, AnalysisError> {
        let ms: Vec<usize> = candidates
            .iter()
            .copied()
            .filter(|&m| {
                m >= 1
                    && m < len
                    && match kind {
                        Kind::Totdev => len > 3,
                        _ => sampling.terms(kind, len, m) > 1,
                    }
            })
            .collect();
        let (devs, ns) = compute(&ms)?
            .iter()
            .map(|d| (d.value, d.n_terms as f64))
            .unzip();
        Ok(Kept { ms, devs, ns })
    }
}

/// allantools' deviation `kind` of `data` (phase in seconds when `freq` is false, fractional
/// frequency or rate when true) at the candidate averaging factors `ms` (its tau generator's),
/// overlapping or not: returns the kept factors, the deviations and the term counts.
#[pyfunction]
#[pyo3(signature = (kind, data, rate_hz, freq, ms, overlapping))]
fn compat_deviations<'py>(
    py: Python<'py>,
    kind: &str,
    data: PyReadonlyArray1<'py, f64>,
    rate_hz: f64,
    freq: bool,
    ms: Vec<usize>,
    overlapping: bool,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let kind = kind_of(kind)?;
    let sampling = if overlapping {
        Sampling::Overlapping
    } else {
        Sampling::NonOverlapping
    };
    let y = data.as_array();
    let kept = py
        .detach(|| {
            if freq {
                let phase = phase_of_rate(&y, rate_hz)?;
                Kept::compute(kind, sampling, phase.values().len(), &ms, |ms| {
                    phase.sampled_deviations(kind, sampling, ms)
                })
            } else {
                // A phase in seconds: the kernels' phase is in samples (rate 1), so every kind
                // but tdev (whose τ = m/rate cancels it) scales by the rate.
                let scale = if kind == Kind::Tdev { 1.0 } else { rate_hz };
                let owned;
                let x = match y.as_slice() {
                    Some(s) => s,
                    None => {
                        owned = y.to_vec();
                        &owned
                    }
                };
                let mut kept = Kept::compute(kind, sampling, x.len(), &ms, |ms| {
                    phase_deviations(kind, sampling, x, ms, 1.0)
                })?;
                kept.devs.iter_mut().for_each(|d| *d *= scale);
                Ok(kept)
            }
        })
        .map_err(value_error)?;
    Ok((
        kept.ms.into_pyarray(py).into_any(),
        kept.devs.into_pyarray(py).into_any(),
        kept.ns.into_pyarray(py).into_any(),
    ))
}

/// Our rich curve (EDF, confidence intervals, noise identification) of a rate record; with
/// `with_terms`, also the noise terms (read from this curve for adev or totdev, else from the
/// Allan deviation at the same averaging times).
#[pyfunction]
#[pyo3(signature = (data, rate_hz, kind, taus, per_decade, explicit_s, confidence, alpha, with_terms))]
#[allow(clippy::too_many_arguments)]
fn curve<'py>(
    py: Python<'py>,
    data: PyReadonlyArray1<'py, f64>,
    rate_hz: f64,
    kind: &str,
    taus: &str,
    per_decade: u32,
    explicit_s: Vec<f64>,
    confidence: f64,
    alpha: Option<i32>,
    with_terms: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let kind = kind_of(kind)?;
    let taus = match taus {
        "octave" => Taus::Octave,
        "decade" => Taus::Decade,
        "per_decade" => Taus::PerDecade(per_decade),
        "explicit" => Taus::Explicit(explicit_s),
        other => return Err(value_error(format!("taus `{other}`: unknown"))),
    };
    let options = AllanOptions {
        kind,
        taus,
        confidence,
        noise: alpha.map_or(NoiseModel::Identify, NoiseModel::Fixed),
    };
    let y = data.as_array();
    let (r, terms, terms_from) = py
        .detach(
            || -> Result<(AllanResult, Option<NoiseTerms>, Kind), AnalysisError> {
                let phase = phase_of_rate(&y, rate_hz)?;
                let r = allan_phase(&phase, &options)?;
                if !with_terms {
                    return Ok((r, None, kind));
                }
                if matches!(kind, Kind::Adev | Kind::Totdev) {
                    let t = noise_terms(&r)?;
                    return Ok((r, Some(t), kind));
                }
                let adev = allan_phase(
                    &phase,
                    &AllanOptions {
                        kind: Kind::Adev,
                        taus: Taus::Explicit(r.taus_s.clone()),
                        ..options.clone()
                    },
                )?;
                Ok((r, Some(noise_terms(&adev)?), Kind::Adev))
            },
        )
        .map_err(value_error)?;
    let d = PyDict::new(py);
    d.set_item("kind", r.kind.name())?;
    d.set_item("sample_rate_hz", r.sample_rate_hz)?;
    d.set_item("n_samples", r.n_samples)?;
    d.set_item("mean", r.mean)?;
    d.set_item("taus_s", r.taus_s.into_pyarray(py))?;
    let m: Vec<u64> = r.m.iter().map(|&m| m as u64).collect();
    d.set_item("m", m.into_pyarray(py))?;
    d.set_item("deviation", r.deviation.into_pyarray(py))?;
    let n: Vec<u64> = r.n_terms.iter().map(|&n| n as u64).collect();
    d.set_item("n_terms", n.into_pyarray(py))?;
    d.set_item("noise_alpha", r.noise_alpha.into_pyarray(py))?;
    d.set_item("noise_identified", r.noise_identified.into_pyarray(py))?;
    d.set_item("edf", r.edf.into_pyarray(py))?;
    d.set_item("confidence", r.confidence)?;
    d.set_item("ci_low", r.ci_low.into_pyarray(py))?;
    d.set_item("ci_high", r.ci_high.into_pyarray(py))?;
    if let Some(terms) = terms {
        let t = PyDict::new(py);
        t.set_item("terms_from", terms_from.name())?;
        for (name, term) in [
            (
                "angle_random_walk_deg_sqrt_h",
                terms.angle_random_walk_deg_sqrt_h,
            ),
            ("bias_instability_deg_h", terms.bias_instability_deg_h),
            (
                "rate_random_walk_deg_h_sqrt_h",
                terms.rate_random_walk_deg_h_sqrt_h,
            ),
        ] {
            let v = term.map(|term| (term.value, term.tau_from_s, term.tau_to_s));
            t.set_item(name, v)?;
        }
        d.set_item("terms", t)?;
    }
    Ok(d)
}

/// Adds this module's functions to the extension module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(compat_deviations, m)?)?;
    m.add_function(wrap_pyfunction!(curve, m)?)?;
    Ok(())
}
