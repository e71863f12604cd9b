//! Axis scales: data range to pixels, and the ticks with their labels.

/// How an axis maps data to position.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScaleKind {
    /// Linear.
    Linear,
    /// Base-10 logarithmic (positive data only).
    Log,
}

/// A tick on an axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Tick {
    /// Data value.
    pub value: f64,
    /// Label; empty for a minor tick.
    pub label: String,
}

/// A data interval mapped onto a pixel interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scale {
    kind: ScaleKind,
    /// Data interval (log10 of it for a log scale), low < high.
    low: f64,
    high: f64,
    /// Distance between labelled ticks (linear scale).
    step: f64,
    /// Pixel positions of `low` and `high`.
    from_px: f64,
    to_px: f64,
}

impl Scale {
    /// A scale covering the finite `values` (positive ones for a log scale) with a 4 % margin
    /// each side (a log scale spans at least two labelled decades); a wider interval around a
    /// single value, about [0, 1] (or 1 to 10) without values.
    pub fn fit(kind: ScaleKind, values: impl IntoIterator<Item = f64>) -> Self {
        let usable = values
            .into_iter()
            .filter(|v| v.is_finite() && (kind == ScaleKind::Linear || *v > 0.0))
            .map(|v| if kind == ScaleKind::Log { v.log10() } else { v });
        let (mut low, mut high) = usable.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(v), h.max(v))
        });
        if low > high {
            (low, high) = (0.0, 1.0);
        }
        if high - low <= 1e-9 * low.abs() {
            let pad = match kind {
                ScaleKind::Log => 0.5,
                ScaleKind::Linear if low == 0.0 => 1.0,
                ScaleKind::Linear => low.abs() * 0.1,
            };
            (low, high) = (low - pad, high + pad);
        }
        let pad = (high - low) * 0.04;
        (low, high) = (low - pad, high + pad);
        if kind == ScaleKind::Log && low.ceil() > high.floor() - 1.0 {
            // Fewer than two labelled decades inside: show the whole decades around.
            (low, high) = (low.floor(), high.ceil());
        }
        let step = nice_step((high - low) / 8.0);
        Scale {
            kind,
            low,
            high,
            step,
            from_px: 0.0,
            to_px: 1.0,
        }
    }

    /// The same scale onto the pixel interval `from_px` (low end) to `to_px` (high end).
    pub fn onto(self, from_px: f64, to_px: f64) -> Self {
        Scale {
            from_px,
            to_px,
            ..self
        }
    }

    /// Whether `value` can be placed (finite, and positive on a log scale).
    pub fn accepts(&self, value: f64) -> bool {
        value.is_finite() && (self.kind == ScaleKind::Linear || value > 0.0)
    }

    /// Pixel position of `value` (which the scale must accept).
    pub fn px(&self, value: f64) -> f64 {
        let v = match self.kind {
            ScaleKind::Linear => value,
            ScaleKind::Log => value.log10(),
        };
        self.from_px + (v - self.low) / (self.high - self.low) * (self.to_px - self.from_px)
    }

    /// The lowest and highest data value shown (what the tests check of a fitted scale).
    #[cfg(test)]
    fn domain(&self) -> (f64, f64) {
        match self.kind {
            ScaleKind::Linear => (self.low, self.high),
            ScaleKind::Log => (10f64.powf(self.low), 10f64.powf(self.high)),
        }
    }

    /// The ticks, labelled ones with their text, minor ones (log scale) with an empty label.
    pub fn ticks(&self) -> Vec<Tick> {
        match self.kind {
            ScaleKind::Linear => linear_ticks(self.low, self.high, self.step),
            ScaleKind::Log => log_ticks(self.low, self.high),
        }
    }
}

/// 1, 2 or 5 times a power of ten, at least `raw`.
fn nice_step(raw: f64) -> f64 {
    let raw = if raw > 0.0 && raw.is_finite() {
        raw
    } else {
        1.0
    };
    let power = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * power)
        .find(|s| *s >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0 * power)
}

fn linear_ticks(low: f64, high: f64, step: f64) -> Vec<Tick> {
    let first = (low / step - 1e-9).ceil() as i64;
    let last = (high / step + 1e-9).floor() as i64;
    let largest = low.abs().max(high.abs());
    // Values of 10^5 and more, or small ones, get an engineering exponent: "7.05e6".
    let exponent = if largest >= 1e5 || (largest < 1e-3 && largest > 0.0) {
        (largest.log10() / 3.0).floor() as i32 * 3
    } else {
        0
    };
    let unit = 10f64.powi(exponent);
    let decimals = (-(step / unit).log10().floor()).max(0.0) as usize;
    (first..=last)
        .map(|i| {
            let value = i as f64 * step;
            let mantissa = format!("{:.*}", decimals, value / unit);
            let mantissa = if mantissa
                .trim_start_matches('-')
                .trim_matches(['0', '.'])
                .is_empty()
            {
                "0".to_owned()
            } else {
                mantissa.replace('-', "\u{2212}")
            };
            let label = if exponent == 0 || mantissa == "0" {
                mantissa
            } else {
                format!("{mantissa}e{exponent}")
            };
            Tick { value, label }
        })
        .collect()
}

