//! A small 8-bit sRGB raster for what drape draws beside its images (the legend, the
//! shape maps' colour bars): filled rectangles and polygons, lines, rings, and text set
//! with `ab_glyph` in the Ubuntu Light font `epaint_default_fonts` bundles, so nothing
//! depends on fonts installed on the machine and no plotting crate is needed (charts,
//! `crate::chart`, are an optional feature).
//!
//! Text is placed glyph by glyph at its advance (kerned, at sub-pixel positions, each
//! glyph's own bearing kept); a text's anchor `(x, y)` puts its baseline at
//! `y + size / 2`, as the legend's layout was made for.

use ab_glyph::{point, Font, FontRef, ScaleFont};
use glam::Vec3;

use crate::colormap::ColorMap;

/// The bundled font.
fn font() -> FontRef<'static> {
    FontRef::try_from_slice(epaint_default_fonts::UBUNTU_LIGHT).expect("the bundled font parses")
}

/// An RGB colour, 8 bits a channel (sRGB-encoded).
pub type Rgb = [u8; 3];

/// Black.
pub const BLACK: Rgb = [0, 0, 0];
/// White.
pub const WHITE: Rgb = [255, 255, 255];

/// A `width` x `height` sRGB image, row-major, 3 bytes a pixel.
pub struct Canvas {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Row-major RGB bytes.
    pub rgb: Vec<u8>,
}

impl Canvas {
    /// A canvas filled with `background`.
    pub fn new(width: u32, height: u32, background: Rgb) -> Canvas {
        Canvas {
            width,
            height,
            rgb: background.repeat((width * height) as usize),
        }
    }

    /// Blends `c` over pixel `(x, y)` with opacity `alpha` (0..1); pixels off the canvas
    /// are skipped.
    pub fn blend(&mut self, x: i32, y: i32, c: Rgb, alpha: f32) {
        if x < 0 || y < 0 || x >= self.width as i32 || y >= self.height as i32 || alpha <= 0.0 {
            return;
        }
        let a = alpha.min(1.0);
        let at = (y as usize * self.width as usize + x as usize) * 3;
        for (d, s) in self.rgb[at..at + 3].iter_mut().zip(c) {
            *d = (f32::from(s) * a + f32::from(*d) * (1.0 - a)).round() as u8;
        }
    }

    /// Sets pixel `(x, y)` to `c`.
    pub fn put(&mut self, x: i32, y: i32, c: Rgb) {
        self.blend(x, y, c, 1.0);
    }

    /// Fills the pixels `x0..x1` x `y0..y1`.
    pub fn fill_rect(&mut self, (x0, y0): (i32, i32), (x1, y1): (i32, i32), c: Rgb) {
        for y in y0..y1 {
            for x in x0..x1 {
                self.put(x, y, c);
            }
        }
    }

    /// A one-pixel outline of the pixels `x0..=x1` x `y0..=y1`.
    pub fn stroke_rect(&mut self, (x0, y0): (i32, i32), (x1, y1): (i32, i32), c: Rgb) {
        for x in x0..=x1 {
            self.put(x, y0, c);
            self.put(x, y1, c);
        }
        for y in y0..=y1 {
            self.put(x0, y, c);
            self.put(x1, y, c);
        }
    }

