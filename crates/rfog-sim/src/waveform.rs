//! The modulation waveforms as phases: the triangle of the DSP and the sawtooth as the signal
//! generator delivers it (frequency and amplitude errors, ramp direction, finite flyback),
//! routed to the modulators by the drive configuration.
//!
//! The triangle drives both directions with the same sign. The paper wires it with opposite
//! signs on PM1 and PM2; that only inverts the CCW demodulated sign (absorbed in
//! `output.gain_counts`) and matters for backscatter, which is not modelled yet.

use std::f64::consts::PI;

use rfog_config::GyroConfig;
use rfog_physics::serrodyne::RampWaveform;
use rfog_physics::{Direction, Drive, Ramp, SawtoothSetting};

use crate::SimError;

/// Phase of the triangle at `x_s` into the modulation period (valid for x in [-T, T]): rises at
/// 2π·deviation rad/s over the first half, falls over the second (square-wave FM of ±deviation).
#[inline]
pub fn triangle_phase(x_s: f64, period_s: f64, deviation_hz: f64) -> f64 {
    let shape = if x_s < 0.0 {
        -x_s
    } else if x_s <= 0.5 * period_s {
        x_s
    } else {
        period_s - x_s
    };
    2.0 * PI * deviation_hz * shape
}

/// The sawtooth as delivered to the modulators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RampSignal {
    /// Delivered repetition frequency, Hz.
    pub frequency_hz: f64,
    /// Shape of one period (delivered amplitude over 2Vπ, flyback fraction).
    pub waveform: RampWaveform,
    /// +1 for a rising ramp (symmetry 100 %), -1 for a falling one.
    pub ramp_sign: f64,
    /// Phase per unit ramp on each direction's modulator, [CW, CCW]: the drive's wiring.
    pub direction_gain: [f64; 2],
}

impl RampSignal {
    /// The delivered waveform for a setting; `None` for an output that is off.
    pub fn new(setting: &SawtoothSetting, config: &GyroConfig) -> Result<Option<Self>, SimError> {
        let refuse = |message: String| SimError::Input {
            input: format!("{setting:?}"),
            message,
        };
        if setting.ramp == Ramp::Off {
            return Ok(None);
        }
        if !(setting.frequency_hz.is_finite() && setting.frequency_hz > 0.0) {
            return Err(refuse(
                "the ramp frequency must be a positive number".into(),
            ));
        }
        if !(setting.amplitude_vpp.is_finite() && setting.amplitude_vpp > 0.0) {
            return Err(refuse("the amplitude must be a positive number".into()));
        }
        let sg = &config.signal_generator;
        let frequency_hz = setting.frequency_hz * (1.0 + sg.frequency_error_ppm * 1e-6);
        let amplitude_vpp = setting.amplitude_vpp * (1.0 + sg.amplitude_error);
        let flyback_fraction = sg.flyback_s * frequency_hz;
        if flyback_fraction >= 0.5 {
            return Err(refuse(format!(
                "signal_generator.flyback_s = {} s is half the ramp period or more at {} Hz",
                sg.flyback_s, frequency_hz
            )));
        }
        Ok(Some(Self {
            frequency_hz,
            waveform: RampWaveform {
                amplitude_ratio: amplitude_vpp / (2.0 * config.modulator.v_pi_v),
                flyback_fraction,
            },
            ramp_sign: setting.ramp.sign(),
            direction_gain: direction_gain(config),
        }))
    }

    /// Ramp phase, rad, at position `u` in [0, 1) of its period (before the direction gain):
    /// rises to ±2π·a over (1-ε), returns over ε.
    #[inline]
    pub fn phase_at(&self, u: f64) -> f64 {
        let a = 2.0 * PI * self.waveform.amplitude_ratio * self.ramp_sign;
        let rise = 1.0 - self.waveform.flyback_fraction;
        if u < rise {
            a * u / rise
        } else {
            a * (1.0 - u) / self.waveform.flyback_fraction
        }
    }

    /// Positions in the period where the phase changes slope: the ramp's end and (at 0 ≡ 1) the
    /// flyback's end.
    pub fn breakpoints(&self) -> [f64; 2] {
        [1.0 - self.waveform.flyback_fraction, 1.0]
    }
}

/// Phase per unit ramp on [CW, CCW]. A rising ramp must look like a positive rate, which lowers
/// the CCW detuning (laser locked to CW): +1 on CW's modulator (the lock pulls the laser down by
/// f_saw) or -1 on CCW's (its light goes down by f_saw); push-pull does both (the paper's Fig. 1
/// wiring, opposite polarities on PM1 and PM2), hence twice the shift.
pub fn direction_gain(config: &GyroConfig) -> [f64; 2] {
    match (config.drive(), config.modulator.single_ramp_direction) {
        (Drive::Single, Direction::Cw) => [1.0, 0.0],
        (Drive::Single, Direction::Ccw) => [0.0, -1.0],
        (Drive::PushPull, _) => [1.0, -1.0],
    }
}
