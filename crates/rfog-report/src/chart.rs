//! A two-axis chart rendered to SVG: title, axes with ticks and labels, series (lines, points,
//! error bars), step-marker bands and a legend, all text in the embedded font.

use crate::escape::escape;
use crate::font::{font_face_css, text_width_px, FONT_STACK};
use crate::scale::{Scale, ScaleKind};
use crate::svg::{num, Anchor, Svg, Text};

/// Colour-blind-safe palette (Okabe-Ito); a series names its colour by index.
const PALETTE: [&str; 6] = [
    "#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9",
];

const TITLE_PX: f64 = 15.0;
const LABEL_PX: f64 = 12.0;
const TICK_PX: f64 = 11.0;
const LEGEND_PX: f64 = 11.0;
const MARKER_PX: f64 = 10.0;
const BAND_ROW_PX: f64 = 14.0;

/// The colour of palette entry `index` (wrapping).
pub fn color(index: usize) -> &'static str {
    PALETTE[index % PALETTE.len()]
}

/// One axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Label with unit, e.g. `rate (°/s)`.
    pub label: String,
    /// Linear or logarithmic.
    pub kind: ScaleKind,
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// A solid line through the points (long ones reduced to a min/max envelope per pixel).
    Line,
    /// A dashed line.
    Dashed,
    /// A marker at each point.
    Points,
}

/// A vertical error bar: at `x`, from `low` to `high`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorBar {
    /// Position on the x axis.
    pub x: f64,
    /// Lower end.
    pub low: f64,
    /// Upper end.
    pub high: f64,
}

/// A data series.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry; `None` keeps it out of the legend.
    pub name: Option<String>,
    /// Palette index.
    pub color: usize,
    /// How it is drawn.
    pub style: Style,
    /// Points (x, y); non-finite ones, and non-positive ones on a log axis, are skipped.
    pub points: Vec<(f64, f64)>,
    /// Error bars.
    pub error_bars: Vec<ErrorBar>,
    /// A reference (fitted line, slope) does not set the axis ranges.
    pub reference: bool,
}

/// A step of a marker band: from `start` to `end` on the x axis, labelled.
#[derive(Debug, Clone, PartialEq)]
pub struct StepMarker {
    /// Start on the x axis.
    pub start: f64,
    /// End on the x axis.
    pub end: f64,
    /// Label shown above the step where it fits, e.g. `+10`.
    pub label: String,
}

/// A row of step markers above the plot (one per method in Fig. 4b).
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerBand {
    /// Palette index.
    pub color: usize,
    /// The steps.
    pub steps: Vec<StepMarker>,
}

/// A chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Id of the SVG element, unique in a page (letters, digits, `-`).
    pub id: String,
    /// Title.
    pub title: String,
    /// Horizontal axis.
    pub x: Axis,
    /// Vertical axis.
    pub y: Axis,
    /// Data, drawn in order.
    pub series: Vec<Series>,
    /// Step-marker bands, top to bottom.
    pub bands: Vec<MarkerBand>,
}

/// Whether the SVG carries the font itself (a standalone file) or relies on the page's CSS.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FontEmbedding {
    /// An `@font-face` data URI inside the SVG.
    Embedded,
    /// The page that inlines the SVG defines the font once.
    FromPage,
}

/// Size of a rendered chart, px.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Size {
    /// Width, px.
    pub width_px: f64,
    /// Height, px.
    pub height_px: f64,
}

impl Default for Size {
    fn default() -> Self {
        Size {
            width_px: 720.0,
            height_px: 420.0,
        }
    }
}

/// A legend entry laid out in rows.
struct LegendItem<'a> {
    name: &'a str,
    color: usize,
    style: Style,
    x: f64,
    row: usize,
}

const SWATCH_PX: f64 = 22.0;

