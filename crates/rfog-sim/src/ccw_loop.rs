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
//! phase continuous across periods). The `fast` engine's serrodyne orders (Σ P_n·S(δ + n·f),
//! the beats between orders averaged out, as for the sawtooth) do not hold here: with the
//! carrier on resonance the beats are strong, the loop follows them and rectifies them, and the
//! field engine's output moved by +2.6 % at 10 °/s for a 5 % short reset where the orders gave
//! +0.08 %.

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