fn log_ticks(low: f64, high: f64) -> Vec<Tick> {
    let mut ticks = Vec::new();
    for decade in (low.floor() as i32)..=(high.ceil() as i32) {
        let base = 10f64.powi(decade);
        let label = if (-3..=5).contains(&decade) {
            format!("{:.*}", decade.min(0).unsigned_abs() as usize, base)
        } else {
            format!("1e{decade}")
        };
        ticks.push(Tick { value: base, label });
        ticks.extend((2..10).map(|m| Tick {
            value: f64::from(m) * base,
            label: String::new(),
        }));
    }
    // Only what lies inside (with a rounding allowance).
    let (lo, hi) = (
        10f64.powf(low) * (1.0 - 1e-9),
        10f64.powf(high) * (1.0 + 1e-9),
    );
    ticks.retain(|t| t.value >= lo && t.value <= hi);
    ticks
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(scale: &Scale) -> Vec<String> {
        scale
            .ticks()
            .into_iter()
            .filter(|t| !t.label.is_empty())
            .map(|t| t.label)
            .collect()
    }

    #[test]
    fn linear_ticks_are_round() {
        let s = Scale::fit(ScaleKind::Linear, [-50.0, 50.0]);
        assert_eq!(s.domain(), (-54.0, 54.0), "4 % margin");
        assert_eq!(labels(&s), ["\u{2212}40", "\u{2212}20", "0", "20", "40"]);
        let s = Scale::fit(ScaleKind::Linear, [0.0012, 0.0031]);
        assert_eq!(labels(&s)[..2], ["0.0015", "0.0020"]);
        let s = Scale::fit(ScaleKind::Linear, [2e-5, 9e-5]);
        assert_eq!(labels(&s)[..3], ["20e-6", "30e-6", "40e-6"]);
    }

    #[test]
    fn large_values_get_an_exponent() {
        let s = Scale::fit(ScaleKind::Linear, [-7.05e6, 7.05e6]);
        let expected = [
            "\u{2212}6e6",
            "\u{2212}4e6",
            "\u{2212}2e6",
            "0",
            "2e6",
            "4e6",
            "6e6",
        ];
        assert_eq!(labels(&s), expected);
    }

    #[test]
    fn log_ticks_label_decades() {
        let s = Scale::fit(ScaleKind::Log, [0.02, 0.0, -1.0, 300.0, f64::NAN]);
        assert_eq!(labels(&s), ["0.1", "1", "10", "100"]);
        let (lo, hi) = s.domain();
        assert!(lo < 0.02 && hi > 300.0);
        assert!(s.ticks().iter().all(|t| t.value >= lo && t.value <= hi));
        assert!(!s.accepts(0.0));
        // Less than two decades inside: the whole decades around.
        let s = Scale::fit(ScaleKind::Log, [0.3, 1.9]);
        assert_eq!(s.domain(), (0.1, 10.0));
        assert_eq!(labels(&s), ["0.1", "1", "10"]);
    }

    #[test]
    fn degenerate_input_still_gives_a_scale() {
        let s = Scale::fit(ScaleKind::Linear, [f64::NAN]).onto(0.0, 108.0);
        assert_eq!(s.domain(), (-0.04, 1.04));
        assert!((s.px(0.5) - 54.0).abs() < 1e-9);
        let s = Scale::fit(ScaleKind::Linear, [5.0, 5.0]);
        let (lo, hi) = s.domain();
        assert!(lo < 5.0 && hi > 5.0);
        let s = Scale::fit(ScaleKind::Log, []);
        assert_eq!(labels(&s), ["1", "10"]);
    }

    #[test]
    fn pixels_map_both_ends() {
        let s = Scale::fit(ScaleKind::Log, [0.3, 1.9]).onto(300.0, 0.0);
        assert!((s.px(0.1) - 300.0).abs() < 1e-9);
        assert!((s.px(10.0) - 0.0).abs() < 1e-9);
        assert!((s.px(1.0) - 150.0).abs() < 1e-9);
    }
}
