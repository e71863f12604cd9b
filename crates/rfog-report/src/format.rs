//! Number formatting for tables, legends and labels.

/// `x` with `decimals` decimals, a true minus sign, and `—` for a non-finite value.
pub fn fixed(x: f64, decimals: usize) -> String {
    if !x.is_finite() {
        return "\u{2014}".to_owned();
    }
    let s = format!("{x:.decimals$}");
    let zero = s
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.');
    if zero {
        s.trim_start_matches('-').to_owned()
    } else {
        s.replace('-', "\u{2212}")
    }
}

/// `x` with `significant` significant digits (plain notation from 1e-4 to 1e9, else `1.23e-7`).
pub fn significant(x: f64, significant: usize) -> String {
    if !x.is_finite() {
        return "\u{2014}".to_owned();
    }
    if x == 0.0 {
        return "0".to_owned();
    }
    let magnitude = x.abs().log10().floor() as i32;
    if !(-4..9).contains(&magnitude) {
        let s = format!("{:.*e}", significant.saturating_sub(1), x);
        return s.replace('-', "\u{2212}");
    }
    let decimals = (significant as i32 - 1 - magnitude).max(0) as usize;
    fixed(x, decimals)
}

/// An optional value formatted by `f`, or `—`.
pub fn or_dash(x: Option<f64>, f: impl Fn(f64) -> String) -> String {
    x.map_or_else(|| "\u{2014}".to_owned(), f)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats() {
        assert_eq!(fixed(-1.5, 2), "\u{2212}1.50");
        assert_eq!(fixed(-0.0001, 2), "0.00");
        assert_eq!(fixed(f64::NAN, 2), "\u{2014}");
        assert_eq!(significant(141_005.4, 6), "141005");
        assert_eq!(significant(0.002_634, 3), "0.00263");
        assert_eq!(significant(-2.5e-7, 2), "\u{2212}2.5e\u{2212}7");
        assert_eq!(significant(0.0, 3), "0");
        assert_eq!(or_dash(None, |x| fixed(x, 1)), "\u{2014}");
    }
}
