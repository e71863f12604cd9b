//! What the gyro's output can follow, open or closed loop: bandwidth, step response times and the
//! largest rate, from the loops' continuous-time models (`rfog_physics::LockLoop`,
//! `rfog_physics::ClosedLoopRfog`) and the resonator's discriminant.
//!
//! - Open loop the output is the CCW error: a rate step reaches it half at once (the CCW
//!   resonance) and half through the laser lock, ½·(1 + T_cw(s)); it follows the rate only as
//!   long as the CCW detuning Δf stays inside the discriminant's extremum (beyond, the output
//!   falls again: the same output stands for two rates).
//! - Closed loop the output is the serrodyne's shift, ½·(1 + T_cw)·T_ccw; it follows any rate
//!   whose split the serrodyne can make (its word and, with a flyback, a ramp period of at least
//!   2.2 flybacks), and a rate step as long as the CCW detuning stays within half a free spectral
//!   range (the discriminant's other zero), where the loop would lock to the next resonance.
//!
//! The output is the mean over each sample: its bandwidth is the loop's times the boxcar's
//! sin(πf/f_s)/(πf/f_s).

use rfog_config::{CcwMode, GyroConfig};
use rfog_physics::closed_loop::bandwidth_hz;
use rfog_physics::{ClosedLoopRfog, LockLoop, StepTimes};

use crate::timing::Timing;

/// The output's dynamics.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Dynamics {
    /// Open or closed CCW loop.
    pub mode: CcwMode,
    /// -3 dB bandwidth of rate to output before the sample mean, Hz.
    pub loop_bandwidth_hz: Option<f64>,
    /// -3 dB bandwidth of rate to output samples (with the sample mean), Hz.
    pub output_bandwidth_hz: Option<f64>,
    /// A rate step's output reaches 90 % after this long, s (before the sample mean).
    pub rise_90_s: f64,
    /// ... and stays within 1 % of it from this time on, s.
    pub settling_1pct_s: f64,
    /// Largest rate the output follows, °/s (either sign).
    pub max_rate_deg_s: f64,
    /// What sets it.
    pub max_rate_limit: &'static str,
}

/// The dynamics of a gyro (`config` as built) with its laser lock's model, and the closed-loop
/// model when the CCW loop is closed.
pub(crate) fn dynamics(
    config: &GyroConfig,
    timing: &Timing,
    lock: LockLoop,
    closed: Option<ClosedLoopRfog>,
) -> Dynamics {
    let coil = config.coil();
    let output_hz = timing.output_rate_hz();
    let boxcar = |f: f64| {
        let x = std::f64::consts::PI * f / output_hz;
        if x == 0.0 {
            1.0
        } else {
            (x.sin() / x).abs()
        }
    };
    let response = |f: f64| match &closed {
        Some(c) => c.rotation_response(f).norm(),
        None => (0.5 * (1.0 + lock.tracking_response(f))).norm(),
    };
    let step = |t: f64| match &closed {
        Some(c) => c.rotation_step(t),
        None => 0.5 * (1.0 + lock.tracking_step(t)),
    };
    // The slowest pole sets the scan: 1 % of e^{-pt} needs t = 4.6/p; scan to 20/p.
    let slowest = closed
        .iter()
        .flat_map(|c| c.ccw.poles())
        .chain(lock.poles())
        .map(|p| -p.re)
        .fold(f64::INFINITY, f64::min);
    let t_max = 20.0 / slowest;
    let times = StepTimes::of(step, 0.01, t_max / 20_000.0, t_max);
    let (max_rate_deg_s, max_rate_limit) = match (&closed, &config.lock.ccw_lock) {
        (Some(_), Some(section)) => {
            let capture = coil.rate_deg_s(coil.fsr_hz() / 2.0);
            let serrodyne = coil.rate_deg_s(section.max_shift_hz());
            if serrodyne < capture {
                (serrodyne, "serrodyne range")
            } else {
                (
                    capture,
                    "half an FSR (a step beyond locks to the next order)",
                )
            }
        }
        _ => (
            coil.rate_deg_s(discriminant_extremum_hz(config, timing)),
            "discriminant extremum",
        ),
    };
    Dynamics {
        mode: config.lock.ccw,
        loop_bandwidth_hz: bandwidth_hz(response),
        output_bandwidth_hz: bandwidth_hz(|f| response(f) * boxcar(f)),
        rise_90_s: times.map_or(f64::NAN, |t| t.rise_90_s),
        settling_1pct_s: times.map_or(f64::NAN, |t| t.settling_s),
        max_rate_deg_s,
        max_rate_limit,
    }
}

/// Detuning at which the CCW discriminant peaks, Hz: the exact periodic demodulation of the
/// resonator (closed form) scanned in 100 Hz steps over half an FSR, refined by golden section.
fn discriminant_extremum_hz(config: &GyroConfig, timing: &Timing) -> f64 {
    let resonator = config.resonator();
    let deviation = config.modulator.triangle_deviation_hz;
    let half = (timing.period_s() / 2.0 / timing.round_trip_s)
        .round()
        .max(1.0) as u32;
    let error = |d: f64| resonator.square_fm_demod_periodic(-d, deviation, half);
    let fsr = 1.0 / timing.round_trip_s;
    let step = 100.0;
    let mut best = (0.0, f64::NEG_INFINITY);
    let mut d = step;
    while d < fsr / 2.0 {
        let e = error(d);
        if e > best.1 {
            best = (d, e);
        }
        d += step;
    }
    let (mut a, mut b) = (best.0 - step, best.0 + step);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..60 {
        let (c, e) = (b - g * (b - a), a + g * (b - a));
        if error(c) > error(e) {
            b = e;
        } else {
            a = c;
        }
    }
    (a + b) / 2.0
}
