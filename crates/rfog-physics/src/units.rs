//! Unit conversions used at the boundaries (config keys and CLI values carry their unit in the name).

/// Speed of light in vacuum, m/s.
pub const SPEED_OF_LIGHT_M_S: f64 = 299_792_458.0;

/// Earth's rotation rate, rad/s (sidereal day).
pub const EARTH_RATE_RAD_S: f64 = 7.292_115e-5;

/// Seconds per hour: a rate in °/s times this is °/h.
pub const SECONDS_PER_HOUR: f64 = 3600.0;
/// √(s/h): an angle random walk in °/√s times this is °/√h.
pub const SQRT_SECONDS_PER_HOUR: f64 = 60.0;
/// (s/h)^1.5: a rate random walk in °/s/√s times this is °/h/√h.
pub const SECONDS_PER_HOUR_POW_1_5: f64 = 216_000.0;

/// Degrees per second to degrees per hour.
pub fn deg_s_to_deg_h(rate_deg_s: f64) -> f64 {
    rate_deg_s * SECONDS_PER_HOUR
}

/// Degrees per second to radians per second.
pub fn deg_s_to_rad_s(rate_deg_s: f64) -> f64 {
    rate_deg_s.to_radians()
}

/// Radians per second to degrees per second.
pub fn rad_s_to_deg_s(rate_rad_s: f64) -> f64 {
    rate_rad_s.to_degrees()
}

/// Power ratio in decibels to a linear power transmission (a loss of `db` dB).
pub fn db_loss_to_power_transmission(loss_db: f64) -> f64 {
    10f64.powf(-loss_db / 10.0)
}

/// Earth's rate on a vertical input axis at the given latitude, °/s.
pub fn earth_rate_vertical_deg_s(latitude_deg: f64) -> f64 {
    rad_s_to_deg_s(EARTH_RATE_RAD_S) * latitude_deg.to_radians().sin()
}

/// A number as messages echo it: plain for magnitudes from 1e-5 to 1e16 (`0.25`, `141526`),
/// else shortest scientific notation (`1e300`, `-2.5e-7`), never hundreds of digits;
/// `inf`, `-inf`, `NaN` as such. The digits are the shortest that read back to the same f64.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shown(pub f64);

impl std::fmt::Display for Shown {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = self.0;
        let magnitude = v.abs();
        if !v.is_finite() || v == 0.0 || (1e-5..1e16).contains(&magnitude) {
            write!(f, "{v}")
        } else {
            write!(f, "{v:e}")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn earth_rate_at_40_north_is_about_0_0027_deg_s() {
        // 15.041 °/h · sin 40° = 9.668 °/h = 0.002686 °/s
        let r = earth_rate_vertical_deg_s(40.0);
        assert!((r - 0.002_686).abs() < 2e-6, "{r}");
    }

    #[test]
    fn db_loss() {
        assert!((db_loss_to_power_transmission(3.0103) - 0.5).abs() < 1e-4);
        assert_eq!(db_loss_to_power_transmission(0.0), 1.0);
    }

    #[test]
    fn shown_numbers_stay_short_and_exact() {
        assert_eq!(Shown(1e300).to_string(), "1e300");
        assert_eq!(Shown(-1e308).to_string(), "-1e308");
        assert_eq!(Shown(2.5e-7).to_string(), "2.5e-7");
        assert_eq!(Shown(141_526.0).to_string(), "141526");
        assert_eq!(Shown(0.1).to_string(), "0.1");
        assert_eq!(Shown(0.0).to_string(), "0");
        assert_eq!(Shown(f64::NEG_INFINITY).to_string(), "-inf");
        assert_eq!(Shown(f64::NAN).to_string(), "NaN");
        let v = 123_456_789.123_456_78;
        assert_eq!(Shown(v).to_string().parse::<f64>().unwrap(), v);
    }
}