fn legend_layout(series: &[Series], width_px: f64, left_px: f64) -> (Vec<LegendItem<'_>>, usize) {
    let mut items = Vec::new();
    let (mut x, mut row) = (left_px, 0);
    for s in series {
        let Some(name) = s.name.as_deref() else {
            continue;
        };
        let w = SWATCH_PX + 6.0 + text_width_px(name, LEGEND_PX) + 18.0;
        if x + w > width_px - 8.0 && x > left_px {
            (x, row) = (left_px, row + 1);
        }
        items.push(LegendItem {
            name,
            color: s.color,
            style: s.style,
            x,
            row,
        });
        x += w;
    }
    let rows = items.last().map_or(0, |i| i.row + 1);
    (items, rows)
}

/// Reduces a line to at most two points (min and max) per pixel column, in order, so that long
/// traces keep their envelope and stay small.
fn envelope(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    // The pixel column being gathered, with its highest and lowest point.
    type Column = (i64, (f64, f64), (f64, f64));
    let mut column: Option<Column> = None;
    let flush = |out: &mut Vec<(f64, f64)>, lo: (f64, f64), hi: (f64, f64)| {
        let (a, b) = if lo.0 <= hi.0 { (lo, hi) } else { (hi, lo) };
        out.push(a);
        if a != b {
            out.push(b);
        }
    };
    for &(x, y) in points {
        let col = x.floor() as i64;
        match &mut column {
            Some((c, lo, hi)) if *c == col => {
                if y > lo.1 {
                    *lo = (x, y);
                }
                if y < hi.1 {
                    *hi = (x, y);
                }
            }
            _ => {
                if let Some((_, lo, hi)) = column.take() {
                    flush(&mut out, lo, hi);
                }
                column = Some((col, (x, y), (x, y)));
            }
        }
    }
    if let Some((_, lo, hi)) = column {
        flush(&mut out, lo, hi);
    }
    out
}

impl Chart {
    fn scale(&self, kind: ScaleKind, coordinate: impl Fn(&Series) -> Vec<f64>) -> Scale {
        let data: Vec<f64> = self
            .series
            .iter()
            .filter(|s| !s.reference)
            .flat_map(coordinate)
            .collect();
        Scale::fit(kind, data)
    }

