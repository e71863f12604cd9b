//! The CCW loop of a closed-loop gyro (`loop.ccw = "closed"`): the CCW demodulated error drives
//! an accumulation filter and PI controller (the laser lock's structure, [`Lock`]) whose output
//! is the frequency word of a digital serrodyne on PM2. The word, `serrodyne_bits` wide, is
//! rounded from the controller and held for the next modulation period; it shifts the CCW light
//! by word/(2^bits/clock) Hz, and its mean over a sample is the output, in counts.
//!
//! An ideal serrodyne (reset exactly 2π, instantaneous) shifts the light exactly, which both
//! engines take as a shift of the CCW resonance the other way (the field recursion is invariant
//! under that substitution). A real one (the reset's amplitude error and flyback) spreads the
//! light over serrodyne orders n·f with powers P_n ([`SerrodyneSpectrum`]); the `fast` engine
//! sums the table's error over the strongest of them each period (see [`CcwLoop::orders`]).

use rfog_config::CcwLockSection;
use rfog_physics::serrodyne::{RampWaveform, SerrodyneSpectrum};
use rfog_physics::LockLoop;

use crate::lock::Lock;

/// Orders weaker than this fraction of the light are left out of the CCW light's sum (the kept
/// powers are rescaled to one).
const ORDER_POWER_FLOOR: f64 = 1e-6;

/// The strongest orders, summed exactly every period; the weaker rest (each well below 1e-3 of
/// the light) is linearized about each output sample's first period
/// ([`crate::fast::SpreadTail`]).
pub(crate) const NEAR_ORDERS: usize = 16;

/// Most orders computed on each side of the carrier (a slow ramp would need millions).
const MAX_ORDER: i64 = 4096;

/// Change of the shift after which the orders are recomputed, relative and absolute (Hz): the
/// orders' powers move with the flyback fraction flyback·f only (their offsets n·f are taken at
/// the present shift every period), 5 Hz moving it by 5e-7 for a 0.1 µs flyback.
const ORDERS_REFRESH: (f64, f64) = (1e-3, 5.0);

/// A serrodyne order: (n, power).
pub(crate) type Order = (f64, f64);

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
    /// (n, P_n) of the serrodyne at `orders_at_hz`, strongest first; empty until first asked.
    orders: Vec<Order>,
    orders_at_hz: f64,
    fsr_hz: f64,
}

impl CcwLoop {
    /// A cold loop (word 0) for the section, modulation period and free spectral range.
    pub(crate) fn new(section: &CcwLockSection, period_s: f64, fsr_hz: f64) -> Self {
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
            orders: Vec::new(),
            orders_at_hz: 0.0,
            fsr_hz,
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

    /// Takes one period's CCW demodulated error and sets the word for the next period.
    pub(crate) fn update(&mut self, error: f64) {
        self.lock.update(error);
        let word = (self.lock.command_hz() * self.counts_per_hz).round();
        self.word = word.clamp(-self.max_word, self.max_word);
    }

    /// The CCW light's orders for the present shift, strongest first (the first
    /// [`NEAR_ORDERS`] are the near ones): (n, power) with the light of order n shifted by
    /// n·shift. Recomputed when the shift has moved by more than [`ORDERS_REFRESH`]
    /// since the last time. The spectrum of a rising ramp at |shift| (a negative shift is the
    /// falling ramp, whose order n is the rising one's -n, at -n·|shift| = n·shift), over
    /// orders out to several FSRs and three times the flyback's sweep, at most [`MAX_ORDER`].
    /// Also says whether they were recomputed.
    pub(crate) fn orders(&mut self) -> (&[Order], &[Order], bool) {
        let shift = self.shift_hz();
        let (relative, absolute_hz) = ORDERS_REFRESH;
        let moved = (shift - self.orders_at_hz).abs()
            > (relative * self.orders_at_hz.abs()).max(absolute_hz);
        let renew = self.orders.is_empty() || moved;
        if renew {
            self.orders_at_hz = shift;
            let f = shift.abs();
            if f == 0.0 {
                self.orders = vec![(0.0, 1.0)];
                return (&self.orders, &[], true);
            }
            let waveform = RampWaveform {
                amplitude_ratio: self.amplitude_ratio,
                flyback_fraction: (self.flyback_s * f).min(0.49),
            };
            let sweep_hz = if self.flyback_s > 0.0 {
                1.0 / self.flyback_s
            } else {
                0.0
            };
            let reach_hz = (3.0 * sweep_hz).max(4.0 * self.fsr_hz);
            let max_order = ((reach_hz / f).ceil() as i64).min(MAX_ORDER);
            let spectrum = SerrodyneSpectrum::new(waveform, max_order);
            let mut orders = spectrum.orders;
            orders.sort_by(|a, b| b.1.total_cmp(&a.1));
            let total: f64 = orders.iter().map(|o| o.1).sum();
            let mut kept = 0.0;
            let mut chosen = Vec::new();
            for (n, p) in orders {
                if kept >= total * (1.0 - ORDER_POWER_FLOOR) {
                    break;
                }
                kept += p;
                chosen.push((n as f64, p));
            }
            chosen.iter_mut().for_each(|o| o.1 /= kept);
            self.orders = chosen;
        }
        let (near, far) = self.orders.split_at(NEAR_ORDERS.min(self.orders.len()));
        (near, far, renew)
    }
}
