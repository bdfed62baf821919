//! Text in the PNG charts, placed as the SVG charts place it.
//!
//! plotters' own bitmap text (its `ab_glyph` font module) puts every glyph
//! at an integer offset of `size / 2 + px_bounds.min.y`, truncated towards
//! zero, and drops the glyph's left side bearing: at odd font sizes a
//! glyph shorter than half the size (the decimal point, the comma, the
//! minus sign) lands one pixel above the digits' baseline, and a decimal
//! point touches the digit before it. [`Glyphs`] wraps the bitmap backend
//! and draws text itself: one baseline for the whole string, every glyph
//! at its sub-pixel pen position with its bearings, at the em size and
//! baseline the SVG backend asks the browser for (`font-size` = size /
//! 1.24; `dy` 0.76 em for the top anchor, +-0.5 ex for the centre and the
//! bottom). The chart layout (plotters' text size estimates) is unchanged.

use ab_glyph::{point, Font, FontRef, GlyphId, PxScale, ScaleFont};
use plotters::prelude::*;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind, FontStyle,
    FontTransform,
};

/// The SVG backend's `font-size` is the plotters size over this.
const SVG_EM_PER_SIZE: f64 = 1.0 / 1.24;
/// The SVG backend's `dy` for a text anchored at its top, in em.
const TOP_BASELINE_EM: f32 = 0.76;

/// The embedded DejaVu Sans, regular or bold, parsed once.
fn font(style: FontStyle) -> &'static FontRef<'static> {
    static FONTS: std::sync::OnceLock<[FontRef<'static>; 2]> = std::sync::OnceLock::new();
    let fonts = FONTS.get_or_init(|| {
        [dejavu::sans::regular(), dejavu::sans::bold()]
            .map(|bytes| FontRef::try_from_slice(bytes).expect("the embedded DejaVu Sans parses"))
    });
    &fonts[usize::from(matches!(style, FontStyle::Bold))]
}

/// A bitmap backend whose text is placed on one baseline (see the module).
pub struct Glyphs<'a>(pub BitMapBackend<'a>);

/// A text string laid out on its baseline, in pixels relative to the anchor.
struct Layout<'f> {
    font: &'f FontRef<'static>,
    scale: PxScale,
    /// The glyphs and their pen positions on the baseline.
    glyphs: Vec<(GlyphId, f32)>,
    /// The baseline's distance below the anchor.
    baseline: f32,
}

impl<'f> Layout<'f> {
    fn new(font: &'f FontRef<'static>, size: f64, text: &str, anchor: (HPos, VPos)) -> Self {
        let units_per_em = font.units_per_em().unwrap_or(2048.0);
        let em = (size * SVG_EM_PER_SIZE) as f32;
        // ab_glyph scales to the height ascent - descent, not to the em
        let scale = PxScale::from(em * font.height_unscaled() / units_per_em);
        let scaled = font.as_scaled(scale);
        let mut pen = 0.0;
        let mut prev: Option<GlyphId> = None;
        let mut glyphs = Vec::with_capacity(text.len());
        for c in text.chars() {
            let id = scaled.glyph_id(c);
            if let Some(p) = prev {
                pen += scaled.kern(p, id);
            }
            glyphs.push((id, pen));
            pen += scaled.h_advance(id);
            prev = Some(id);
        }
        let shift = match anchor.0 {
            HPos::Left => 0.0,
            HPos::Center => -pen / 2.0,
            HPos::Right => -pen,
        };
        for g in &mut glyphs {
            g.1 += shift;
        }
        // 1 ex: the height of the x's outline (the font's x-height); an
        // outline's unscaled bounds hold its top in `min.y`
        let ex = font
            .outline(font.glyph_id('x'))
            .map_or(0.5 * units_per_em, |o| o.bounds.min.y.max(o.bounds.max.y))
            * em
            / units_per_em;
        let baseline = match anchor.1 {
            VPos::Top => TOP_BASELINE_EM * em,
            VPos::Center => 0.5 * ex,
            VPos::Bottom => -0.5 * ex,
        };
        Layout {
            font,
            scale,
            glyphs,
            baseline,
        }
    }