    /// Renders the chart as an `<svg>` element.
    pub fn to_svg(&self, size: Size, font: FontEmbedding) -> String {
        let Size {
            width_px: w,
            height_px: h,
        } = size;
        let x_scale = self.scale(self.x.kind, |s| {
            s.points
                .iter()
                .map(|p| p.0)
                .chain(s.error_bars.iter().map(|e| e.x))
                .collect()
        });
        let y_scale = self.scale(self.y.kind, |s| {
            s.points
                .iter()
                .map(|p| p.1)
                .chain(s.error_bars.iter().flat_map(|e| [e.low, e.high]))
                .collect()
        });
        let y_ticks = y_scale.ticks();
        let y_label_w = y_ticks
            .iter()
            .map(|t| text_width_px(&t.label, TICK_PX))
            .fold(0.0, f64::max);
        let left = 14.0 + LABEL_PX + 8.0 + y_label_w + 8.0;
        let right = w - 18.0;
        let (legend, legend_rows) = legend_layout(&self.series, w, left);
        let x_scale = x_scale.onto(left, right);
        let band_layouts: Vec<BandLayout> = self
            .bands
            .iter()
            .map(|b| band_layout(b, &x_scale))
            .collect();
        let top = 10.0 + TITLE_PX + 10.0 + band_layouts.iter().map(|b| b.height_px).sum::<f64>();
        let bottom = h - (8.0 + TICK_PX + 8.0 + LABEL_PX + 8.0 + 18.0 * legend_rows as f64);
        let y_scale = y_scale.onto(bottom, top);

        let mut svg = Svg::default();
        let id = escape(&self.id);
        svg.raw(&format!(
            r#"<svg xmlns="http://www.w3.org/2000/svg" class="plot" id="{id}" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="{FONT_STACK}" style="font-kerning:none">"#,
            w = num(w),
            h = num(h),
        ));
        svg.raw(&format!("<title>{}</title>", escape(&self.title)));
        if font == FontEmbedding::Embedded {
            svg.raw(&format!("<style>{}</style>", font_face_css()));
        }
        svg.raw(&format!(
            r#"<defs><clipPath id="{id}-clip"><rect x="{}" y="{}" width="{}" height="{}"/></clipPath></defs>"#,
            num(left),
            num(top),
            num(right - left),
            num(bottom - top)
        ));
        svg.rect((0.0, 0.0), (w, h), r##"class="background" fill="#ffffff""##);
        svg.text(
            (left + (right - left) / 2.0, 10.0 + TITLE_PX),
            &Text {
                content: &self.title,
                class: "title",
                size_px: TITLE_PX,
                anchor: Anchor::Middle,
                vertical: false,
                fill: Some("#111111"),
            },
        );
        let frame = Frame {
            left,
            right,
            top,
            bottom,
        };
        draw_x_axis(&mut svg, &self.x, &x_scale, &frame, h, legend_rows);
        draw_y_axis(&mut svg, &self.y, &y_scale, &frame, &y_ticks);
        self.draw_bands(&mut svg, &x_scale, &frame, &band_layouts);
        self.draw_series(&mut svg, &x_scale, &y_scale, &id);
        draw_legend(&mut svg, &legend, h, legend_rows);
        svg.raw("</svg>");
        svg.finish()
    }

    fn draw_series(&self, svg: &mut Svg, xs: &Scale, ys: &Scale, id: &str) {
        svg.open_group_with("data", &format!(r#"clip-path="url(#{id}-clip)""#));
        for s in &self.series {
            let stroke = color(s.color);
            let class = if s.reference {
                "series reference"
            } else {
                "series"
            };
            svg.open_group(class);
            let placed: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|(x, y)| xs.accepts(*x) && ys.accepts(*y))
                .map(|&(x, y)| (xs.px(x), ys.px(y)))
                .collect();
            for e in &s.error_bars {
                if xs.accepts(e.x) && ys.accepts(e.low) && ys.accepts(e.high) {
                    let x = xs.px(e.x);
                    let (lo, hi) = (ys.px(e.low), ys.px(e.high));
                    let style = format!(r#"class="error-bar" stroke="{stroke}" stroke-width="1""#);
                    svg.line((x, lo), (x, hi), &style);
                    svg.line((x - 3.0, lo), (x + 3.0, lo), &style);
                    svg.line((x - 3.0, hi), (x + 3.0, hi), &style);
                }
            }
            match s.style {
                Style::Line => svg.polyline(
                    &envelope(&placed),
                    &format!(r#"class="line" stroke="{stroke}" stroke-width="1.2""#),
                ),
                Style::Dashed => svg.polyline(
                    &placed,
                    &format!(
                        r#"class="line" stroke="{stroke}" stroke-width="1.2" stroke-dasharray="6 4""#
                    ),
                ),
                Style::Points => {
                    let style = point_style(s.color);
                    for &p in &placed {
                        svg.circle(p, 3.0, &style);
                    }
                }
            }
            svg.close_group();
        }
        svg.close_group();
    }

    fn draw_bands(&self, svg: &mut Svg, xs: &Scale, frame: &Frame, layouts: &[BandLayout]) {
        if self.bands.is_empty() {
            return;
        }
        svg.open_group("markers");
        let mut row_bottom = frame.top - layouts.iter().map(|l| l.height_px).sum::<f64>();
        for (band, layout) in self.bands.iter().zip(layouts) {
            let stroke = color(band.color);
            row_bottom += layout.height_px;
            // Horizontal labels sit on a baseline 4 px above the row's bottom; rotated ones
            // start 3 px above it and read upwards.
            let mut last_end = f64::NEG_INFINITY;
            for step in &band.steps {
                if !(xs.accepts(step.start) && xs.accepts(step.end)) {
                    continue;
                }
                let (a, b) = (xs.px(step.start), xs.px(step.end));
                svg.line(
                    (a, row_bottom - 1.0),
                    (a, frame.bottom),
                    &format!(
                        r#"class="step" stroke="{stroke}" stroke-width="0.7" stroke-opacity="0.45" stroke-dasharray="2 3""#
                    ),
                );
                let width = text_width_px(&step.label, MARKER_PX);
                let centre = (a + b) / 2.0;
                let text = |anchor, vertical| Text {
                    content: &step.label,
                    class: "marker-label",
                    size_px: MARKER_PX,
                    anchor,
                    vertical,
                    fill: Some(stroke),
                };
                if layout.vertical {
                    // A rotated label is MARKER_PX wide: every step whose centre is clear of
                    // the last label's.
                    if centre - last_end >= MARKER_PX + 1.0 {
                        let x = centre + 0.35 * MARKER_PX;
                        svg.text((x, row_bottom - 3.0), &text(Anchor::Start, true));
                        last_end = centre;
                    }
                } else if centre - width / 2.0 > last_end + 2.0 {
                    svg.text((centre, row_bottom - 4.0), &text(Anchor::Middle, false));
                    last_end = centre + width / 2.0;
                }
            }
        }
        svg.close_group();
    }
}

/// How a band's labels are laid out: along the axis when every label fits above its step,
/// else rotated to read upwards (the row as tall as the longest label), and where even
/// rotated labels would touch, only every step clear of the last label is labelled.
struct BandLayout {
    vertical: bool,
    height_px: f64,
}

fn band_layout(band: &MarkerBand, xs: &Scale) -> BandLayout {
    let visible = || {
        band.steps
            .iter()
            .filter(|s| xs.accepts(s.start) && xs.accepts(s.end))
    };
    let fits = visible()
        .all(|s| text_width_px(&s.label, MARKER_PX) < (xs.px(s.end) - xs.px(s.start)).abs() + 6.0);
    if fits {
        BandLayout {
            vertical: false,
            height_px: BAND_ROW_PX,
        }
    } else {
        let longest = visible()
            .map(|s| text_width_px(&s.label, MARKER_PX))
            .fold(0.0, f64::max);
        BandLayout {
            vertical: true,
            height_px: longest + 8.0,
        }
    }
}

/// The plot area, px.
struct Frame {
    left: f64,
    right: f64,
    top: f64,
    bottom: f64,
}

const AXIS_STYLE: &str = r##"class="axis-line" stroke="#333333" stroke-width="1""##;
const GRID_STYLE: &str = r##"class="grid" stroke="#e3e3e3" stroke-width="0.8""##;

fn draw_x_axis(svg: &mut Svg, axis: &Axis, scale: &Scale, f: &Frame, h: f64, legend_rows: usize) {
    svg.open_group("axis x");
    let ticks = scale.ticks();
    // Thin the labels if they would touch.
    let widest = ticks
        .iter()
        .map(|t| text_width_px(&t.label, TICK_PX))
        .fold(0.0, f64::max);
    let labelled = ticks.iter().filter(|t| !t.label.is_empty()).count().max(1);
    let every = ((widest + 8.0) * labelled as f64 / (f.right - f.left))
        .ceil()
        .max(1.0) as usize;
    let mut nth = 0;
    for t in &ticks {
        let x = scale.px(t.value);
        let major = !t.label.is_empty();
        if major {
            svg.line((x, f.top), (x, f.bottom), GRID_STYLE);
        }
        let len = if major { 5.0 } else { 3.0 };
        svg.line((x, f.bottom), (x, f.bottom + len), AXIS_STYLE);
        if major {
            if nth % every == 0 {
                svg.text(
                    (x, f.bottom + 8.0 + TICK_PX),
                    &tick_text(&t.label, Anchor::Middle),
                );
            }
            nth += 1;
        }
    }
    svg.line((f.left, f.bottom), (f.right, f.bottom), AXIS_STYLE);
    svg.text(
        (
            (f.left + f.right) / 2.0,
            h - 8.0 - 18.0 * legend_rows as f64 - 2.0,
        ),
        &label_text(&axis.label, false),
    );
    svg.close_group();
}

fn draw_y_axis(svg: &mut Svg, axis: &Axis, scale: &Scale, f: &Frame, ticks: &[crate::scale::Tick]) {
    svg.open_group("axis y");
    for t in ticks {
        let y = scale.px(t.value);
        let major = !t.label.is_empty();
        if major {
            svg.line((f.left, y), (f.right, y), GRID_STYLE);
            svg.text(
                (f.left - 8.0, y + TICK_PX * 0.35),
                &tick_text(&t.label, Anchor::End),
            );
        }
        let len = if major { 5.0 } else { 3.0 };
        svg.line((f.left - len, y), (f.left, y), AXIS_STYLE);
    }
    svg.line((f.left, f.top), (f.left, f.bottom), AXIS_STYLE);
    svg.text(
        (14.0 + LABEL_PX * 0.8, (f.top + f.bottom) / 2.0),
        &label_text(&axis.label, true),
    );
    svg.close_group();
}

/// Markers of even palette entries are filled dots, of odd ones rings, so that two methods'
/// points on top of each other both show.
fn point_style(color_index: usize) -> String {
    let c = color(color_index);
    if color_index & 1 == 0 {
        format!(r##"class="point" fill="{c}" stroke="#ffffff" stroke-width="0.6""##)
    } else {
        format!(
            r##"class="point" fill="#ffffff" fill-opacity="0.3" stroke="{c}" stroke-width="1.4""##
        )
    }
}

fn tick_text(label: &str, anchor: Anchor) -> Text<'_> {
    Text {
        content: label,
        class: "tick-label",
        size_px: TICK_PX,
        anchor,
        vertical: false,
        fill: Some("#333333"),
    }
}

fn label_text(label: &str, vertical: bool) -> Text<'_> {
    Text {
        content: label,
        class: "axis-label",
        size_px: LABEL_PX,
        anchor: Anchor::Middle,
        vertical,
        fill: Some("#111111"),
    }
}

fn draw_legend(svg: &mut Svg, items: &[LegendItem<'_>], h: f64, rows: usize) {
    if items.is_empty() {
        return;
    }
    svg.open_group("legend");
    for item in items {
        let y = h - 8.0 - 18.0 * (rows - item.row) as f64 + 12.0;
        let stroke = color(item.color);
        svg.open_group("legend-entry");
        match item.style {
            Style::Points => svg.circle(
                (item.x + SWATCH_PX / 2.0, y - 4.0),
                3.0,
                &point_style(item.color).replace("class=\"point\"", "class=\"swatch\""),
            ),
            Style::Line | Style::Dashed => svg.line(
                (item.x, y - 4.0),
                (item.x + SWATCH_PX, y - 4.0),
                &format!(
                    r#"class="swatch" stroke="{stroke}" stroke-width="2"{}"#,
                    if item.style == Style::Dashed {
                        r#" stroke-dasharray="6 4""#
                    } else {
                        ""
                    }
                ),
            ),
        }
        svg.text(
            (item.x + SWATCH_PX + 6.0, y),
            &Text {
                content: item.name,
                class: "legend-label",
                size_px: LEGEND_PX,
                anchor: Anchor::Start,
                vertical: false,
                fill: Some("#111111"),
            },
        );
        svg.close_group();
    }
    svg.close_group();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelope_keeps_extremes_per_pixel() {
        let points: Vec<(f64, f64)> = (0..1000)
            .map(|i| (f64::from(i) / 100.0, if i % 2 == 0 { 1.0 } else { -1.0 }))
            .collect();
        let e = envelope(&points);
        assert_eq!(e.len(), 20, "two points per pixel column");
        assert!(e.iter().any(|p| p.1 == 1.0) && e.iter().any(|p| p.1 == -1.0));
        assert!(e.windows(2).all(|w| w[0].0 <= w[1].0), "still in x order");
    }

    #[test]
    fn legend_wraps_to_rows() {
        let series: Vec<Series> = (0..12)
            .map(|i| Series {
                name: Some(format!("a rather long series name {i}")),
                color: i,
                style: Style::Line,
                points: Vec::new(),
                error_bars: Vec::new(),
                reference: false,
            })
            .collect();
        let (items, rows) = legend_layout(&series, 720.0, 60.0);
        assert_eq!(items.len(), 12);
        assert!(rows >= 3);
        assert!(items
            .iter()
            .all(|i| i.x + text_width_px(i.name, LEGEND_PX) < 720.0));
    }
}
