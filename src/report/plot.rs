//! Drawing primitives shared by the report's figures and the drift report: the
//! colours, the padded ranges, the legend, and the writer of one figure as SVG and
//! PNG with the embedded font.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;

pub type DrawResult = Result<(), Box<dyn std::error::Error>>;

pub const FONT: &str = "sans-serif";
pub const IDENTIFY: RGBColor = RGBColor(31, 119, 180);
pub const VERIFY: RGBColor = RGBColor(214, 39, 40);
pub const BEFORE: RGBColor = RGBColor(150, 150, 150);
pub const AFTER: RGBColor = RGBColor(31, 119, 180);
pub const BOOT: RGBColor = RGBColor(255, 127, 14);

/// A white page, the title above, then the drawing: what [`render`] draws on each
/// backend (and the layout checks on theirs).
pub fn paint<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: Option<&str>,
    draw: &dyn Fn(&DrawingArea<DB, Shift>) -> DrawResult,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    match title {
        Some(t) => {
            let (head, body) = root.split_vertically(44);
            head.titled(t, (FONT, 24))?;
            draw(&body)?;
        }
        None => draw(&root)?,
    }
    root.present()?;
    Ok(())
}

/// A figure as SVG text, in memory.
pub fn svg(
    size: (u32, u32),
    title: Option<&str>,
    draw: &dyn Fn(&DrawingArea<SVGBackend, Shift>) -> DrawResult,
) -> anyhow::Result<String> {
    let mut out = String::new();
    paint(SVGBackend::with_string(&mut out, size).into_drawing_area(), title, draw)
        .map_err(|e| anyhow::anyhow!("drawing a figure: {e}"))?;
    Ok(out)
}

/// Write `stem.svg` and `stem.png` into `dir`: a white page, the title above, then
/// the drawing (given once per backend).
pub fn render(
    dir: &std::path::Path,
    stem: &str,
    size: (u32, u32),
    title: Option<&str>,
    draw_svg: &dyn Fn(&DrawingArea<SVGBackend, Shift>) -> DrawResult,
    draw_png: &dyn Fn(&DrawingArea<BitMapBackend, Shift>) -> DrawResult,
) -> anyhow::Result<()> {
    let fail = |e: Box<dyn std::error::Error>| anyhow::anyhow!("drawing {stem}: {e}");
    let mut svg = String::new();
    paint(SVGBackend::with_string(&mut svg, size).into_drawing_area(), title, draw_svg).map_err(fail)?;
    crate::atomic::write(&dir.join(format!("{stem}.svg")), svg.as_bytes())?;
    let png = dir.join(format!("{stem}.png"));
    paint(BitMapBackend::new(&png, size).into_drawing_area(), title, draw_png).map_err(fail)?;
    Ok(())
}

/// The label of an integer tick on a categorical axis (none between the ticks).
pub fn category_label(names: &[String], x: f64) -> String {
    let i = x.round();
    if (x - i).abs() < 0.01 && i >= 0.0 { names.get(i as usize).cloned().unwrap_or_default() } else { String::new() }
}

/// A padded range covering the finite values (a unit range around them when flat).
pub fn span(values: impl IntoIterator<Item = f64>) -> Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.into_iter().filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return -1.0..1.0;
    }
    let pad = if hi > lo { 0.06 * (hi - lo) } else { lo.abs().max(1e-9) * 0.1 };
    (lo - pad)..(hi + pad)
}

/// Room above the data for the legend in the upper right corner.
pub fn headroom(r: Range<f64>) -> Range<f64> {
    r.start..r.end + 0.3 * (r.end - r.start)
}

pub fn with_zero(r: Range<f64>) -> Range<f64> {
    r.start.min(0.0)..r.end.max(0.0)
}

pub fn legend<'a, DB: DrawingBackend + 'a, X: plotters::coord::ranged1d::Ranged, Y: plotters::coord::ranged1d::Ranged>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 15))
        .draw()?;
    Ok(())
}

/// What a legend entry shows beside its label.
#[derive(Debug, Clone, Copy)]
pub enum Swatch {
    Line(RGBColor),
    Dot(RGBColor),
    Ring(RGBColor),
}

/// Split `area` into the plot on the left and a legend column of `width` pixels on the
/// right listing `entries`, so that no entry covers the data (the newest sessions of a
/// drift chart sit at the right edge, where a legend inside would be).
pub fn side_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    width: u32,
    entries: &[(String, Swatch)],
) -> Result<DrawingArea<DB, Shift>, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let w = area.dim_in_pixel().0;
    let (plot, side) = area.split_horizontally(w.saturating_sub(width).max(w / 2));
    let style = TextStyle::from((FONT, 14).into_font()).color(&BLACK);
    for (i, (label, swatch)) in entries.iter().enumerate() {
        let y = 48 + 26 * i as i32;
        let (x, c) = (10, (y + 1));
        match *swatch {
            Swatch::Line(col) => side.draw(&PathElement::new(vec![(x, c), (x + 16, c)], col.stroke_width(2)))?,
            Swatch::Dot(col) => side.draw(&Circle::new((x + 8, c), 4, col.filled()))?,
            Swatch::Ring(col) => side.draw(&Circle::new((x + 8, c), 6, col.stroke_width(2)))?,
        }
        side.draw(&Text::new(label.clone(), (x + 24, y - 7), style.clone()))?;
    }
    Ok(plot)
}

