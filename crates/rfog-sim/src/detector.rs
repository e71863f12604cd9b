//! Photodetectors, ADC and the square-wave demodulator, per triangle half.
//!
//! The ADC samples each direction once per field step (M/τ samples per second). The
//! demodulator sums the samples of each triangle half and takes the difference, so what reaches
//! the loop and the output is a sum of M·N/2 samples per half. The detector noise is white and
//! gaussian, so that sum's noise is gaussian with the summed variance; the twin draws it once per
//! half instead of once per sample, exactly in distribution:
//! - thermal: the preamplifier's input current noise over the Nyquist band B = f_adc/2;
//! - shot: 2e·I·B per sample, summed over the half's actual photocurrent;
//! - RIN: the laser's relative intensity noise over B, the same draw for both directions (one
//!   laser) and proportional to each direction's signal;
//! - quantization: a dithered ADC (the analog noise per sample above half an LSB, see
//!   [`Detector::dither_lsb`]) adds white error of variance LSB²/12 per sample.
//!
//! The demodulated value is normalized to the resonance's peak signal: a fixed digital gain set
//! from the nominal optical power, so power fluctuations reach the output as they would.

use rfog_config::GyroConfig;

use crate::field::HalfSums;
use crate::noise::NoiseSource;
use crate::timing::Timing;
use crate::SimError;

const ELECTRON_CHARGE_C: f64 = 1.602_176_634e-19;

/// The two detection chains and the demodulator.
#[derive(Debug, Clone)]
pub struct Detector {
    noise_on: bool,
    samples_per_half: f64,
    peak_v: f64,
    /// Thermal plus quantization variance per sample, V².
    sample_variance_v2: f64,
    /// Shot-noise variance per sample per unit normalized intensity, V².
    shot_variance_v2: f64,
    /// RIN relative variance per sample.
    rin_variance: f64,
    lsb_v: f64,
    rng: NoiseSource,
}

impl Detector {
    /// Detection for a configuration; `peak_transmission` is the resonator's on-resonance power
    /// transmission. Refuses an ADC that the resonance peak would clip.
    pub fn new(
        config: &GyroConfig,
        timing: &Timing,
        peak_transmission: f64,
        seed: u64,
    ) -> Result<Self, SimError> {
        let d = &config.detector;
        let bandwidth_hz = timing.adc_rate_hz() / 2.0;
        // The Y branch splits the laser between the two directions.
        let peak_w = config.laser.power_w / 2.0 * peak_transmission;
        let peak_a = d.responsivity_a_per_w * peak_w;
        let z = d.transimpedance_v_per_a;
        let peak_v = peak_a * z;
        if peak_v >= d.adc_full_scale_v {
            return Err(SimError::Config {
                key: "detector.adc_full_scale_v",
                value: d.adc_full_scale_v.to_string(),
                message: format!(
                    "the resonance peak gives {peak_v:.3} V at the ADC, which would clip \
                     (lower detector.transimpedance_v_per_a or laser.power_w)"
                ),
            });
        }
        let lsb_v = d.adc_full_scale_v / 2f64.powi(d.adc_bits as i32);
        let thermal_v2 = (d.thermal_noise_a_per_rthz * z).powi(2) * bandwidth_hz;
        Ok(Self {
            noise_on: d.noise,
            samples_per_half: timing.samples_per_half() as f64,
            peak_v,
            sample_variance_v2: thermal_v2 + lsb_v * lsb_v / 12.0,
            shot_variance_v2: 2.0 * ELECTRON_CHARGE_C * peak_a * bandwidth_hz * z * z,
            rin_variance: 10f64.powf(config.laser.rin_db_per_hz / 10.0) * bandwidth_hz,
            lsb_v,
            rng: NoiseSource::new(seed, "detectors"),
        })
    }

    /// Analog noise per sample with no light (thermal only), in ADC LSBs: the additive
    /// quantization model holds when the noise at the signal level is above about 0.5.
    pub fn dither_lsb(&self) -> f64 {
        (self.sample_variance_v2 - self.lsb_v * self.lsb_v / 12.0).sqrt() / self.lsb_v
    }

    /// Standard deviation of each direction's demodulated error from these noise sources, for
    /// half sums like `s` (the `fast` engine draws it once per period; it treats the RIN of the
    /// two directions as independent).
    pub fn demod_sd(&self, s: &HalfSums) -> [f64; 2] {
        if !self.noise_on {
            return [0.0; 2];
        }
        let n = self.samples_per_half;
        [0, 1].map(|d| {
            let [up, down] = s.sums[d];
            let independent =
                2.0 * n * self.sample_variance_v2 + self.shot_variance_v2 * (up + down);
            let rin = self.peak_v.powi(2) * self.rin_variance / n * (up * up + down * down);
            (independent + rin).sqrt() / (n * self.peak_v)
        })
    }

    /// Demodulated [CW, CCW] errors, normalized: (Σ up-half - Σ down-half)/(samples·peak).
    pub fn demodulate(&mut self, s: &HalfSums) -> [f64; 2] {
        if !self.noise_on {
            return [0, 1].map(|d| (s.sums[d][0] - s.sums[d][1]) / self.samples_per_half);
        }
        let rin = [self.rng.normal(), self.rng.normal()];
        let rin_scale = (self.rin_variance / self.samples_per_half).sqrt();
        let mut out = [0.0; 2];
        for (d, value) in out.iter_mut().enumerate() {
            let mut half_v = [0.0; 2];
            for (h, v) in half_v.iter_mut().enumerate() {
                let sum = s.sums[d][h];
                let variance =
                    self.samples_per_half * self.sample_variance_v2 + self.shot_variance_v2 * sum;
                *v = self.peak_v * sum * (1.0 + rin_scale * rin[h])
                    + variance.sqrt() * self.rng.normal();
            }
            *value = (half_v[0] - half_v[1]) / (self.samples_per_half * self.peak_v);
        }
        out
    }
}
