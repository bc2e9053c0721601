//! Laying a [`Legend`] out on a canvas (a block per layer, colour bar, lighting from
//! data, scale bar and north), and writing it beside or under an image as its rows come.

use glam::{Vec2, Vec4};

use super::{trim, units, Element, Legend, Panel, SampleSpot, BLOCK_WIDTH, MAX_CLASSES, MAX_PATCH, MIN_PATCH};
use crate::canvas::{Canvas, BLACK, WHITE};
use crate::image::Aov;
use crate::model::LegendPlace;
use crate::pipeline::LayerKey;
use crate::Result;

/// Room inside a block: its width less the margins either side, pixels.
const ROOM: i32 = BLOCK_WIDTH as i32 - 2 * MARGIN;
/// A block's left and right margin, pixels.
const MARGIN: i32 = 12;
/// Space above a block's first line, pixels (text's ascent reaches above its anchor).
const TOP: i32 = 10;
/// Smallest size text is shrunk to before it is cut short, pixels.
const SMALLEST_TEXT: f32 = 10.0;

/// What the legend draws, element by element, with each element's box: what the layout
/// test checks for overlaps and for staying on the panel.
struct Drawn {
    canvas: Canvas,
    elements: Vec<Element>,
}

impl Drawn {
    /// Records an element `what` covering `x0..x1` x `y0..y1`.
    fn mark(&mut self, what: &str, (x0, y0): (i32, i32), (x1, y1): (i32, i32)) {
        self.elements.push(Element {
            what: what.to_string(),
            rect: [x0, y0, x1, y1],
        });
    }

    /// Draws `text` at `size` pixels with its anchor at `(x, y)`, shrunk (down to
    /// [`SMALLEST_TEXT`]) and then cut short with an ellipsis to fit `room` pixels, and
    /// records its box.
    fn text(&mut self, text: &str, (x, y): (i32, i32), size: f32, room: i32) {
        let (text, size) = fit(text, size, room as f32);
        let [x0, y0, x1, y1] = Canvas::text_box(&text, (x, y), size);
        self.canvas.text(&text, (x, y), size, BLACK);
        self.mark(&text, (x0, y0), (x1, y1));
    }
}

/// `text` and a size at which it fits `room` pixels: `size` where it does, smaller
/// down to [`SMALLEST_TEXT`], then cut short with an ellipsis.
fn fit(text: &str, size: f32, room: f32) -> (String, f32) {
    let mut s = size;
    while s > SMALLEST_TEXT && Canvas::text_width(text, s) > room {
        s -= 0.5;
    }
    if Canvas::text_width(text, s) <= room {
        return (text.to_string(), s);
    }
    let chars: Vec<char> = text.chars().collect();
    for keep in (0..chars.len()).rev() {
        let cut: String = chars[..keep].iter().collect::<String>() + "…";
        if Canvas::text_width(&cut, s) <= room {
            return (cut, s);
        }
    }
    (String::new(), s)
}

/// Size of a sample's label, pixels.
const LABEL_SIZE: f32 = 13.0;

/// Where each sample goes in its layer's block (pixels right of the block's text and
/// below its title lines), rows wrapped at the block's room; and the rows' height.
fn sample_layout(samples: &[SampleSpot], labels: &[String]) -> (Vec<(i32, i32)>, u32) {
    let (mut x, mut y, mut row) = (0i32, 0i32, 0u32);
    let mut at = Vec::with_capacity(samples.len());
    for (s, label) in samples.iter().zip(labels) {
        let w = (s.side as i32)
            .max(40)
            .max(Canvas::text_width(label, LABEL_SIZE).ceil() as i32)
            .min(ROOM);
        if x > 0 && x + w > ROOM {
            (x, y) = (0, y + (row + 24) as i32);
            row = 0;
        }
        at.push((x, y));
        x += w + 14;
        row = row.max(s.side);
    }
    (at, y as u32 + row.max(MIN_PATCH) + 24)
}

