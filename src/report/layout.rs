//! Where a figure's text lands: a plotters backend that draws nothing and records the
//! box of every text it is given, from the font's own extents, as the bitmap backend
//! would place it (anchor and rotation). Figures are checked with it for labels that
//! overprint each other, at any number of points.

use plotters::prelude::*;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind};

/// A text and the pixels it covers: `x0 <= x < x1`, `y0 <= y < y1`.
#[derive(Debug, Clone, PartialEq)]
pub struct TextBox {
    pub text: String,
    pub x0: i32,
    pub y0: i32,
    pub x1: i32,
    pub y1: i32,
}

impl TextBox {
    /// Whether the two boxes share more than `slack` pixels in both directions.
    pub fn overlaps(&self, o: &TextBox, slack: i32) -> bool {
        self.x0.max(o.x0) + slack < self.x1.min(o.x1) && self.y0.max(o.y0) + slack < self.y1.min(o.y1)
    }

    /// Whether the box lies inside a canvas of `size`.
    pub fn inside(&self, size: (u32, u32)) -> bool {
        self.x0 >= 0 && self.y0 >= 0 && self.x1 <= size.0 as i32 && self.y1 <= size.1 as i32
    }
}

/// The texts a [`Recorder`] saw, shared with whoever reads them after the drawing
/// (a drawing area owns its backend).
pub type Texts = std::rc::Rc<std::cell::RefCell<Vec<TextBox>>>;

/// The recording backend.
pub struct Recorder {
    size: (u32, u32),
    texts: Texts,
}

impl Recorder {
    pub fn new(size: (u32, u32)) -> Recorder {
        Recorder { size, texts: Texts::default() }
    }

    /// The texts recorded, to read once the drawing is done.
    pub fn texts(&self) -> Texts {
        self.texts.clone()
    }
}

/// Pairs of texts that overprint each other (identical texts at the same place,
/// drawn twice, count once).
pub fn overprinted(texts: &[TextBox]) -> Vec<(TextBox, TextBox)> {
    let mut out = Vec::new();
    for (i, a) in texts.iter().enumerate() {
        for b in &texts[i + 1..] {
            if a.overlaps(b, 1) && a != b {
                out.push((a.clone(), b.clone()));
            }
        }
    }
    out
}

/// Draw with `draw` on a recorder of `size` (the title as [`plot::paint`](super::plot::paint)
/// puts it) and return what overprints and what leaves the canvas, as readable lines.
/// A drawing with no text at all is a problem too (it would pass the checks unseen).
pub fn problems<'a>(
    size: (u32, u32),
    title: Option<&str>,
    draw: &dyn Fn(&DrawingArea<Recorder, plotters::coord::Shift>) -> super::plot::DrawResult,
) -> Result<Vec<String>, Box<dyn std::error::Error + 'a>> {
    let rec = Recorder::new(size);
    let texts = rec.texts();
    super::plot::paint(rec.into_drawing_area(), title, draw)?;
    let texts = texts.borrow();
    if texts.len() < 5 {
        return Ok(vec![format!("only {} texts drawn: the figure has no labelled axes", texts.len())]);
    }
    let mut out: Vec<String> = overprinted(&texts)
        .into_iter()
        .map(|(a, b)| format!("`{}` overprints `{}` ({a:?} / {b:?})", a.text, b.text))
        .collect();
    out.extend(texts.iter().filter(|t| !t.inside(size)).map(|t| format!("`{}` leaves the canvas: {t:?}", t.text)));
    Ok(out)
}

/// The recorder's error (it has none of its own).
#[derive(Debug, thiserror::Error)]
#[error("layout recorder: {0}")]
pub struct RecordError(String);

impl crate::error::Classified for RecordError {
    fn kind(&self) -> crate::error::Kind {
        crate::error::Kind::Failure
    }
}

impl DrawingBackend for Recorder {
    type ErrorType = RecordError;

    fn get_size(&self) -> (u32, u32) {
        self.size
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<RecordError>> {
        Ok(())
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<RecordError>> {
        Ok(())
    }

    fn draw_pixel(&mut self, _: BackendCoord, _: BackendColor) -> Result<(), DrawingErrorKind<RecordError>> {
        Ok(())
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        _: BackendCoord,
        _: BackendCoord,
        _: &S,
    ) -> Result<(), DrawingErrorKind<RecordError>> {
        Ok(())
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        _: BackendCoord,
        _: BackendCoord,
        _: &S,
        _: bool,
    ) -> Result<(), DrawingErrorKind<RecordError>> {
        Ok(())
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        _: BackendCoord,
        _: u32,
        _: &S,
        _: bool,
    ) -> Result<(), DrawingErrorKind<RecordError>> {
        Ok(())
    }

    fn draw_text<T: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &T,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<RecordError>> {
        if text.trim().is_empty() || style.color().alpha == 0.0 {
            return Ok(());
        }
        let ((min_x, min_y), (max_x, max_y)) =
            style.layout_box(text).map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        let (w, h) = (max_x - min_x, max_y - min_y);
        let dx = match style.anchor().h_pos {
            HPos::Left => 0,
            HPos::Right => -w,
            HPos::Center => -w / 2,
        };
        let dy = match style.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => -h / 2,
            VPos::Bottom => -h,
        };
        // the corners as the bitmap backend transforms each pixel
        let t = style.transform();
        let corners = [(dx, dy), (dx + w, dy), (dx, dy + h), (dx + w, dy + h)].map(|(x, y)| t.transform(x, y));
        let xs = corners.map(|c| pos.0 + c.0);
        let ys = corners.map(|c| pos.1 + c.1);
        self.texts.borrow_mut().push(TextBox {
            text: text.to_string(),
            x0: *xs.iter().min().unwrap_or(&pos.0),
            y0: *ys.iter().min().unwrap_or(&pos.1),
            x1: *xs.iter().max().unwrap_or(&pos.0),
            y1: *ys.iter().max().unwrap_or(&pos.1),
        });
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chart of `n` categories whose names are `label`, every one a tick label.
    fn categories(n: usize, label: &str, turned: bool) -> Vec<String> {
        let names: Vec<String> = (0..n).map(|i| format!("{label}{i}")).collect();
        problems((500, 300), None, &|a| {
            let font = 13;
            let mut chart = ChartBuilder::on(a)
                .margin(10)
                .x_label_area_size(if turned { super::super::plot::turned_names_height(&names, font) } else { 40 })
                .y_label_area_size(50)
                .build_cartesian_2d(-0.5..n as f64 - 0.5, 0.0..1.0)?;
            let label = |x: &f64| super::super::plot::category_label(&names, *x);
            let mut mesh = chart.configure_mesh();
            if turned {
                mesh.x_labels(0);
            } else {
                mesh.x_labels(n).x_label_formatter(&label);
            }
            mesh.label_style(("sans-serif", font)).draw()?;
            if turned {
                super::super::plot::draw_turned_names(a, &chart, &names, 0.0, font)?;
            }
            Ok(())
        })
        .unwrap()
    }

    #[test]
    fn crowded_labels_are_found_and_turned_ones_fit() {
        super::super::register_font().unwrap();
        assert!(categories(5, "p", false).is_empty(), "{:?}", categories(5, "p", false));
        let crowded = categories(30, "parameter", false);
        assert!(crowded.iter().any(|p| p.contains("overprints")), "{crowded:?}");
        // the same names turned to read downwards, as the parameters figure does
        let turned = categories(30, "parameter", true);
        assert!(turned.is_empty(), "{turned:?}");
        assert!(categories(30, "parameter", true).is_empty());
    }
}