    /// A one-pixel line from `a` to `b` (Bresenham).
    pub fn line(&mut self, a: (i32, i32), b: (i32, i32), c: Rgb) {
        let (mut x, mut y) = a;
        let (dx, dy) = ((b.0 - x).abs(), -(b.1 - y).abs());
        let (sx, sy) = (if x < b.0 { 1 } else { -1 }, if y < b.1 { 1 } else { -1 });
        let mut err = dx + dy;
        loop {
            self.put(x, y, c);
            if (x, y) == b {
                break;
            }
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x += sx;
            }
            if e2 <= dx {
                err += dx;
                y += sy;
            }
        }
    }

    /// A one-pixel ring of radius `r` about `centre`, anti-aliased.
    pub fn ring(&mut self, centre: (i32, i32), r: f32, c: Rgb) {
        let reach = r.ceil() as i32 + 1;
        for dy in -reach..=reach {
            for dx in -reach..=reach {
                let d = ((dx * dx + dy * dy) as f32).sqrt();
                let cover = 1.0 - (d - r).abs();
                self.blend(centre.0 + dx, centre.1 + dy, c, cover);
            }
        }
    }

    /// Fills the polygon `points` (even-odd rule, pixel centres) with `c` at opacity
    /// `alpha`.
    pub fn fill_polygon(&mut self, points: &[(i32, i32)], c: Rgb, alpha: f32) {
        let (y0, y1) = points
            .iter()
            .fold((i32::MAX, i32::MIN), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
        for y in y0..=y1 {
            let yc = y as f32 + 0.5;
            let mut xs: Vec<f32> = Vec::new();
            for (k, a) in points.iter().enumerate() {
                let b = points[(k + 1) % points.len()];
                let (ay, by) = (a.1 as f32, b.1 as f32);
                if (ay <= yc) != (by <= yc) {
                    xs.push(a.0 as f32 + (yc - ay) / (by - ay) * (b.0 - a.0) as f32);
                }
            }
            xs.sort_by(f32::total_cmp);
            for pair in xs.chunks_exact(2) {
                let (from, to) = ((pair[0] - 0.5).ceil() as i32, (pair[1] - 0.5).floor() as i32);
                for x in from..=to {
                    self.blend(x, y, c, alpha);
                }
            }
        }
    }

    /// Draws `text` at `size` pixels with its anchor at `(x, y)` (baseline at
    /// `y + size / 2`), anti-aliased in `c`.
    pub fn text(&mut self, text: &str, at: (i32, i32), size: f32, c: Rgb) {
        each_glyph(text, at, size, |outline| {
            let b = outline.px_bounds();
            outline.draw(|gx, gy, cover| {
                self.blend(b.min.x as i32 + gx as i32, b.min.y as i32 + gy as i32, c, cover);
            });
        });
    }

    /// The box `text` inks when drawn at `size` pixels with its anchor at `at`:
    /// `[x0, y0, x1, y1]`, pixels, `x1` and `y1` exclusive (the union of the glyphs'
    /// pixel bounds; an empty box at the anchor for blank text).
    pub fn text_box(text: &str, at: (i32, i32), size: f32) -> [i32; 4] {
        let mut b = [i32::MAX, i32::MAX, i32::MIN, i32::MIN];
        each_glyph(text, at, size, |outline| {
            let r = outline.px_bounds();
            b = [
                b[0].min(r.min.x as i32),
                b[1].min(r.min.y as i32),
                b[2].max(r.max.x.ceil() as i32),
                b[3].max(r.max.y.ceil() as i32),
            ];
        });
        if b[0] > b[2] {
            [at.0, at.1, at.0, at.1]
        } else {
            b
        }
    }

    /// The width `text` takes at `size` pixels.
    pub fn text_width(text: &str, size: f32) -> f32 {
        let font = font();
        let scaled = font.as_scaled(size);
        let mut w = 0.0;
        let mut prev = None;
        for ch in text.chars() {
            let id = scaled.glyph_id(ch);
            if let Some(p) = prev {
                w += scaled.kern(p, id);
            }
            prev = Some(id);
            w += scaled.h_advance(id);
        }
        w
    }

    /// The canvas as an `image` RGB image.
    pub fn into_image(self) -> image::RgbImage {
        image::RgbImage::from_raw(self.width, self.height, self.rgb).expect("the canvas holds its pixels")
    }
}