/// Each sample's label: its class's, or its value (round, [`super::tick_label`]) with a
/// short unit.
fn sample_labels(key: &LayerKey, samples: &[SampleSpot]) -> Vec<String> {
    // a unit short enough to sit beside each value (the title names the rest)
    let short = match key.units.as_str() {
        u if u.starts_with('°') => "°".to_string(),
        u if !u.is_empty() && u.chars().count() <= 4 => format!(" {u}"),
        _ => String::new(),
    };
    samples
        .iter()
        .enumerate()
        .map(|(n, s)| match key.classes.get(n) {
            Some(c) => c.label.clone(),
            None => format!("{}{short}", super::tick_label(s.value)),
        })
        .collect()
}

/// The lines under a layer's title: its spots' size (at the image's scale, or per zoom
/// on tiles) and, for a negative gain, what that does.
fn size_lines(key: &LayerKey, legend: &Legend) -> Vec<String> {
    let sigma = key.spots.sigma;
    let mut lines = match (legend.zoom_scales.first(), legend.zoom_scales.last()) {
        (Some(&(z0, p0)), Some(&(z1, p1))) => {
            let shown = super::sample_zoom(key, &legend.zoom_scales).map_or(z0, |(z, _)| z);
            let px = if z0 == z1 {
                format!("{} px at zoom {z0}", trim(sigma * p0))
            } else {
                format!(
                    "{} px (zoom {z0}) to {} px (zoom {z1})",
                    trim(sigma * p0),
                    trim(sigma * p1)
                )
            };
            vec![
                format!("spots: σ {} m, {px}", trim(sigma)),
                format!("samples as at zoom {shown}"),
            ]
        }
        _ => {
            let px = sigma * legend.pixels_per_metre;
            let ring = if shows_ring(legend, px, MAX_PATCH) {
                " (ring)"
            } else {
                ""
            };
            vec![format!("spots: σ {} m = {} px{ring}", trim(sigma), trim(px))]
        }
    };
    if key.gain < 0.0 {
        lines.push("gain < 0: high values dimple".to_string());
    }
    lines
}

/// True where a sample of `side` pixels shows the spots' sigma as a ring: one scale (not
/// tiles' many), at least 2 px, inside the patch.
fn shows_ring(legend: &Legend, sigma_px: f64, side: u32) -> bool {
    legend.zoom_scales.is_empty() && sigma_px >= 2.0 && sigma_px * 2.0 < f64::from(side)
}

/// Height of one layer's block for its samples.
fn block_height(key: &LayerKey, samples: &[SampleSpot], legend: &Legend) -> u32 {
    TOP as u32 + 22 + 17 * size_lines(key, legend).len() as u32 + sample_layout(samples, &sample_labels(key, samples)).1
}

/// Height of the scale bar and north arrow's block.
const MAP_BLOCK: u32 = 84;
/// Height of the colour bar's block.
const COLOR_BLOCK: u32 = 78;

/// Height of the line under a hue-only colour bar that says so, pixels.
const HUE_NOTE: u32 = 18;

/// True for a colour map of one lightness (`terrain_hue`): the legend says that the
/// colour is hue only and the lightness the shading's.
fn hue_only(map: &crate::colormap::ColorMap) -> bool {
    map.name == "terrain_hue"
}
/// The colour bar's length, pixels.
pub const COLOR_BAR: u32 = 260;

