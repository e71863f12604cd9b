//! The integrated, mean-removed rate ("phase") that every Allan-family estimator works on, and
//! its streaming construction.
//!
//! Numerics: the mean is summed with compensation and removed before integrating, so a large
//! offset (a gyro bias of 1e4·σ) costs no digits. Each stored phase value carries only the
//! rounding of its own addition; the differences the estimators take cancel all earlier
//! roundings, so the error of a second difference stays near ε·|x|max ≈ ε·σ·√N.

use crate::error::{AnalysisError, Result};
use crate::stats::CompensatedSum;

/// Records of at least this many samples are summed and integrated as two halves (see
/// [`Phase::from_rate_in`]).
pub const SPLIT_MIN: usize = 1 << 20;

/// Streaming mean of rate samples, checking that each is finite.
#[derive(Debug, Clone, Default)]
pub struct MeanAccumulator {
    sum: CompensatedSum,
    n: usize,
}

impl MeanAccumulator {
    /// Adds a chunk of samples; a NaN or infinite sample is an error naming its index in the
    /// whole stream. Blocks of 1024 are summed in eight plain lanes (fast), the block sums
    /// with compensation (accurate over any length).
    pub fn push(&mut self, chunk: &[f64]) -> Result<()> {
        const BLOCK: usize = 1024;
        for (b, block) in chunk.chunks(BLOCK).enumerate() {
            let mut lanes = [0.0f64; 8];
            let exact = block.chunks_exact(8);
            let tail: f64 = exact.remainder().iter().sum();
            for c in exact {
                for (l, v) in lanes.iter_mut().zip(c) {
                    *l += v;
                }
            }
            let s = lanes.iter().sum::<f64>() + tail;
            if !s.is_finite() {
                return Err(first_not_finite(block, self.n + b * BLOCK));
            }
            self.sum.add(s);
        }
        self.n += chunk.len();
        Ok(())
    }

    /// Number of samples so far.
    pub fn count(&self) -> usize {
        self.n
    }

    /// The mean (NaN before any sample).
    pub fn mean(&self) -> f64 {
        self.sum.value() / self.n as f64
    }
}

/// The error for the first non-finite value of `values`, whose first index is `offset` (a sum
/// that overflowed without one is named at its block).
fn first_not_finite(values: &[f64], offset: usize) -> AnalysisError {
    let i = values.iter().position(|v| !v.is_finite()).unwrap_or(0);
    AnalysisError::NotFinite {
        what: "sample",
        index: offset + i,
        value: values.get(i).copied().unwrap_or(f64::INFINITY),
    }
}

/// The sums of a record's two halves (its first n/2 samples and the rest), each checked to be
/// finite, gathered chunk by chunk: while a file is read, so that
/// [`Phase::from_rate_vec_summed`] needs no pass over the record for its mean.
#[derive(Debug, Clone)]
pub struct HalvesSum {
    half: usize,
    first: MeanAccumulator,
    second: MeanAccumulator,
}

impl HalvesSum {
    /// Sums for a record of `n_samples` samples.
    pub fn new(n_samples: usize) -> Self {
        Self {
            half: n_samples / 2,
            first: MeanAccumulator::default(),
            second: MeanAccumulator::default(),
        }
    }

    /// Adds the record's next chunk; a NaN or infinite sample is an error naming its index in
    /// the whole record.
    pub fn push(&mut self, chunk: &[f64]) -> Result<()> {
        let into_first = self
            .half
            .saturating_sub(self.first.count())
            .min(chunk.len());
        let (a, b) = chunk.split_at(into_first);
        self.first.push(a)?;
        self.second.push(b).map_err(|e| shifted(e, self.half))
    }

    /// Number of samples so far.
    pub fn count(&self) -> usize {
        self.first.count() + self.second.count()
    }

    /// The mean of the record, and Σ_{k<half} (y[k] - mean), where the phase of the second
    /// half starts.
    fn mean_and_start(&self) -> (f64, f64) {
        let mut total = self.first.sum;
        total.add(self.second.sum.value());
        let mean = total.value() / self.count() as f64;
        // Σy and half·mean nearly cancel for a large offset.
        (mean, self.first.sum.minus_product(self.half as f64, mean))
    }
}