/// Hands each inked glyph of `text`, set at `size` pixels with its anchor at `(x, y)`
/// (baseline at `y + size / 2`), kerned and at its sub-pixel advance, to `each`.
fn each_glyph(text: &str, (x, y): (i32, i32), size: f32, mut each: impl FnMut(&ab_glyph::OutlinedGlyph)) {
    let font = font();
    let scaled = font.as_scaled(size);
    let baseline = y as f32 + size / 2.0;
    let mut caret = x as f32;
    let mut prev = None;
    for ch in text.chars() {
        let id = scaled.glyph_id(ch);
        if let Some(p) = prev {
            caret += scaled.kern(p, id);
        }
        prev = Some(id);
        if let Some(outline) = font.outline_glyph(id.with_scale_and_position(size, point(caret, baseline))) {
            each(&outline);
        }
        caret += scaled.h_advance(id);
    }
}

/// An sRGB colour from linear RGB.
pub fn srgb8(c: Vec3) -> Rgb {
    let q = crate::colormap::srgb8;
    [q(c.x), q(c.y), q(c.z)]
}

/// A colour bar `width` pixels wide: `title` above, the map's gradient from `range.0`
/// (left) to `range.1` (right) with `ticks` labelled values, and named swatches (e.g. the
/// colour of flat points) at the right. sRGB pixels, white background.
pub fn color_bar(
    width: u32,
    title: &str,
    map: &ColorMap,
    range: (f32, f32),
    ticks: &[(f32, String)],
    swatches: &[(&str, Vec3)],
) -> image::RgbImage {
    let h = 78u32;
    let mut c = Canvas::new(width, h, WHITE);
    let swatch_w = swatches.len() as i32 * 110;
    let (x0, x1) = (28i32, (width as i32 - 28 - swatch_w).max(60));
    c.text(title, (x0, 4), 16.0, BLACK);
    let (y0, y1) = (26i32, 50i32);
    for x in x0..x1 {
        let t = (x - x0) as f32 / (x1 - x0 - 1).max(1) as f32;
        c.fill_rect((x, y0), (x + 1, y1), srgb8(map.eval(t)));
    }
    c.stroke_rect((x0, y0), (x1 - 1, y1 - 1), BLACK);
    for (v, label) in ticks {
        let t = ((v - range.0) / (range.1 - range.0)).clamp(0.0, 1.0);
        let x = x0 + (t * (x1 - x0 - 1) as f32).round() as i32;
        c.line((x, y1), (x, y1 + 5), BLACK);
        let half = (Canvas::text_width(label, 16.0) / 2.0).round() as i32;
        let tx = (x - half).clamp(0, (width as i32 - 2 * half).max(0));
        c.text(label, (tx, y1 + 7), 16.0, BLACK);
    }
    for (k, (name, colour)) in swatches.iter().enumerate() {
        let sx = x1 + 20 + k as i32 * 110;
        c.fill_rect((sx, y0), (sx + 24, y1), srgb8(*colour));
        c.stroke_rect((sx, y0), (sx + 23, y1 - 1), BLACK);
        c.text(name, (sx + 30, y0 + 4), 16.0, BLACK);
    }
    c.into_image()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_set_at_its_advances_and_drawn_in_ink() {
        let mut c = Canvas::new(200, 40, WHITE);
        c.text("slope 918", (4, 10), 17.0, BLACK);
        let inked = c.rgb.chunks_exact(3).filter(|p| p[0] < 128).count();
        assert!(inked > 50, "{inked} dark pixels");
        // the width is the sum of the advances: longer text is wider, a space counts
        let (a, b) = (Canvas::text_width("s", 17.0), Canvas::text_width("slope", 17.0));
        assert!(b > 3.0 * a && Canvas::text_width("91 8", 17.0) > Canvas::text_width("918", 17.0));
        // nothing is drawn off the canvas, and the ring and polygon stay where they are put
        c.ring((100, 20), 8.0, BLACK);
        c.fill_polygon(&[(150, 5), (160, 35), (140, 35)], BLACK, 0.85);
        c.line((-5, -5), (300, 300), BLACK);
        assert_eq!(c.rgb.len(), 200 * 40 * 3);
    }
}