/// The colour bar's labels over `lo..hi` as (label, tick position, label's left edge),
/// pixels along a bar [`COLOR_BAR`] long: round ticks, thinned (every other one dropped,
/// keeping zero where it is one) until the labels at 13 px stand 8 px apart, each label
/// centred on its tick and clamped to the bar.
fn color_ticks(lo: f64, hi: f64) -> Vec<(String, i32, i32)> {
    let place = |ticks: &[f64]| -> Vec<(String, i32, i32)> {
        ticks
            .iter()
            .map(|&v| {
                let label = super::tick_label(v);
                let x = ((v - lo) / (hi - lo) * f64::from(COLOR_BAR)).round() as i32;
                let w = Canvas::text_width(&label, LABEL_SIZE).ceil() as i32;
                let left = (x - w / 2).clamp(0, (COLOR_BAR as i32 - w).max(0));
                (label, x, left)
            })
            .collect()
    };
    let Some((mut ticks, _)) = super::round_ticks(lo, hi, 2) else {
        return place(&[lo]);
    };
    loop {
        let placed = place(&ticks);
        let apart = placed.windows(2).all(|w| {
            let right = w[0].2 + Canvas::text_width(&w[0].0, LABEL_SIZE).ceil() as i32;
            right + 8 <= w[1].2
        });
        if apart || ticks.len() <= 2 {
            if apart {
                return placed;
            }
            // two labels that still touch: the ends alone, or the low end alone
            return place(&ticks[..1]);
        }
        let keep = ticks.iter().position(|&v| v == 0.0).unwrap_or(0) % 2;
        ticks = ticks
            .iter()
            .enumerate()
            .filter(|(k, _)| k % 2 == keep)
            .map(|(_, &v)| v)
            .collect();
    }
}

