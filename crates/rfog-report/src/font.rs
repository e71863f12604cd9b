//! The embedded font: a subset of DejaVu Sans (`assets/rfog-sans.ttf`, made by
//! `assets/subset-font.sh`), used for every piece of text so that plots measure and render the
//! same on every machine.

use std::sync::OnceLock;

use base64::Engine;

/// The CSS font family every plot and the report use.
pub const FONT_FAMILY: &str = "rfog-sans";

/// The CSS `font-family` value: the embedded font, then a generic fallback for characters the
/// subset lacks.
pub const FONT_STACK: &str = "rfog-sans, sans-serif";

static FONT_TTF: &[u8] = include_bytes!("../assets/rfog-sans.ttf");

/// Advance widths, in em, of the font's characters, looked up once.
struct Metrics {
    face: ttf_parser::Face<'static>,
    units_per_em: f64,
    fallback_em: f64,
}

fn metrics() -> &'static Metrics {
    static METRICS: OnceLock<Metrics> = OnceLock::new();
    METRICS.get_or_init(|| {
        // The font is part of the source tree; a test checks it parses.
        let face = ttf_parser::Face::parse(FONT_TTF, 0).expect("embedded font parses");
        let units_per_em = f64::from(face.units_per_em());
        let fallback_em = face
            .glyph_index('0')
            .and_then(|g| face.glyph_hor_advance(g))
            .map_or(0.6, |a| f64::from(a) / units_per_em);
        Metrics {
            face,
            units_per_em,
            fallback_em,
        }
    })
}

/// Width of `text` set in the embedded font at `size_px`, px (no kerning, as the CSS asks).
/// A character outside the subset counts as wide as a digit.
pub fn text_width_px(text: &str, size_px: f64) -> f64 {
    let m = metrics();
    let em: f64 = text
        .chars()
        .map(|c| {
            m.face
                .glyph_index(c)
                .and_then(|g| m.face.glyph_hor_advance(g))
                .map_or(m.fallback_em, |a| f64::from(a) / m.units_per_em)
        })
        .sum();
    em * size_px
}

/// The `@font-face` rule that embeds the font as a data URI.
pub fn font_face_css() -> String {
    format!(
        "@font-face{{font-family:{FONT_FAMILY};font-style:normal;font-weight:400;\
         src:url(data:font/ttf;base64,{}) format('truetype');}}",
        base64::engine::general_purpose::STANDARD.encode(FONT_TTF)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_font_parses_and_measures() {
        // DejaVu Sans: '0' advances 1303/2048 em, 'i' 569/2048 em.
        assert!((text_width_px("0", 2048.0) - 1303.0).abs() < 1e-9);
        assert!((text_width_px("i0", 2048.0) - 1872.0).abs() < 1e-9);
        assert!(text_width_px("°/s ±", 12.0) > 0.0);
        assert_eq!(text_width_px("", 12.0), 0.0);
        // A character outside the subset counts as a digit.
        assert_eq!(text_width_px("漢", 10.0), text_width_px("0", 10.0));
    }

    #[test]
    fn font_face_is_a_data_uri() {
        let css = font_face_css();
        assert!(css.starts_with("@font-face{font-family:rfog-sans;"));
        assert!(
            css.contains("src:url(data:font/ttf;base64,AAEAAA"),
            "a TrueType header"
        );
    }
}