/// The mean of `data`, summed as its two halves (on two threads where there are two cores),
/// and Σ_{k<half} (y[k] - mean), where the phase of the second half starts (half = n/2).
fn halves_mean(data: &[f64]) -> Result<(f64, f64)> {
    let mut sums = HalvesSum::new(data.len());
    let (a, b) = data.split_at(sums.half);
    let sum_of = |y: &[f64]| {
        let mut m = MeanAccumulator::default();
        m.push(y).map(|()| m)
    };
    let (first, second) = super::join(|| sum_of(a), || sum_of(b));
    sums.first = first?;
    sums.second = second.map_err(|e| shifted(e, sums.half))?;
    Ok(sums.mean_and_start())
}

/// A sample error of a part of the record that starts at sample `by`, named by its index in
/// the whole record.
fn shifted(e: AnalysisError, by: usize) -> AnalysisError {
    match e {
        AnalysisError::NotFinite { what, index, value } => AnalysisError::NotFinite {
            what,
            index: index + by,
            value,
        },
        e => e,
    }
}

fn check_length(data: &[f64]) -> Result<()> {
    if data.len() < 2 {
        return Err(AnalysisError::TooFew {
            what: "rate samples",
            needed: 2,
            got: data.len(),
        });
    }
    Ok(())
}

pub(super) fn check_sample_rate(sample_rate_hz: f64) -> Result<()> {
    if sample_rate_hz.is_finite() && sample_rate_hz > 0.0 {
        Ok(())
    } else {
        Err(AnalysisError::BadParameter {
            name: "sample_rate_hz",
            value: sample_rate_hz,
            reason: "must be a positive number",
        })
    }
}

/// An empty buffer with room for the phase of `n_samples` rate samples (N + 1 values), for
/// [`Phase::from_rate_in`], [`PhaseBuilder::in_buffer`] or (filled with the samples)
/// [`Phase::from_rate_vec`]. On Linux it is advised to use transparent huge pages: the phase
/// of a long record is written once, and with 4 KiB pages its page faults cost about a third
/// of an overlapping Allan deviation at octave taus.
pub fn phase_buffer(n_samples: usize) -> Vec<f64> {
    let n = n_samples.saturating_add(1);
    let buffer = Vec::<f64>::with_capacity(n);
    #[cfg(target_os = "linux")]
    {
        const HUGE: usize = 2 << 20;
        let start = buffer.as_ptr() as usize;
        let end = start + n * std::mem::size_of::<f64>();
        let (from, to) = (start.next_multiple_of(HUGE), end / HUGE * HUGE);
        if from < to {
            // SAFETY: [from, to) lies inside the buffer's allocation, which this process
            // owns; MADV_HUGEPAGE changes only how the kernel backs those pages, never their
            // contents or validity. A refusal (no THP support) leaves ordinary pages.
            unsafe {
                libc::madvise(from as *mut libc::c_void, to - from, libc::MADV_HUGEPAGE);
            }
        }
    }
    buffer
}

/// Builds the phase from chunks of rate samples, given their mean (the second pass of a
/// two-pass read; [`Phase::from_rate`] does both passes for data in memory).
#[derive(Debug, Clone)]
pub struct PhaseBuilder {
    x: Vec<f64>,
    mean: f64,
    sample_rate_hz: f64,
}

impl PhaseBuilder {
    /// Starts a phase for samples of mean `mean` at `sample_rate_hz`; `capacity` is the
    /// expected number of samples (the buffer then never reallocates).
    pub fn new(mean: f64, sample_rate_hz: f64, capacity: usize) -> Result<Self> {
        Self::in_buffer(mean, sample_rate_hz, phase_buffer(capacity))
    }

    /// As [`PhaseBuilder::new`], writing the phase into `buffer` (cleared first): memory the
    /// caller prepared, e.g. with capacity for every sample and advised to use huge pages.
    pub fn in_buffer(mean: f64, sample_rate_hz: f64, mut buffer: Vec<f64>) -> Result<Self> {
        check_sample_rate(sample_rate_hz)?;
        if !mean.is_finite() {
            return Err(AnalysisError::BadParameter {
                name: "mean",
                value: mean,
                reason: "must be finite",
            });
        }
        buffer.clear();
        buffer.push(0.0);
        Ok(Self {
            x: buffer,
            mean,
            sample_rate_hz,
        })
    }