/// Draws `legend` as a panel for an image of `image_size` pixels: right of it, as tall
/// as the image or its content; under it, as wide as the image, blocks side by side.
/// Every element is recorded in [`Panel::elements`] with its box.
pub fn draw(legend: &Legend, image_size: (u32, u32)) -> Result<Panel> {
    let mut blocks: Vec<(u32, u32)> = legend
        .layers
        .iter()
        .map(|(k, s)| (BLOCK_WIDTH, block_height(k, s, legend)))
        .collect();
    let bars: Vec<(&str, &(crate::shade::ColorKey, crate::colormap::ColorMap))> = [
        ("colour", legend.color.as_ref()),
        ("specular colour", legend.specular_color.as_ref()),
    ]
    .into_iter()
    .filter_map(|(t, c)| c.map(|c| (t, c)))
    .collect();
    blocks.extend(
        bars.iter()
            .map(|(_, (_, m))| (BLOCK_WIDTH, COLOR_BLOCK + if hue_only(m) { HUE_NOTE } else { 0 })),
    );
    if !legend.parameters.is_empty() {
        blocks.push((BLOCK_WIDTH, TOP as u32 + 30 + 18 * legend.parameters.len() as u32));
    }
    let map_block =
        legend.scale_bar.is_some() || legend.north.is_some() || legend.exaggeration != 1.0 || legend.tone.is_some();
    if map_block {
        blocks.push((BLOCK_WIDTH, MAP_BLOCK));
    }
    // where each block goes, and the panel's size
    let mut at = Vec::with_capacity(blocks.len());
    let (width, height) = match legend.place {
        LegendPlace::Bottom => {
            let columns = (image_size.0 / BLOCK_WIDTH).max(1);
            let (mut x, mut y, mut row) = (0, 0, 0);
            for (k, b) in blocks.iter().enumerate() {
                if (k as u32).is_multiple_of(columns) && k > 0 {
                    (x, y) = (0, y + row);
                    row = 0;
                }
                at.push((x, y));
                x += b.0;
                row = row.max(b.1);
            }
            (image_size.0.max(BLOCK_WIDTH), y + row + 8)
        }
        _ => {
            let mut y = 0;
            for b in &blocks {
                at.push((0, y));
                y += b.1;
            }
            (BLOCK_WIDTH, image_size.1.max(y + 8))
        }
    };
    let mut d = Drawn {
        canvas: Canvas::new(width, height, WHITE),
        elements: Vec::new(),
    };
    for (k, (key, samples)) in legend.layers.iter().enumerate() {
        let (x0, y0) = (at[k].0 as i32 + MARGIN, at[k].1 as i32 + TOP);
        let unit = match key.classes.len() {
            0 => key.units.clone(),
            n if n > MAX_CLASSES => format!("classes; {} more not shown", n - MAX_CLASSES),
            _ => "classes".to_string(),
        };
        let title = if unit.is_empty() {
            key.name.clone()
        } else {
            format!("{} ({unit})", key.name)
        };
        d.text(&title, (x0, y0), 17.0, ROOM);
        let lines = size_lines(key, legend);
        for (n, line) in lines.iter().enumerate() {
            d.text(line, (x0, y0 + 22 + 17 * n as i32), 13.0, ROOM);
        }
        let sigma_px = key.spots.sigma * legend.pixels_per_metre;
        let labels = sample_labels(key, samples);
        let layout = sample_layout(samples, &labels).0;
        let first_row = y0 + 22 + 17 * lines.len() as i32;
        for (n, s) in samples.iter().enumerate() {
            let (x, top) = (x0 + layout[n].0, first_row + layout[n].1);
            for j in 0..s.side {
                for i in 0..s.side {
                    let mut p = s.pixels[(j * s.side + i) as usize];
                    if let Some(t) = &legend.tone {
                        p = t.apply(p);
                    }
                    let [r, g, b, _] = crate::output::png_pixel(Vec4::new(p.x, p.y, p.z, 1.0), Aov::Shading);
                    d.canvas.put(x + i as i32, top + j as i32, [r, g, b]);
                }
            }
            d.mark("sample spot", (x, top), (x + s.side as i32, top + s.side as i32));
            // the spot's sigma at the image's scale, as a ring inside the patch
            let centre = (x + s.side as i32 / 2, top + s.side as i32 / 2);
            if shows_ring(legend, sigma_px, s.side) {
                d.canvas.ring(centre, sigma_px.round() as f32, [200, 60, 40]);
            }
            d.text(
                &labels[n],
                (x, top + s.side as i32 + 10),
                LABEL_SIZE,
                ROOM - layout[n].0,
            );
        }
    }
    for (b, (what, (key, map))) in bars.iter().enumerate() {
        let (bx, by) = at[legend.layers.len() + b];
        let (x0, y0) = (bx as i32 + MARGIN, by as i32 + TOP);
        let unit = units(key.source);
        let title = if unit.is_empty() {
            format!("{what}: {}", key.name)
        } else {
            format!("{what}: {} ({unit})", key.name)
        };
        d.text(&title, (x0, y0), 17.0, ROOM);
        for i in 0..COLOR_BAR {
            let col = map.eval((i as f32 + 0.5) / COLOR_BAR as f32);
            let [r, g, b, _] = crate::output::png_pixel(Vec4::new(col.x, col.y, col.z, 1.0), Aov::Shading);
            let x = x0 + i as i32;
            d.canvas.fill_rect((x, y0 + 14), (x + 1, y0 + 30), [r, g, b]);
        }
        d.mark("colour bar", (x0, y0 + 14), (x0 + COLOR_BAR as i32, y0 + 34));
        let (lo, hi) = key.range;
        for (label, x, left) in color_ticks(lo, hi) {
            let x = x0 + x.min(COLOR_BAR as i32 - 1);
            d.canvas.fill_rect((x, y0 + 30), (x + 1, y0 + 34), BLACK);
            d.text(&label, (x0 + left, y0 + 42), LABEL_SIZE, ROOM - left);
        }
        if hue_only(map) {
            d.text("hue only: lightness is relief and spots", (x0, y0 + 60), 12.0, ROOM);
        }
    }
    if !legend.parameters.is_empty() {
        let (bx, by) = at[legend.layers.len() + bars.len()];
        let (x0, y0) = (bx as i32 + MARGIN, by as i32 + TOP);
        d.text("lighting from data", (x0, y0), 17.0, ROOM);
        for (k, (name, key, [a, b])) in legend.parameters.iter().enumerate() {
            let (lo, hi) = key.range;
            let line = format!(
                "{name} {} .. {}: {} {} .. {}",
                trim(f64::from(*a)),
                trim(f64::from(*b)),
                key.name,
                trim(lo),
                trim(hi)
            );
            d.text(&line, (x0, y0 + 22 + 18 * k as i32), 13.0, ROOM);
        }
    }
    if map_block {
        let (bx, by) = at[blocks.len() - 1];
        let (x0, y0) = (bx as i32 + MARGIN, by as i32 + TOP);
        // the scale bar and its label on the left, at most SCALE_BAR_MAX long; the north
        // arrow in the block's last NORTH_ROOM pixels
        let north_left = x0 + ROOM - NORTH_ROOM;
        if let Some(bar) = legend.scale_bar {
            let len = (bar.pixels.round() as i32).min(north_left - x0 - 8);
            d.text(&bar.label(), (x0, y0), 14.0, north_left - x0 - 8);
            d.canvas.fill_rect((x0, y0 + 14), (x0 + len, y0 + 20), BLACK);
            d.mark("scale bar", (x0, y0 + 14), (x0 + len, y0 + 20));
        }
        if legend.exaggeration != 1.0 {
            let e = trim(f64::from(legend.exaggeration));
            d.text(
                &format!("relief exaggerated {e}x"),
                (x0, y0 + 36),
                13.0,
                north_left - x0 - 8,
            );
        }
        if let Some(t) = &legend.tone {
            let below = if legend.exaggeration != 1.0 { 53 } else { 36 };
            d.text(
                &format!("relief contrast {}x", trim(t.gain)),
                (x0, y0 + below),
                13.0,
                north_left - x0 - 8,
            );
        }
        if let Some(n) = legend.north {
            let centre = (north_left + NORTH_ROOM / 2, y0 + 34);
            let tip = (centre.0 + (n.x * 24.0) as i32, centre.1 + (n.y * 24.0) as i32);
            let tail = (centre.0 - (n.x * 24.0) as i32, centre.1 - (n.y * 24.0) as i32);
            let side = Vec2::new(-n.y, n.x) * 7.0;
            let wing = |s: f32| (centre.0 + (side.x * s) as i32, centre.1 + (side.y * s) as i32);
            d.canvas.fill_polygon(&[tip, wing(1.0), tail, wing(-1.0)], BLACK, 0.85);
            // "N" centred a little beyond the tip
            let [bx0, by0, bx1, by1] = Canvas::text_box("N", (0, 0), 14.0);
            let want = (tip.0 + (n.x * 12.0) as i32, tip.1 + (n.y * 12.0) as i32);
            let label = (want.0 - (bx0 + bx1) / 2, want.1 - (by0 + by1) / 2);
            d.canvas.text("N", label, 14.0, BLACK);
            let xs = [tip.0, tail.0, wing(1.0).0, wing(-1.0).0, label.0 + bx0, label.0 + bx1];
            let ys = [tip.1, tail.1, wing(1.0).1, wing(-1.0).1, label.1 + by0, label.1 + by1];
            let (min, max) = (
                xs.iter()
                    .zip(&ys)
                    .fold((i32::MAX, i32::MAX), |m, (x, y)| (m.0.min(*x), m.1.min(*y))),
                xs.iter()
                    .zip(&ys)
                    .fold((i32::MIN, i32::MIN), |m, (x, y)| (m.0.max(*x), m.1.max(*y))),
            );
            d.mark("north arrow", (min.0 - 1, min.1 - 1), (max.0 + 2, max.1 + 2));
        }
    }
    let Drawn { canvas, elements } = d;
    let rgba = canvas
        .rgb
        .chunks_exact(3)
        .flat_map(|p| [p[0], p[1], p[2], 255])
        .collect();
    Ok(Panel {
        width,
        height,
        rgba,
        elements,
    })
}

