//! The CCW loop of a closed-loop gyro (`loop.ccw = "closed"`): the CCW demodulated error drives
//! an accumulation filter and PI controller (the laser lock's structure, [`Lock`]) whose output
//! is the frequency word of a digital serrodyne on PM2. The word, `serrodyne_bits` wide, is
//! rounded from the controller and held for the next modulation period; it shifts the CCW light
//! by word/(2^bits/clock) Hz, and its mean over a sample is the output, in counts.
//!
//! An ideal serrodyne (reset exactly 2π, instantaneous) shifts the light exactly, which both
//! engines take as a shift of the CCW resonance the other way (the field recursion is invariant
//! under that substitution). A real one (the reset's amplitude error and flyback) runs on the
//! `field` engine only, which applies its waveform to the CCW light ([`CcwLoop::serrodyne`],
//! phase continuous across periods).
//!
//! What a real reset does (`tests/closed_loop.rs`, where a delay-equation integration written
//! apart reproduces the field engine's outputs, and the outputs converge in the sub-grids, so
//! none of this is the sampling): averaged over where the reset falls in the triangle period,
//! the beats between the serrodyne's orders vanish exactly and the orders' sum Σ P_n·e(n·f - f_in)
//! holds (a = 0.95: about +830 ppm). But the reset's error depends strongly on its place
//! relative to the triangle's turns (from -680 to +260 Hz of equivalent shift at a = 0.95 and
//! f_m/6 = 8.4 kHz, -7 Hz on average), so
//! where the input brings the shift near a rational multiple f_m·p/q of the modulation
//! frequency the loop locks the reset to the triangle and the output sticks at f_m·p/q, over
//! bands that grow with the reset's error: at a = 0.95 or a 100 ns flyback every paper rate
//! within ±40 °/s sits at f_m/6, f_m/3, f_m/2 or 2f_m/3 (+2.58 %), where bands meet the state
//! depends on the path. This is the closed-loop gyro's dead-zone mechanism (a reset synchronous
//! with the demodulation), which the orders' average cannot show: hence the `fast` engine
//! refuses a real reset.

use rfog_config::CcwLockSection;
use rfog_physics::serrodyne::RampWaveform;
use rfog_physics::LockLoop;

use crate::lock::Lock;
use crate::waveform::RampSignal;

/// State of the CCW loop.
#[derive(Debug, Clone)]
pub(crate) struct CcwLoop {
    lock: Lock,
    counts_per_hz: f64,
    max_word: f64,
    /// The frequency word in force, counts.
    word: f64,
    /// The ramp's reset height over 2π and its flyback time, s.
    amplitude_ratio: f64,
    flyback_s: f64,
    /// Position of the ramp in its period at the start of the next modulation period.
    position: f64,
}

impl CcwLoop {
    /// A cold loop (word 0) for the section and modulation period.
    pub(crate) fn new(section: &CcwLockSection, period_s: f64) -> Self {
        let counts_per_hz = section.counts_per_hz();
        Self {
            lock: Lock::with_gains(
                section.accumulation_time_s,
                section.proportional_gain_hz,
                section.integral_time_s,
                period_s,
            ),
            counts_per_hz,
            max_word: (section.max_shift_hz() * counts_per_hz).floor(),
            word: 0.0,
            amplitude_ratio: 1.0 + section.amplitude_error,
            flyback_s: section.flyback_s,
            position: 0.0,
        }
    }

    /// The loop's continuous-time model for a discriminant slope K2 per Hz.
    pub(crate) fn model(section: &CcwLockSection, discriminant_per_hz: f64) -> LockLoop {
        LockLoop {
            discriminant_per_hz,
            proportional_gain_hz: section.proportional_gain_hz,
            accumulation_time_s: section.accumulation_time_s,
            integral_time_s: section.integral_time_s,
        }
    }

    /// Whether the serrodyne resets exactly by 2π and at once (an exact shift).
    pub(crate) fn is_ideal(&self) -> bool {
        self.amplitude_ratio == 1.0 && self.flyback_s == 0.0
    }

    /// The word in force, counts.
    pub(crate) fn word(&self) -> f64 {
        self.word
    }

    /// The shift of the CCW light now, Hz.
    pub(crate) fn shift_hz(&self) -> f64 {
        self.word / self.counts_per_hz
    }

    /// The real serrodyne's waveform at the present word and its position at the period's start
    /// (`None` for an ideal one or a zero word): a rising ramp for a positive shift, falling for
    /// a negative one, on the CCW modulator only.
    pub(crate) fn serrodyne(&self) -> Option<(RampSignal, f64)> {
        let f = self.shift_hz();
        if self.is_ideal() || f == 0.0 {
            return None;
        }
        let signal = RampSignal {
            frequency_hz: f.abs(),
            waveform: RampWaveform {
                amplitude_ratio: self.amplitude_ratio,
                flyback_fraction: self.flyback_s * f.abs(),
            },
            ramp_sign: f.signum(),
            direction_gain: [0.0, 1.0],
        };
        Some((signal, self.position))
    }

    /// Takes one period's CCW demodulated error and sets the word for the next period, after
    /// moving the ramp on by the period at the word in force.
    pub(crate) fn update(&mut self, error: f64, period_s: f64) {
        self.position = (self.position + self.shift_hz().abs() * period_s).fract();
        self.lock.update(error);
        let word = (self.lock.command_hz() * self.counts_per_hz).round();
        self.word = word.clamp(-self.max_word, self.max_word);
    }
}