    /// Integrates a chunk of samples.
    pub fn push(&mut self, chunk: &[f64]) -> Result<()> {
        let start = self.x.len();
        let mut acc = self.x[start - 1];
        self.x.extend(chunk.iter().map(|&v| {
            acc += v - self.mean;
            acc
        }));
        if !acc.is_finite() {
            self.x.truncate(start);
            return Err(first_not_finite(chunk, start - 1));
        }
        Ok(())
    }

    /// The finished phase.
    pub fn finish(self) -> Phase {
        Phase {
            x: self.x,
            mean: self.mean,
            sample_rate_hz: self.sample_rate_hz,
        }
    }
}

/// `x[i] = Σ_{k<i} (y[k] - ȳ)`, in input units times samples; `x[0] = 0`, length N + 1.
#[derive(Debug, Clone)]
pub struct Phase {
    x: Vec<f64>,
    mean: f64,
    sample_rate_hz: f64,
}

impl Phase {
    /// From rate samples in memory (two passes: mean, then integration).
    pub fn from_rate(data: &[f64], sample_rate_hz: f64) -> Result<Self> {
        Self::from_rate_in(data, sample_rate_hz, phase_buffer(data.len()))
    }

    /// As [`Phase::from_rate`], the phase written into `buffer` (see
    /// [`PhaseBuilder::in_buffer`]). A record of [`SPLIT_MIN`] samples or more is summed and
    /// integrated as two halves (on two threads where there are two cores): the second half
    /// starts from the compensated sum of the first, which is at least as accurate as a
    /// sequential accumulation.
    pub fn from_rate_in(data: &[f64], sample_rate_hz: f64, buffer: Vec<f64>) -> Result<Self> {
        check_length(data)?;
        if data.len() >= SPLIT_MIN {
            return Self::from_rate_halves(data, sample_rate_hz, buffer);
        }
        let mut mean = MeanAccumulator::default();
        mean.push(data)?;
        let mut b = PhaseBuilder::in_buffer(mean.mean(), sample_rate_hz, buffer)?;
        b.push(data)?;
        Ok(b.finish())
    }

    /// [`Phase::from_rate_in`] of a long record, in two halves.
    fn from_rate_halves(data: &[f64], sample_rate_hz: f64, mut buffer: Vec<f64>) -> Result<Self> {
        check_sample_rate(sample_rate_hz)?;
        let n = data.len();
        let half = n / 2;
        let (a, b) = data.split_at(half);
        let (mean, start) = halves_mean(data)?;
        buffer.clear();
        buffer.reserve(n + 1);
        let (x_first, x_second) = buffer.spare_capacity_mut()[..n + 1].split_at_mut(half + 1);
        x_first[0].write(0.0);
        let integrate = |y: &[f64], mut acc: f64, out: &mut [std::mem::MaybeUninit<f64>]| {
            for (o, &v) in out.iter_mut().zip(y) {
                acc += v - mean;
                o.write(acc);
            }
            acc
        };
        let (end_first, end_second) = super::join(
            || integrate(a, 0.0, &mut x_first[1..]),
            || integrate(b, start, x_second),
        );
        // SAFETY: the two halves wrote every one of the n + 1 values (x[0], then `half` and
        // `n - half` integrated samples), and the capacity is at least n + 1.
        unsafe { buffer.set_len(n + 1) };
        if !(end_first.is_finite() && end_second.is_finite()) {
            return Err(first_not_finite(data, 0));
        }
        Ok(Self {
            x: buffer,
            mean,
            sample_rate_hz,
        })
    }

    /// From rate samples in an owned vector, integrated in place: no buffer beyond the input
    /// (the one extra value fits a [`phase_buffer`], and usually any vector's spare capacity).
    pub fn from_rate_vec(mut data: Vec<f64>, sample_rate_hz: f64) -> Result<Self> {
        check_sample_rate(sample_rate_hz)?;
        check_length(&data)?;
        if data.len() >= SPLIT_MIN {
            return Self::from_rate_vec_halves(data, sample_rate_hz);
        }
        let mut acc = MeanAccumulator::default();
        acc.push(&data)?;
        let mean = acc.mean();
        data.push(0.0);
        // x[i] = Σ_{k<i} (y[k] - ȳ), written over y[i] after y[i] is read.
        let mut sum = 0.0;
        let mut previous = std::mem::replace(&mut data[0], 0.0);
        for v in &mut data[1..] {
            sum += previous - mean;
            previous = std::mem::replace(v, sum);
        }
        Ok(Self {
            x: data,
            mean,
            sample_rate_hz,
        })
    }