/// Width of the map block's part that holds the north arrow, pixels.
const NORTH_ROOM: i32 = 70;

/// The canvas an image of `image` pixels and `panel` make together: its size and where
/// the panel's top-left corner lies.
pub fn canvas(image: (u32, u32), panel: &Panel, place: LegendPlace) -> ((u32, u32), (u32, u32)) {
    match place {
        LegendPlace::Bottom => ((image.0.max(panel.width), image.1 + panel.height), (0, image.1)),
        _ => ((image.0 + panel.width, image.1.max(panel.height)), (image.0, 0)),
    }
}

/// Writes a PNG of an image of `image` pixels with `panel` at `place`, atomically, as it
/// is made: `produce` hands the image's 8-bit rows ([`crate::output::png_pixel`]'s
/// encoding), in order and whole, to the sink it is given, `band` rows at a time; they
/// reach the file laid out on the canvas as they come.
pub fn write_png_with_panel<T>(
    path: &std::path::Path,
    image: (u32, u32),
    panel: &Panel,
    place: LegendPlace,
    produce: impl FnOnce(u32, &mut (dyn FnMut(&[u8]) -> Result<()> + Send)) -> Result<T>,
) -> Result<T> {
    let mut composer = Composer::new(image, panel, place);
    let (width, height) = composer.size();
    crate::output::write_rgba8_bands(path, width, height, None, |band, sink| {
        let made = produce(band, &mut |rows| sink(&composer.rows(rows)))?;
        sink(&composer.rest())?;
        Ok(made)
    })
}

