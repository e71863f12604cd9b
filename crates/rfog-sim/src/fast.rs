//! The `fast` engine: one step per modulation period, from a table of the demodulator's half
//! sums against detuning that the `field` engine computes once (noise off, periodic steady
//! state), so the transient physics inside each half period is the field engine's.
//!
//! Per period each direction's light detuning is looked up (linear interpolation on a uniform
//! grid over one free spectral range). The table is the field recursion averaged over the
//! laser's phase noise, which broadens the resonance by about the linewidth; the fluctuations
//! enter as the laser's white frequency noise averaged over each period, variance Δν/(2π·T)
//! (their curvature effect on the mean, (σ/FWHM)² ≈ 6e-4 of the slope for the paper's gyro,
//! is then counted twice: well inside the engines' agreement). A sawtooth is an exact shift when ideal (a = 1, no
//! flyback); otherwise the direction it drives uses an effective table Σ P_n·S(δ + n·f) over
//! the ramp's serrodyne orders (the beats between orders average out in the demodulator, as in
//! `rfog_physics::serrodyne`). The detector noise is the `field` engine's, from the same sums.

use std::f64::consts::PI;

use rfog_physics::serrodyne::SerrodyneSpectrum;

use crate::field::{FieldOptics, HalfSums, PeriodDrive, PhaseNoise};
use crate::noise::NoiseSource;
use crate::timing::Timing;
use crate::waveform::RampSignal;

/// Mean intensity per sample of each triangle half against light detuning, over one FSR.
#[derive(Debug, Clone)]
pub struct DiscriminantTable {
    /// [up half, down half] means at detuning i·step (periodic in the FSR).
    points: Vec<[f64; 2]>,
    step_hz: f64,
}

impl DiscriminantTable {
    /// Computes `points` entries with the field engine, averaged over the laser's phase noise
    /// ([`PhaseNoise::Expected`]): for each detuning one period to settle from the previous
    /// point and one to measure.
    pub fn compute(
        timing: Timing,
        round_trip_amplitude: f64,
        deviation_hz: f64,
        linewidth_hz: f64,
        points: usize,
    ) -> Self {
        let fsr_hz = 1.0 / timing.round_trip_s;
        let step_hz = fsr_hz / points as f64;
        let laser = (linewidth_hz, PhaseNoise::Expected);
        let mut optics =
            FieldOptics::new(timing, round_trip_amplitude, deviation_hz, laser, 0.0, 0);
        let per_sample = 1.0 / timing.samples_per_half() as f64;
        let points = (0..points)
            .map(|i| {
                let detuning = wrap(i as f64 * step_hz, fsr_hz);
                let drive = PeriodDrive {
                    laser_prev_hz: detuning,
                    laser_hz: detuning,
                    resonance_hz: [0.0, 0.0],
                    ramp: None,
                };
                optics.run_period(&drive);
                let s = optics.run_period(&drive).sums[0];
                [s[0] * per_sample, s[1] * per_sample]
            })
            .collect();
        Self { points, step_hz }
    }