    /// As [`Phase::from_rate_vec`], given the sums of every sample of `data` gathered while
    /// it was read (a long record then costs one pass, the integration). A record shorter
    /// than [`SPLIT_MIN`] is summed again (cheap), so its phase is that of
    /// [`Phase::from_rate_vec`] exactly.
    pub fn from_rate_vec_summed(
        data: Vec<f64>,
        sample_rate_hz: f64,
        sums: &HalvesSum,
    ) -> Result<Self> {
        if sums.count() != data.len() || sums.half != data.len() / 2 {
            return Err(AnalysisError::BadParameter {
                name: "summed samples",
                value: sums.count() as f64,
                reason: "must be the samples of the record",
            });
        }
        if data.len() < SPLIT_MIN {
            return Self::from_rate_vec(data, sample_rate_hz);
        }
        check_sample_rate(sample_rate_hz)?;
        Self::integrate_vec_halves(data, sample_rate_hz, sums.mean_and_start())
    }

    /// [`Phase::from_rate_vec`] of a long record, as two halves (see [`Phase::from_rate_in`]):
    /// each integrated in place on its own thread, the first sample of the second half read
    /// before the first half's last phase value overwrites it.
    fn from_rate_vec_halves(data: Vec<f64>, sample_rate_hz: f64) -> Result<Self> {
        let mean_and_start = halves_mean(&data)?;
        Self::integrate_vec_halves(data, sample_rate_hz, mean_and_start)
    }

    /// The in-place integration of [`Phase::from_rate_vec_halves`], given the mean and the
    /// start of the second half's phase.
    fn integrate_vec_halves(
        mut data: Vec<f64>,
        sample_rate_hz: f64,
        (mean, start): (f64, f64),
    ) -> Result<Self> {
        let n = data.len();
        let half = n / 2;
        data.push(0.0);
        let second_first = data[half];
        // x[i] = Σ_{k<i} (y[k] - ȳ) written over y[i] after y[i] is read; `previous` is the
        // sample before the first value overwritten.
        let integrate = |values: &mut [f64], mut sum: f64, mut previous: f64| {
            for v in values {
                sum += previous - mean;
                previous = std::mem::replace(v, sum);
            }
            sum
        };
        let (first, second) = data.split_at_mut(half + 1);
        let y0 = std::mem::replace(&mut first[0], 0.0);
        let (end_first, end_second) = super::join(
            || integrate(&mut first[1..], 0.0, y0),
            || integrate(second, start, second_first),
        );
        if !(end_first.is_finite() && end_second.is_finite()) {
            return Err(first_not_finite(&data[..n], 0));
        }
        Ok(Self {
            x: data,
            mean,
            sample_rate_hz,
        })
    }

    /// The phase values.
    pub fn values(&self) -> &[f64] {
        &self.x
    }

    /// Number of rate samples N (one less than the phase values).
    pub fn n_samples(&self) -> usize {
        self.x.len() - 1
    }

    /// Mean of the rate samples, input units.
    pub fn mean(&self) -> f64 {
        self.mean
    }

    /// Sample rate, Hz.
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phase_is_the_mean_removed_cumulative_sum() {
        let p = Phase::from_rate(&[1.0, 2.0, 3.0, 6.0], 2.0).unwrap();
        assert_eq!(p.values(), &[0.0, -2.0, -3.0, -3.0, 0.0]);
        assert_eq!((p.mean(), p.n_samples(), p.sample_rate_hz()), (3.0, 4, 2.0));
    }

    /// A long record built in two halves equals the sequential build to rounding, and names
    /// a bad sample in its second half by its index in the whole record.
    #[test]
    fn halves_equal_sequential_build() {
        let n = SPLIT_MIN + 11;
        let y = crate::synthetic::Gaussian::new(8).white(n, 1e4, 1.0);
        let halves = Phase::from_rate(&y, 5.0).unwrap();
        let mut m = MeanAccumulator::default();
        m.push(&y).unwrap();
        let mut b = PhaseBuilder::new(m.mean(), 5.0, n).unwrap();
        b.push(&y).unwrap();
        let sequential = b.finish();
        assert_eq!(halves.values().len(), n + 1);
        assert!((halves.mean() - sequential.mean()).abs() < 1e-15 * 1e4);
        let worst = halves
            .values()
            .iter()
            .zip(sequential.values())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        // The sequential phase itself drifts by its roundings: each y - ȳ is rounded at the
        // offset's scale, so it may be off by up to n·ε·|offset| by the end.
        let bound = n as f64 * f64::EPSILON * 1e4;
        assert!(worst < bound, "{worst} vs {bound}");
        let mut bad = y.clone();
        bad[n - 3] = f64::NAN;
        let e = Phase::from_rate(&bad, 5.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("sample #{} is not finite (NaN)", n - 3)
        );
    }

