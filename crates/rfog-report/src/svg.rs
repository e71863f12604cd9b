//! A small SVG writer: deterministic number formatting and escaped text.

use std::fmt::Write;

use crate::escape::escape;

/// Formats a coordinate with at most two decimals, without trailing zeros or `-0`.
pub fn num(x: f64) -> String {
    let s = format!("{:.2}", x);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    match s {
        "-0" | "" => "0".to_owned(),
        s => s.to_owned(),
    }
}

/// Horizontal anchoring of a text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Anchor {
    /// The text starts at x.
    Start,
    /// The text is centred on x.
    Middle,
    /// The text ends at x.
    End,
}

impl Anchor {
    fn name(self) -> &'static str {
        match self {
            Anchor::Start => "start",
            Anchor::Middle => "middle",
            Anchor::End => "end",
        }
    }
}

/// An SVG document or fragment being written.
#[derive(Debug, Default)]
pub struct Svg {
    buf: String,
}

impl Svg {
    /// The markup written so far.
    pub fn finish(self) -> String {
        self.buf
    }

    /// Writes raw, already safe markup.
    pub fn raw(&mut self, markup: &str) {
        self.buf.push_str(markup);
    }

    /// Opens a group with a class.
    pub fn open_group(&mut self, class: &str) {
        let _ = write!(self.buf, r#"<g class="{}">"#, escape(class));
    }

    /// Opens a group with a class and extra, already safe attributes.
    pub fn open_group_with(&mut self, class: &str, attributes: &str) {
        let _ = write!(self.buf, r#"<g class="{}" {attributes}>"#, escape(class));
    }

    /// Closes the innermost group.
    pub fn close_group(&mut self) {
        self.buf.push_str("</g>");
    }

    /// A straight line; `style` is already safe attribute markup.
    pub fn line(&mut self, (x1, y1): (f64, f64), (x2, y2): (f64, f64), style: &str) {
        let _ = write!(
            self.buf,
            r#"<line x1="{}" y1="{}" x2="{}" y2="{}" {style}/>"#,
            num(x1),
            num(y1),
            num(x2),
            num(y2)
        );
    }

    /// A polyline through `points` as a path; nothing for fewer than two points.
    pub fn polyline(&mut self, points: &[(f64, f64)], style: &str) {
        if points.len() < 2 {
            return;
        }
        let mut d = String::new();
        for (i, (x, y)) in points.iter().enumerate() {
            let _ = write!(
                d,
                "{}{},{}",
                if i == 0 { 'M' } else { 'L' },
                num(*x),
                num(*y)
            );
        }
        let _ = write!(self.buf, r#"<path d="{d}" fill="none" {style}/>"#);
    }

    /// A circle.
    pub fn circle(&mut self, (x, y): (f64, f64), r: f64, style: &str) {
        let _ = write!(
            self.buf,
            r#"<circle cx="{}" cy="{}" r="{}" {style}/>"#,
            num(x),
            num(y),
            num(r)
        );
    }

    /// A rectangle.
    pub fn rect(&mut self, (x, y): (f64, f64), (w, h): (f64, f64), style: &str) {
        let _ = write!(
            self.buf,
            r#"<rect x="{}" y="{}" width="{}" height="{}" {style}/>"#,
            num(x),
            num(y),
            num(w),
            num(h)
        );
    }

    /// A text with a class, escaped, at `size_px`, optionally rotated by -90° about its anchor.
    pub fn text(&mut self, (x, y): (f64, f64), text: &Text<'_>) {
        let rotate = if text.vertical {
            format!(r#" transform="rotate(-90 {} {})""#, num(x), num(y))
        } else {
            String::new()
        };
        let _ = write!(
            self.buf,
            r#"<text class="{}" x="{}" y="{}" font-size="{}" text-anchor="{}"{rotate}{}>{}</text>"#,
            text.class,
            num(x),
            num(y),
            num(text.size_px),
            text.anchor.name(),
            text.fill
                .map(|f| format!(r#" fill="{f}""#))
                .unwrap_or_default(),
            escape(text.content)
        );
    }
}

/// A text to place.
#[derive(Debug, Clone, Copy)]
pub struct Text<'a> {
    /// The characters, unescaped.
    pub content: &'a str,
    /// Class of the element (safe, from this crate).
    pub class: &'static str,
    /// Font size, px.
    pub size_px: f64,
    /// Horizontal anchoring.
    pub anchor: Anchor,
    /// Rotated by -90° (reads bottom to top).
    pub vertical: bool,
    /// Fill colour (safe, from this crate); `None` inherits.
    pub fill: Option<&'static str>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_short_and_stable() {
        assert_eq!(num(1.0), "1");
        assert_eq!(num(-0.001), "0");
        assert_eq!(num(12.345), "12.35");
        assert_eq!(num(-3.10), "-3.1");
        assert_eq!(num(100.0), "100");
    }

    #[test]
    fn text_is_escaped() {
        let mut svg = Svg::default();
        svg.text(
            (1.0, 2.0),
            &Text {
                content: "a<b & \"c\"",
                class: "label",
                size_px: 12.0,
                anchor: Anchor::Middle,
                vertical: true,
                fill: None,
            },
        );
        assert_eq!(
            svg.finish(),
            r#"<text class="label" x="1" y="2" font-size="12" text-anchor="middle" transform="rotate(-90 1 2)">a&lt;b &amp; &quot;c&quot;</text>"#
        );
    }
}
