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
use crate::lock::Lock;
use crate::noise::NoiseSource;
use crate::timing::Timing;
use crate::waveform::RampSignal;

/// Mean intensity per sample of each triangle half against light detuning, over one FSR.
#[derive(Debug, Clone)]
pub struct DiscriminantTable {
    /// [up half, down half] means at detuning i·step (periodic in the FSR); a power of two long.
    points: Vec<[f64; 2]>,
    /// The demodulated error, up minus down, at the same points, and its central slope per
    /// point: (D_i, (D_{i+1} - D_{i-1})/2). Between points the error is taken on the tangent
    /// of the nearest point, which meets the next tangent to O(step³) and errs like linear
    /// interpolation, O(step²·D''): about 1e-6 of the peak signal with 8192 points.
    errors: Vec<(f64, f64)>,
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
        let points = points.next_power_of_two();
        let step_hz = fsr_hz / points as f64;
        let laser = (linewidth_hz, PhaseNoise::Expected);
        let mut optics =
            FieldOptics::new(timing, round_trip_amplitude, deviation_hz, laser, 0.0, 0);
        let per_sample = 1.0 / timing.samples_per_half() as f64;
        let points = (0..points)
            .map(|i| {
                let detuning = wrap(i as f64 * step_hz, fsr_hz);
                let drive = PeriodDrive::steady(detuning);
                optics.run_period(&drive);
                let s = optics.run_period(&drive).sums[0];
                [s[0] * per_sample, s[1] * per_sample]
            })
            .collect();
        Self::from_points(points, step_hz)
    }

    fn from_points(points: Vec<[f64; 2]>, step_hz: f64) -> Self {
        let len = points.len();
        let error = |i: usize| points[i & (len - 1)][0] - points[i & (len - 1)][1];
        let errors = (0..len)
            .map(|i| (error(i), 0.5 * (error(i + 1) - error(i + len - 1))))
            .collect();
        Self {
            points,
            errors,
            step_hz,
        }
    }

    /// Offset added to a detuning in grid steps so that it is positive for any detuning
    /// within 2¹⁵ FSRs (truncation is then the floor; the length is a power of two, so the
    /// offset is a whole number of periods).
    fn grid_offset(&self) -> f64 {
        (self.points.len() << 16) as f64
    }

    /// Grid index, the next one, and the weight of a position in grid steps, offset by
    /// [`Self::grid_offset`].
    fn locate_grid(&self, x: f64) -> (usize, usize, f64) {
        let mask = self.points.len() - 1;
        let whole = x as i64;
        let i = whole as usize & mask;
        (i, (i + 1) & mask, x - whole as f64)
    }

    /// Nearest grid point (modulo the length) and the offset from it, in steps, of a position
    /// in grid steps: rounding by adding and subtracting 1.5·2⁵² (exact for |x| < 2⁵¹ under
    /// the default rounding), so the serial chain of the fast loop has no conversion in it;
    /// the point's index is in the low mantissa bits of the sum (the length divides 2⁵¹).
    #[inline(always)]
    fn nearest_grid(&self, x: f64) -> (usize, f64) {
        const ROUNDER: f64 = 6_755_399_441_055_744.0;
        let shifted = x + ROUNDER;
        let i = shifted.to_bits() as usize & (self.points.len() - 1);
        (i, x - (shifted - ROUNDER))
    }

    /// Demodulated error at a position in grid steps.
    #[inline(always)]
    fn error_at_grid(&self, x: f64) -> f64 {
        let (i, w) = self.nearest_grid(x);
        let (value, slope) = self.errors[i];
        w * slope + value
    }

    /// Half means at a detuning, Hz (linear interpolation, periodic).
    pub fn at(&self, detuning_hz: f64) -> [f64; 2] {
        let (i, j, w) = self.locate_grid(detuning_hz / self.step_hz + self.grid_offset());
        let (a, b) = (self.points[i], self.points[j]);
        [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
    }

    /// Demodulated error (up minus down) at a detuning, Hz.
    #[inline(always)]
    pub fn error(&self, detuning_hz: f64) -> f64 {
        self.error_at_grid(detuning_hz / self.step_hz + self.grid_offset())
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
        Self::from_points(points, self.step_hz)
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
    linewidth_hz: f64,
    period_s: f64,
    /// Detector noise of each direction's demodulated error per period (see
    /// [`FastOptics::set_noise`]).
    detector_sd: [f64; 2],
    rng: NoiseSource,
    fused: bool,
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
            linewidth_hz,
            period_s: timing.period_s(),
            detector_sd: [0.0; 2],
            fused: crate::field::has_fma(),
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

    /// Noise-free half sums for a period (for the detector noise level).
    pub fn half_sums(&self, drive: &PeriodDrive) -> HalfSums {
        let mut out = HalfSums::default();
        for d in 0..2 {
            let [up, down] = self.table_of(d).at(self.detuning_hz(drive, 0.0, d));
            out.sums[d] = [up * self.samples_per_half, down * self.samples_per_half];
        }
        out
    }

    /// Sets the white noise of the demodulated errors at the current operating point
    /// (refreshed once per output sample): the detector's (`detector_sd`, from
    /// [`crate::Gyro`]'s detector) and the laser's frequency noise at the modulation's odd
    /// harmonics. The latter: with slopes s_up, s_down of the mean intensity against detuning
    /// in the two halves, the demodulated error picks up (2/T)∫sq(t)·(s̄ + s_d·sq(t))·ν(t)dt of
    /// frequency noise ν, s̄ = (s_up + s_down)/2. The s_d part is the period's mean frequency
    /// (drawn in the loop); the s̄ part, zero at the symmetric lock point and growing with the
    /// detuning, demodulates the noise at f_m, 3f_m, … to DC: variance 2·s̄²·S_ν/T with the
    /// one-sided S_ν = Δν/π (slopes from the table's half means). What it leaves out, the
    /// cavity's dynamic response to the noise within each half, leaves the fast engine's
    /// output noise 13 % (0 °/s) to 30 % (50 °/s) below the field engine's for the paper's
    /// gyro; its mean output, which tests compare, is unaffected.
    pub fn set_noise(&mut self, detector_sd: [f64; 2], drive: &PeriodDrive) {
        let harmonic = (2.0 * self.linewidth_hz / PI / self.period_s).sqrt();
        for (d, sd) in self.detector_sd.iter_mut().enumerate() {
            let table = self.spread[d].as_ref().unwrap_or(&self.table);
            let detuning = drive.laser_hz + self.shift_hz[d] - drive.resonance_hz[d];
            let h = table.step_hz;
            let mean = |x: f64| {
                let [up, down] = table.at(x);
                0.5 * (up + down)
            };
            let s_mean = (mean(detuning + h) - mean(detuning - h)) / (2.0 * h);
            *sd = detector_sd[d].hypot(harmonic * s_mean);
        }
    }

    #[inline(always)]
    fn table_of(&self, d: usize) -> &DiscriminantTable {
        self.spread[d].as_ref().unwrap_or(&self.table)
    }

    #[inline(always)]
    fn detuning_hz(&self, drive: &PeriodDrive, noise_hz: f64, d: usize) -> f64 {
        drive.laser_hz + noise_hz + self.shift_hz[d] - drive.resonance_hz[d]
    }

    /// `periods` modulation periods at a constant operating point (resonances fixed, lock
    /// running): the sums of the [CW, CCW] demodulated errors. The same physics as
    /// [`Self::run_period`] and the lock's update, in a loop whose only serial chain is the CW
    /// lock (lookup, filter, controller), kept in table-grid units; with fused multiply-add
    /// when the CPU has it (it rounds differently in the last bit, see the `field` engine).
    pub fn run_steady(
        &mut self,
        lock: &mut Lock,
        resonance_hz: [f64; 2],
        periods: usize,
    ) -> [f64; 2] {
        #[cfg(target_arch = "x86_64")]
        if self.fused {
            // SAFETY: `fused` is true only when the CPU reported FMA.
            return unsafe { self.run_steady_fma(lock, resonance_hz, periods) };
        }
        self.steady_loop(lock, resonance_hz, periods, |a, b, c| a * b + c)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "fma")]
    fn run_steady_fma(
        &mut self,
        lock: &mut Lock,
        resonance_hz: [f64; 2],
        periods: usize,
    ) -> [f64; 2] {
        self.steady_loop(lock, resonance_hz, periods, f64::mul_add)
    }

    #[inline(always)]
    fn steady_loop(
        &mut self,
        lock: &mut Lock,
        resonance_hz: [f64; 2],
        periods: usize,
        mul_add: impl Fn(f64, f64, f64) -> f64,
    ) -> [f64; 2] {
        let inv_step = 1.0 / self.table.step_hz;
        let tables = [0, 1].map(|d| self.spread[d].as_ref().unwrap_or(&self.table));
        let rng = &mut self.rng;
        let base = [0, 1]
            .map(|d| (self.shift_hz[d] - resonance_hz[d]) * inv_step + tables[d].grid_offset());
        let (alpha, beta) = (lock.alpha, lock.period_over_integral);
        let gain = lock.gain_hz * inv_step;
        let free = lock.free_running_hz * inv_step;
        let laser_sigma = self.laser_sigma_hz * inv_step;
        let sd = self.detector_sd;
        let (mut y, mut integral) = (lock.filtered, lock.integral);
        let g1 = gain * (1.0 + beta);
        let mut sums = [0.0; 2];
        let error = |table: &DiscriminantTable, x: f64| {
            let (i, w) = table.nearest_grid(x);
            let (value, slope) = table.errors[i];
            mul_add(w, slope, value)
        };
        // The CCW detector noise feeds nothing back: its sum over the periods is one draw.
        sums[1] += sd[1] * (periods as f64).sqrt() * rng.normal();
        // x: the CW light's position on the table grid, laser frequency noise included.
        let mut x = free + gain * (y + integral) + laser_sigma * rng.normal() + base[0];
        let ccw_offset = base[1] - base[0];
        let mut normals = [0.0; 4];
        for k in 0..periods {
            if k % 2 == 0 {
                normals = rng.normal4();
            }
            let pair = 2 * (k % 2);
            let cw_noise = sd[0] * normals[pair];
            let next_noise = laser_sigma * normals[pair + 1];
            let cw = error(tables[0], x);
            let ccw = error(tables[1], x + ccw_offset);
            // The loop's update, arranged so the serial chain x -> lookup -> x is the lookup
            // and one multiply-add: with y' = (1-α)y + α(e + n) and the laser
            // free + gain·(integral + β·y') + gain·y', the next position is
            // x' = gain·(1+β)·α·e + (everything that does not depend on e).
            let y_rest = mul_add(1.0 - alpha, y, alpha * cw_noise);
            let x_rest = mul_add(gain, integral, free) + mul_add(g1, y_rest, next_noise + base[0]);
            x = mul_add(g1 * alpha, cw, x_rest);
            y = mul_add(alpha, cw, y_rest);
            integral = mul_add(beta, y, integral);
            sums[0] += cw + cw_noise;
            sums[1] += ccw;
        }
        lock.filtered = y;
        lock.integral = integral;
        sums
    }

    /// One modulation period: the [CW, CCW] demodulated errors with their noise.
    #[inline]
    pub fn run_period(&mut self, drive: &PeriodDrive) -> [f64; 2] {
        let noise_hz = if self.laser_sigma_hz > 0.0 {
            self.laser_sigma_hz * self.rng.normal()
        } else {
            0.0
        };
        let mut out = [0.0; 2];
        for (d, e) in out.iter_mut().enumerate() {
            *e = self.table_of(d).error(self.detuning_hz(drive, noise_hz, d));
            if self.detector_sd[d] > 0.0 {
                *e += self.detector_sd[d] * self.rng.normal();
            }
        }
        out
    }
}