/// Days since the epoch of a time in ms: the x of a time axis.
pub fn days(ms: i64) -> f64 {
    ms as f64 / 86_400_000.0
}

/// A padded time range (in days) around `days`, at least a day wide.
pub fn time_span(days: impl IntoIterator<Item = f64>) -> Range<f64> {
    let r = span(days);
    let pad = (0.5 - 0.5 * (r.end - r.start)).max(0.0);
    (r.start - pad)..(r.end + pad)
}

/// The label of a time-axis tick at `x` days: the date, with the time of day when the
/// axis spans less than a few days.
pub fn date_label(x: f64, range: &Range<f64>) -> String {
    let ms = (x * 86_400_000.0).round() as i64;
    let stamp = crate::time::format_stamp(ms, 0);
    if range.end - range.start < 3.0 {
        stamp.get(5..16).unwrap_or(&stamp).replace('T', " ")
    } else {
        stamp.get(..10).unwrap_or(&stamp).to_string()
    }
}

/// How many labels fit along an axis `pixels` long, each about `chars` characters of
/// a `font` pixel font wide, with room between them.
pub fn label_count(pixels: u32, chars: usize, font: u32) -> usize {
    let each = (chars as f64 * 0.62 * font as f64 + 24.0).max(1.0);
    ((pixels as f64 / each).floor() as usize).clamp(2, 12)
}

/// Whether `names` fit side by side, one per category, along `pixels` in a `font`
/// pixel font.
pub fn names_fit(names: &[String], pixels: u32, font: u32) -> bool {
    let widest = names.iter().map(|n| n.chars().count()).max().unwrap_or(0);
    widest as f64 * 0.62 * font as f64 + 8.0 < pixels as f64 / names.len().max(1) as f64
}

/// The height of an x label area that holds `names` turned to read downwards.
pub fn turned_names_height(names: &[String], font: u32) -> u32 {
    let widest = names.iter().map(|n| n.chars().count()).max().unwrap_or(0);
    (widest as f64 * 0.62 * font as f64) as u32 + 18
}

/// Draw `names[i]` under category `i` of `chart` (x in category units), turned to
/// read downwards so that many of them fit side by side; `area` is the one the chart
/// was built on.
pub fn draw_turned_names<DB: DrawingBackend, Y: plotters::coord::ranged1d::Ranged<ValueType = f64>>(
    area: &DrawingArea<DB, Shift>,
    chart: &ChartContext<DB, Cartesian2d<plotters::coord::types::RangedCoordf64, Y>>,
    names: &[String],
    y_bottom: f64,
    font: u32,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    let base = area.get_base_pixel();
    let style = TextStyle::from((FONT, font).into_font().transform(FontTransform::Rotate90))
        .pos(Pos::new(HPos::Left, VPos::Center));
    for (i, n) in names.iter().enumerate() {
        let (x, y) = chart.backend_coord(&(i as f64, y_bottom));
        area.draw(&Text::new(n.clone(), (x - base.0, y - base.1 + 8), style.clone()))?;
    }
    Ok(())
}

/// The most markers a figure draws of one kind: past it, every k-th is drawn (and the
/// figure says so), so that a report of a million poses stays a few MB and readable.
pub const MAX_MARKS: usize = 4000;

/// The stride that keeps `n` markers within [`MAX_MARKS`] (1: all of them).
pub fn stride(n: usize) -> usize {
    n.div_ceil(MAX_MARKS).max(1)
}

/// What a caption adds when only every `stride`-th of `n` markers is drawn.
pub fn thinned_note(n: usize) -> String {
    let k = stride(n);
    if k > 1 { format!(" (every {k}th of {n} drawn)") } else { String::new() }
}

pub fn dot(c: RGBColor) -> impl Fn((i32, i32)) -> Circle<(i32, i32), i32> {
    move |(x, y)| Circle::new((x, y), 4, c.filled())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_million_markers_are_thinned_to_the_limit_and_said_so() {
        assert_eq!(stride(10), 1);
        assert_eq!(stride(MAX_MARKS), 1);
        assert_eq!(thinned_note(MAX_MARKS), "");
        let k = stride(1_000_000);
        assert!(1_000_000 / k <= MAX_MARKS && 1_000_000 / (k - 1) > MAX_MARKS);
        assert_eq!(thinned_note(1_000_000), format!(" (every {k}th of 1000000 drawn)"));
    }
}