    /// Every covered pixel (relative to the anchor, unrotated) and its
    /// coverage.
    fn draw(&self, mut pixel: impl FnMut(i32, i32, f32)) {
        for &(id, x) in &self.glyphs {
            let glyph = id.with_scale_and_position(self.scale, point(x, self.baseline));
            if let Some(outlined) = self.font.outline_glyph(glyph) {
                let min = outlined.px_bounds().min;
                outlined
                    .draw(|px, py, c| pixel(min.x as i32 + px as i32, min.y as i32 + py as i32, c));
            }
        }
    }
}

/// The pixel a local pixel lands on when the text is turned about its
/// anchor (clockwise, as the SVG `rotate` turns it): the pixel's square
/// turns as a whole, so no pixel is lost or doubled.
fn turn(transform: &FontTransform, x: i32, y: i32) -> (i32, i32) {
    match transform {
        FontTransform::None => (x, y),
        FontTransform::Rotate90 => (-y - 1, x),
        FontTransform::Rotate180 => (-x - 1, -y - 1),
        FontTransform::Rotate270 => (y, -x - 1),
    }
}

impl DrawingBackend for Glyphs<'_> {
    type ErrorType = <BitMapBackend<'static> as DrawingBackend>::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.0.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.present()
    }
    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_pixel(point, color)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_line(from, to, style)
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_rect(upper_left, bottom_right, style, fill)
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_path(path, style)
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_circle(center, radius, style, fill)
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.fill_polygon(vert, style)
    }
    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.blit_bitmap(pos, size, src)
    }

    fn draw_text<TStyle: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &TStyle,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let colour = style.color();
        if colour.alpha == 0.0 {
            return Ok(());
        }
        let anchor = style.anchor();
        let layout = Layout::new(
            font(style.style()),
            style.size(),
            text,
            (anchor.h_pos, anchor.v_pos),
        );
        let transform = style.transform();
        let mut result = Ok(());
        layout.draw(|x, y, coverage| {
            if coverage <= 0.0 || result.is_err() {
                return;
            }
            let (x, y) = turn(&transform, x, y);
            let shade = BackendColor {
                alpha: colour.alpha * f64::from(coverage.min(1.0)),
                rgb: colour.rgb,
            };
            result = self.0.draw_pixel((pos.0 + x, pos.1 + y), shade);
        });
        result
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Renders `text` in black on white, turned by `turn`, to a PNG of
    /// `size` (w, h) at the anchor (x, y), top left, and reads the file
    /// back as coverage (0 to 1) per pixel, row by row.
    fn png_coverage(
        text: &str,
        font_size: f64,
        turn: FontTransform,
        size: (u32, u32),
        at: (i32, i32),
    ) -> Vec<Vec<f64>> {
        let dir = std::env::temp_dir().join(format!("samd-glyphs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // one file per call: the tests run in parallel in one process
        let way = turn.transform(1, 0);
        let file = dir.join(format!("label-{text}-{font_size}-{}-{}.png", way.0, way.1));
        // plotters' text size estimates read its own font table
        crate::report::charts::fonts();
        {
            let root = Glyphs(BitMapBackend::new(&file, size)).into_drawing_area();
            root.fill(&WHITE).unwrap();
            let style = TextStyle::from(("sans-serif", font_size).into_font())
                .color(&BLACK)
                .transform(turn);
            root.draw_text(text, &style, at).unwrap();
            root.present().unwrap();
        }
        let img = image::open(&file).unwrap().to_luma8();
        std::fs::remove_file(&file).unwrap();
        (0..img.height())
            .map(|y| {
                (0..img.width())
                    .map(|x| 1.0 - f64::from(img.get_pixel(x, y).0[0]) / 255.0)
                    .collect()
            })
            .collect()
    }

    /// The glyphs of a one-line text: the runs of inked columns.
    fn glyph_columns(cov: &[Vec<f64>]) -> Vec<std::ops::Range<usize>> {
        let w = cov[0].len();
        let inked = |x: usize| cov.iter().any(|row| row[x] > 0.02);
        let mut runs = Vec::new();
        let mut start = None;
        for x in 0..=w {
            match (start, x < w && inked(x)) {
                (None, true) => start = Some(x),
                (Some(s), false) => {
                    runs.push(s..x);
                    start = None;
                }
                _ => {}
            }
        }
        runs
    }

    /// The bottom edge (pixels from the top) of a glyph whose lowest part
    /// is a rectangle at least two pixels high, to a fraction of a pixel:
    /// the coverage is the covered area, so the row above the edge's row
    /// holds the rectangle's whole width of ink and the edge's row the
    /// fraction of it that lies above the edge.
    fn bottom_edge(cov: &[Vec<f64>], cols: std::ops::Range<usize>) -> f64 {
        let rows: Vec<f64> = cov.iter().map(|r| r[cols.clone()].iter().sum()).collect();
        let last = rows.iter().rposition(|&r| r > 0.02).unwrap();
        let full = rows[last - 1].max(rows[last]);
        last as f64 + rows[last] / full
    }

    // Truth: in DejaVu Sans the full stop and the stem of the digit four
    // are rectangles standing on the baseline (y = 0 in the font's
    // outlines), so drawn correctly their bottom edges coincide at every
    // size, and the baseline is where the SVG chart puts it (0.76 em below
    // a text anchored at its top, em = size / 1.24). From size 20 both
    // rectangles are two pixels high, as `bottom_edge` needs. plotters' own
    // placement raised the stop by a whole pixel at odd sizes and glued it
    // to the digit before it (one glyph run, not three).
    #[test]
    fn the_decimal_point_sits_on_the_digits_baseline() {
        for size in 20..=32 {
            let size = f64::from(size);
            let cov = png_coverage("4.4", size, FontTransform::None, (64, 48), (4, 6));
            let glyphs = glyph_columns(&cov);
            assert_eq!(glyphs.len(), 3, "size {size}: three separate glyphs");
            let four = bottom_edge(&cov, glyphs[0].clone());
            let stop = bottom_edge(&cov, glyphs[1].clone());
            let four_again = bottom_edge(&cov, glyphs[2].clone());
            assert!(
                (stop - four).abs() < 0.1 && (four_again - four).abs() < 0.1,
                "size {size}: bottoms 4 {four:.2}, . {stop:.2}, 4 {four_again:.2} px"
            );
            let baseline = 6.0 + 0.76 * size / 1.24;
            assert!(
                (four - baseline).abs() < 0.1,
                "size {size}: baseline {four:.2} px, the SVG's {baseline:.2} px"
            );
        }
    }

    // Truth: a quarter turn is exact on the pixel grid, so every pixel of
    // a text turned about its anchor is the upright text's pixel turned
    // (as the SVG's rotate(90) turns the drawing, clockwise on the page).
    #[test]
    fn turned_text_is_the_upright_text_turned() {
        let upright = png_coverage("0.5", 20.0, FontTransform::None, (60, 60), (10, 30));
        let turned = png_coverage("0.5", 20.0, FontTransform::Rotate90, (60, 60), (30, 10));
        // upright pixel (x, y) relative to (10, 30) lands on (-y - 1, x)
        // relative to (30, 10)
        for y in 0..60i32 {
            for x in 0..60i32 {
                let (tx, ty) = (30 - (y - 30) - 1, 10 + (x - 10));
                if !(0..60).contains(&tx) || !(0..60).contains(&ty) {
                    continue;
                }
                let got = turned[ty as usize][tx as usize];
                let want = upright[y as usize][x as usize];
                assert!((got - want).abs() < 0.01, "pixel ({x}, {y})");
            }
        }
    }
}
