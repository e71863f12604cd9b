//! Physical plausibility of a configuration: each rule names the key it checks.

use super::GyroConfig;
use rfog_physics::signal_generator::SignalGeneratorModel;

/// A rule a value broke.
pub(super) struct Violation {
    pub key: String,
    pub value: String,
    pub message: String,
}

type Check = Result<(), Violation>;

fn fail(key: &str, value: impl ToString, message: &str) -> Check {
    Err(Violation {
        key: key.to_owned(),
        value: value.to_string(),
        message: message.to_owned(),
    })
}

fn positive(key: &str, v: f64) -> Check {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        fail(key, v, "must be a positive number")
    }
}

fn non_negative(key: &str, v: f64) -> Check {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        fail(key, v, "must be zero or positive")
    }
}

fn open_fraction(key: &str, v: f64) -> Check {
    if v > 0.0 && v < 1.0 {
        Ok(())
    } else {
        fail(key, v, "must be a fraction between 0 and 1 (exclusive)")
    }
}

fn within(key: &str, v: f64, lo: f64, hi: f64) -> Check {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        fail(key, v, &format!("must lie between {lo} and {hi}"))
    }
}

impl GyroConfig {
    pub(super) fn validate(&self) -> Check {
        if self.gyro.serial.trim().is_empty() {
            return fail("gyro.serial", "\"\"", "must not be empty");
        }
        let c = &self.coil;
        positive("coil.fiber_length_m", c.fiber_length_m)?;
        positive("coil.diameter_m", c.diameter_m)?;
        within("coil.group_index", c.group_index, 1.0, 4.0)?;
        within("coil.wavelength_nm", c.wavelength_nm, 100.0, 20_000.0)?;
        if !(c.wound_fraction > 0.0 && c.wound_fraction <= 1.0) {
            return fail("coil.wound_fraction", c.wound_fraction, "must be in (0, 1]");
        }
        if c.diameter_m * std::f64::consts::PI > c.fiber_length_m * c.wound_fraction {
            return fail(
                "coil.diameter_m",
                c.diameter_m,
                "the wound fiber is shorter than one turn of this diameter",
            );
        }

        let r = &self.resonator;
        open_fraction("resonator.coupling_in", r.coupling_in)?;
        open_fraction("resonator.coupling_out", r.coupling_out)?;
        non_negative("resonator.coupler_excess_loss_db", r.coupler_excess_loss_db)?;
        non_negative("resonator.fiber_loss_db_per_km", r.fiber_loss_db_per_km)?;
        non_negative("resonator.splice_loss_db", r.splice_loss_db)?;
        if let Some(f) = r.finesse {
            if !(f.is_finite() && f > 1.0) {
                return fail("resonator.finesse", f, "must be a number above 1");
            }
        }

        let m = &self.modulator;
        positive("modulator.v_pi_v", m.v_pi_v)?;
        positive("modulator.triangle_frequency_hz", m.triangle_frequency_hz)?;
        positive("modulator.triangle_deviation_hz", m.triangle_deviation_hz)?;
        let fsr_hz = self.coil().fsr_hz();
        if m.triangle_deviation_hz >= fsr_hz / 2.0 {
            return fail(
                "modulator.triangle_deviation_hz",
                m.triangle_deviation_hz,
                &format!(
                    "must be below half the free spectral range ({:.0} Hz)",
                    fsr_hz / 2.0
                ),
            );
        }

        let l = &self.laser;
        non_negative("laser.linewidth_hz", l.linewidth_hz)?;
        positive("laser.power_w", l.power_w)?;
        within("laser.rin_db_per_hz", l.rin_db_per_hz, -200.0, -60.0)?;
        positive(
            "laser.current_tuning_hz_per_a",
            l.current_tuning_hz_per_a.abs(),
        )?;
        if !(l.initial_detuning_hz.is_finite() && l.initial_detuning_hz.abs() < fsr_hz / 2.0) {
            return fail(
                "laser.initial_detuning_hz",
                l.initial_detuning_hz,
                &format!(
                    "must be within half a free spectral range (±{:.0} Hz) of the resonance",
                    fsr_hz / 2.0
                ),
            );
        }

        let d = &self.detector;
        positive("detector.responsivity_a_per_w", d.responsivity_a_per_w)?;
        non_negative(
            "detector.thermal_noise_a_per_rthz",
            d.thermal_noise_a_per_rthz,
        )?;
        positive("detector.transimpedance_v_per_a", d.transimpedance_v_per_a)?;
        within("detector.adc_bits", f64::from(d.adc_bits), 4.0, 32.0)?;
        positive("detector.adc_full_scale_v", d.adc_full_scale_v)?;

        let lp = &self.lock;
        positive("loop.accumulation_time_s", lp.accumulation_time_s)?;
        positive("loop.proportional_gain_a", lp.proportional_gain_a)?;
        positive("loop.integral_time_s", lp.integral_time_s)?;

        let o = &self.output;
        positive("output.rate_hz", o.rate_hz)?;
        if o.rate_hz > m.triangle_frequency_hz {
            return fail(
                "output.rate_hz",
                o.rate_hz,
                "must not exceed the triangle modulation frequency (one demodulated value per period)",
            );
        }
        if !(o.gain_counts.is_finite() && o.gain_counts != 0.0) {
            return fail(
                "output.gain_counts",
                o.gain_counts,
                "must be a non-zero number",
            );
        }

        let sg = &self.signal_generator;
        if sg.model == SignalGeneratorModel::Custom {
            if sg.max_amplitude_vpp.is_none() {
                return fail(
                    "signal_generator.max_amplitude_vpp",
                    "(missing)",
                    "a custom signal generator needs its amplitude limit",
                );
            }
            if sg.max_frequency_hz.is_none() {
                return fail(
                    "signal_generator.max_frequency_hz",
                    "(missing)",
                    "a custom signal generator needs its frequency limit",
                );
            }
        }
        if let Some(v) = sg.max_amplitude_vpp {
            positive("signal_generator.max_amplitude_vpp", v)?;
        }
        if let Some(v) = sg.max_frequency_hz {
            positive("signal_generator.max_frequency_hz", v)?;
        }
        if let Some(v) = sg.amplitude_vpp {
            positive("signal_generator.amplitude_vpp", v)?;
        }
        non_negative("signal_generator.flyback_s", sg.flyback_s)?;
        within(
            "signal_generator.amplitude_error",
            sg.amplitude_error,
            -0.5,
            0.5,
        )?;
        within(
            "signal_generator.frequency_error_ppm",
            sg.frequency_error_ppm,
            -1e5,
            1e5,
        )?;

        let t = &self.turntable;
        positive("turntable.max_rate_deg_s", t.max_rate_deg_s)?;
        positive(
            "turntable.max_acceleration_deg_s2",
            t.max_acceleration_deg_s2,
        )?;
        within("turntable.rate_error_ppm", t.rate_error_ppm, -1e5, 1e5)?;
        within("turntable.ripple_fraction", t.ripple_fraction, 0.0, 0.5)?;
        within("turntable.latitude_deg", t.latitude_deg, -90.0, 90.0)?;
        non_negative(
            "turntable.vibration_jitter_hz_per_deg_s",
            t.vibration_jitter_hz_per_deg_s,
        )?;
        positive("turntable.vibration_frequency_hz", t.vibration_frequency_hz)?;

        let s = &self.simulation;
        within(
            "simulation.substeps_per_round_trip",
            f64::from(s.substeps_per_round_trip),
            1.0,
            64.0,
        )?;
        within("simulation.warm_up_s", s.warm_up_s, 0.0, 10.0)?;
        Ok(())
    }
}
