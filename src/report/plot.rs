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
    fn paint<DB: DrawingBackend>(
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

pub fn dot(c: RGBColor) -> impl Fn((i32, i32)) -> Circle<(i32, i32), i32> {
    move |(x, y)| Circle::new((x, y), 4, c.filled())
}