    /// Sums gathered chunk by chunk give the phase of the in-memory build (bit for bit where
    /// the chunks keep its blocks of 1024), name a bad sample by its place in the record, and
    /// must be the record's.
    #[test]
    fn summed_while_read_equals_in_memory() {
        let n = SPLIT_MIN + 2048;
        let y = crate::synthetic::Gaussian::new(12).white(n, 1e4, 1.0);
        let mut sums = HalvesSum::new(n);
        y.chunks(4096).for_each(|c| sums.push(c).unwrap());
        let summed = Phase::from_rate_vec_summed(y.clone(), 5.0, &sums).unwrap();
        let direct = Phase::from_rate_vec(y.clone(), 5.0).unwrap();
        assert_eq!(summed.values(), direct.values());
        assert_eq!(summed.mean(), direct.mean());
        let short = &y[..1000];
        let mut sums = HalvesSum::new(short.len());
        short.chunks(7).for_each(|c| sums.push(c).unwrap());
        assert_eq!(
            Phase::from_rate_vec_summed(short.to_vec(), 5.0, &sums)
                .unwrap()
                .values(),
            Phase::from_rate_vec(short.to_vec(), 5.0).unwrap().values()
        );
        let e = Phase::from_rate_vec_summed(y[..999].to_vec(), 5.0, &sums).unwrap_err();
        assert_eq!(
            e.to_string(),
            "summed samples = 1000: must be the samples of the record"
        );
        let mut sums = HalvesSum::new(10);
        sums.push(&[1.0; 7]).unwrap();
        let e = sums.push(&[1.0, f64::NAN]).unwrap_err();
        assert_eq!(e.to_string(), "sample #8 is not finite (NaN)");
    }

    #[test]
    fn streaming_equals_in_memory_and_names_bad_samples() {
        let data: Vec<f64> = (0..100).map(|i| ((i * 37) % 11) as f64).collect();
        let mut m = MeanAccumulator::default();
        data.chunks(7).for_each(|c| m.push(c).unwrap());
        let mut b = PhaseBuilder::new(m.mean(), 1.0, m.count()).unwrap();
        data.chunks(13).for_each(|c| b.push(c).unwrap());
        let streamed = b.finish();
        assert_eq!(
            streamed.values(),
            Phase::from_rate(&data, 1.0).unwrap().values()
        );
        assert_eq!(
            streamed.values(),
            Phase::from_rate_vec(data.clone(), 1.0).unwrap().values()
        );
        let used = vec![7.0; 3];
        assert_eq!(
            streamed.values(),
            Phase::from_rate_in(&data, 1.0, used).unwrap().values()
        );
        let mut m = MeanAccumulator::default();
        m.push(&[1.0, 2.0]).unwrap();
        let e = m.push(&[3.0, f64::INFINITY]).unwrap_err();
        assert_eq!(e.to_string(), "sample #3 is not finite (inf)");
        let e = Phase::from_rate_vec(vec![1.0, f64::NAN], 1.0).unwrap_err();
        assert_eq!(e.to_string(), "sample #1 is not finite (NaN)");
        let mut b = PhaseBuilder::new(0.0, 1.0, 4).unwrap();
        b.push(&[1.0]).unwrap();
        let e = b.push(&[1.0, f64::NAN, 2.0]).unwrap_err();
        assert_eq!(e.to_string(), "sample #2 is not finite (NaN)");
        let e = Phase::from_rate(&[1.0], 1.0).unwrap_err();
        assert_eq!(e.to_string(), "rate samples: need at least 2, got 1");
        let e = Phase::from_rate(&[1.0, 2.0], 0.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "sample_rate_hz = 0: must be a positive number"
        );
    }
}