    /// Half means at a detuning, Hz (linear interpolation, periodic).
    #[inline]
    pub fn at(&self, detuning_hz: f64) -> [f64; 2] {
        let len = self.points.len();
        let x = detuning_hz / self.step_hz;
        let floor = x.floor();
        let w = x - floor;
        let i = (floor as i64).rem_euclid(len as i64) as usize;
        let (a, b) = (self.points[i], self.points[(i + 1) % len]);
        [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
    }

    /// Demodulated error (up minus down) at a detuning.
    pub fn error(&self, detuning_hz: f64) -> f64 {
        let [up, down] = self.at(detuning_hz);
        up - down
    }

    /// The table seen by light spread over serrodyne orders shifted by n·`order_shift_hz`:
    /// Σ P_n·S(δ + n·shift). The orders' shifts are binned onto the grid (split linearly
    /// between neighbouring points, the table's own interpolation) and folded into one FSR.
    fn spread(&self, spectrum: &SerrodyneSpectrum, order_shift_hz: f64) -> Self {
        let len = self.points.len();
        let mut weights = vec![0.0; len];
        for &(n, p) in &spectrum.orders {
            let x = n as f64 * order_shift_hz / self.step_hz;
            let floor = x.floor();
            let i = (floor as i64).rem_euclid(len as i64) as usize;
            weights[i] += p * (1.0 - (x - floor));
            weights[(i + 1) % len] += p * (x - floor);
        }
        let bins: Vec<(usize, f64)> = weights
            .iter()
            .enumerate()
            .filter(|(_, &w)| w > 1e-15)
            .map(|(i, &w)| (i, w))
            .collect();
        let points = (0..len)
            .map(|k| {
                bins.iter().fold([0.0; 2], |acc, &(i, w)| {
                    let s = self.points[(k + i) % len];
                    [acc[0] + w * s[0], acc[1] + w * s[1]]
                })
            })
            .collect();
        Self {
            points,
            step_hz: self.step_hz,
        }
    }
}

/// Detuning folded into [-FSR/2, FSR/2).
fn wrap(detuning_hz: f64, fsr_hz: f64) -> f64 {
    (detuning_hz + fsr_hz / 2.0).rem_euclid(fsr_hz) - fsr_hz / 2.0
}

/// Per-period optics of both directions from the table.
#[derive(Debug, Clone)]
pub struct FastOptics {
    table: DiscriminantTable,
    /// Effective tables of directions driven by a non-ideal sawtooth.
    spread: [Option<DiscriminantTable>; 2],
    /// Light shift of each direction by an ideal sawtooth, Hz.
    shift_hz: [f64; 2],
    samples_per_half: f64,
    laser_sigma_hz: f64,
    rng: NoiseSource,
}

impl FastOptics {
    /// Fast optics over a field-computed table; `linewidth_hz` sets the laser frequency noise.
    pub fn new(table: DiscriminantTable, timing: &Timing, linewidth_hz: f64, seed: u64) -> Self {
        Self {
            table,
            spread: [None, None],
            shift_hz: [0.0; 2],
            samples_per_half: timing.samples_per_half() as f64,
            laser_sigma_hz: (linewidth_hz / (2.0 * PI * timing.period_s())).sqrt(),
            rng: NoiseSource::new(seed, "laser frequency noise"),
        }
    }

    /// The field-computed table.
    pub fn table(&self) -> &DiscriminantTable {
        &self.table
    }

    /// Prepares for a sawtooth (or none).
    pub fn set_ramp(&mut self, ramp: Option<&RampSignal>, fsr_hz: f64) {
        self.spread = [None, None];
        self.shift_hz = [0.0; 2];
        let Some(ramp) = ramp else { return };
        let ideal = ramp.waveform.amplitude_ratio == 1.0 && ramp.waveform.flyback_fraction == 0.0;
        for d in 0..2 {
            let shift = ramp.direction_gain[d] * ramp.ramp_sign * ramp.frequency_hz;
            if shift == 0.0 {
                continue;
            }
            if ideal {
                self.shift_hz[d] = shift;
            } else {
                // Orders out to three times the flyback's sweep rate, and several FSRs.
                let sweep_hz = if ramp.waveform.flyback_fraction > 0.0 {
                    ramp.frequency_hz / ramp.waveform.flyback_fraction
                } else {
                    0.0
                };
                let reach_hz = (3.0 * sweep_hz).max(4.0 * fsr_hz);
                let max_order = (reach_hz / ramp.frequency_hz).ceil() as i64;
                let spectrum = SerrodyneSpectrum::new(ramp.waveform, max_order);
                self.spread[d] = Some(self.table.spread(&spectrum, shift));
            }
        }
    }

    /// One modulation period.
    #[inline]
    pub fn run_period(&mut self, drive: &PeriodDrive) -> HalfSums {
        let noise_hz = if self.laser_sigma_hz > 0.0 {
            self.laser_sigma_hz * self.rng.normal()
        } else {
            0.0
        };
        let mut out = HalfSums::default();
        for d in 0..2 {
            let detuning = drive.laser_hz + noise_hz + self.shift_hz[d] - drive.resonance_hz[d];
            let table = self.spread[d].as_ref().unwrap_or(&self.table);
            let [up, down] = table.at(detuning);
            out.sums[d] = [up * self.samples_per_half, down * self.samples_per_half];
        }
        out
    }
}
