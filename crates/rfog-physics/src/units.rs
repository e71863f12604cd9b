//! Unit conversions used at the boundaries (config keys and CLI values carry their unit in the name).

/// Speed of light in vacuum, m/s.
pub const SPEED_OF_LIGHT_M_S: f64 = 299_792_458.0;

/// Earth's rotation rate, rad/s (sidereal day).
pub const EARTH_RATE_RAD_S: f64 = 7.292_115e-5;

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
}