/// Lays the image's 8-bit rows out on the canvas with the panel, row by row as they
/// come, handing each finished band of canvas rows to `sink`.
pub struct Composer<'a> {
    image: (u32, u32),
    canvas: (u32, u32),
    panel_at: (u32, u32),
    panel: &'a Panel,
    next_row: u32,
}

impl<'a> Composer<'a> {
    /// A composer for an image of `image` pixels with `panel` at `place`.
    pub fn new(image: (u32, u32), panel: &'a Panel, place: LegendPlace) -> Composer<'a> {
        let (canvas, panel_at) = canvas(image, panel, place);
        Composer {
            image,
            canvas,
            panel_at,
            panel,
            next_row: 0,
        }
    }

    /// The canvas size, pixels.
    pub fn size(&self) -> (u32, u32) {
        self.canvas
    }

    /// One canvas row: image row `y`'s bytes where it has them (else transparent), the
    /// panel's where it lies.
    fn row(&self, y: u32, image_row: Option<&[u8]>, out: &mut Vec<u8>) {
        let start = out.len();
        out.resize(start + self.canvas.0 as usize * 4, 0);
        let row = &mut out[start..];
        if let Some(src) = image_row {
            row[..src.len()].copy_from_slice(src);
        }
        let (px, py) = self.panel_at;
        if y >= py && y < py + self.panel.height {
            let w = self.panel.width as usize * 4;
            let src = &self.panel.rgba[(y - py) as usize * w..][..w];
            row[px as usize * 4..][..w].copy_from_slice(src);
        }
    }

    /// Canvas rows for the image's next rows `rows` (whole rows of its width).
    pub fn rows(&mut self, rows: &[u8]) -> Vec<u8> {
        let stride = self.image.0 as usize * 4;
        let mut out = Vec::with_capacity(rows.len() / stride.max(1) * self.canvas.0 as usize * 4);
        for src in rows.chunks_exact(stride) {
            let y = self.next_row;
            self.row(y, Some(src), &mut out);
            self.next_row += 1;
        }
        out
    }

    /// The canvas rows after the image's last.
    pub fn rest(&mut self) -> Vec<u8> {
        let mut out = Vec::new();
        while self.next_row < self.canvas.1 {
            let y = self.next_row;
            self.row(y, None, &mut out);
            self.next_row += 1;
        }
        out
    }
}
