//! Laying a [`Legend`] out on a canvas (a block per layer, colour bar, lighting from
//! data, scale bar and north), and writing it beside or under an image as its rows come.

use glam::{Vec2, Vec4};

use super::{trim, units, Legend, Panel, SampleSpot, BLOCK_WIDTH, MAX_CLASSES, MIN_PATCH};
use crate::canvas::{Canvas, BLACK, WHITE};
use crate::image::Aov;
use crate::model::{LegendPlace, SourceKind};
use crate::pipeline::LayerKey;
use crate::Result;

/// Where each sample goes in its layer's block (pixels right of the block's text and
/// below its title lines), rows wrapped at the block's width; and the rows' height.
fn sample_layout(samples: &[SampleSpot], labels: &[String]) -> (Vec<(i32, i32)>, u32) {
    let (mut x, mut y, mut row) = (0i32, 0i32, 0u32);
    let mut at = Vec::with_capacity(samples.len());
    for (s, label) in samples.iter().zip(labels) {
        // 13 px text is about 7 px a character
        let w = s.side.max(60).max(7 * label.chars().count() as u32) as i32;
        if x > 0 && x + w > BLOCK_WIDTH as i32 - 24 {
            (x, y) = (0, y + (row + 22) as i32);
            row = 0;
        }
        at.push((x, y));
        x += w + 14;
        row = row.max(s.side);
    }
    (at, y as u32 + row.max(MIN_PATCH) + 22)
}

/// Each sample's label: its class's, or its value with a short unit.
fn sample_labels(key: &LayerKey, samples: &[SampleSpot]) -> Vec<String> {
    let short = match key.source {
        SourceKind::Slope | SourceKind::Aspect => "°",
        SourceKind::Elevation => " m",
        _ => "",
    };
    samples
        .iter()
        .enumerate()
        .map(|(n, s)| match key.classes.get(n) {
            Some(c) => c.label.clone(),
            None => format!("{}{short}", trim(s.value)),
        })
        .collect()
}

/// Height of one layer's block for its samples.
fn block_height(key: &LayerKey, samples: &[SampleSpot]) -> u32 {
    44 + sample_layout(samples, &sample_labels(key, samples)).1
}

/// Height of the scale bar and north arrow's block.
const MAP_BLOCK: u32 = 70;
/// Height of the colour bar's block.
const COLOR_BLOCK: u32 = 64;
/// The colour bar's length, pixels.
pub const COLOR_BAR: u32 = 260;

/// Draws `legend` as a panel for an image of `image_size` pixels: right of it, as tall
/// as the image or its content; under it, as wide as the image, blocks side by side.
pub fn draw(legend: &Legend, image_size: (u32, u32)) -> Result<Panel> {
    let mut blocks: Vec<(u32, u32)> = legend
        .layers
        .iter()
        .map(|(k, s)| (BLOCK_WIDTH, block_height(k, s)))
        .collect();
    let bars: Vec<(&str, &(crate::shade::ColorKey, crate::colormap::ColorMap))> = [
        ("colour", legend.color.as_ref()),
        ("specular colour", legend.specular_color.as_ref()),
    ]
    .into_iter()
    .filter_map(|(t, c)| c.map(|c| (t, c)))
    .collect();
    blocks.extend(bars.iter().map(|_| (BLOCK_WIDTH, COLOR_BLOCK)));
    if !legend.parameters.is_empty() {
        blocks.push((BLOCK_WIDTH, 30 + 18 * legend.parameters.len() as u32));
    }
    let map_block = legend.scale_bar.is_some() || legend.north.is_some();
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
            let mut y = 8;
            for b in &blocks {
                at.push((0, y));
                y += b.1;
            }
            (BLOCK_WIDTH, image_size.1.max(y + 8))
        }
    };
    let mut c = Canvas::new(width, height, WHITE);
    for (k, (key, samples)) in legend.layers.iter().enumerate() {
        let (x0, y0) = (at[k].0 as i32 + 12, at[k].1 as i32);
        let unit = match key.classes.len() {
            0 => units(key.source).to_string(),
            n if n > MAX_CLASSES => format!("classes; {} more not shown", n - MAX_CLASSES),
            _ => "classes".to_string(),
        };
        let title = if unit.is_empty() {
            key.name.clone()
        } else {
            format!("{} ({unit})", key.name)
        };
        c.text(&title, (x0, y0), 17.0, BLACK);
        let sigma_px = key.spots.sigma * legend.pixels_per_metre;
        let size = format!(
            "spots: σ {} m = {} px (ring){}",
            trim(key.spots.sigma),
            trim(sigma_px),
            if key.gain < 0.0 {
                "; gain < 0: high values dimple"
            } else {
                ""
            }
        );
        c.text(&size, (x0, y0 + 20), 13.0, BLACK);
        let labels = sample_labels(key, samples);
        let layout = sample_layout(samples, &labels).0;
        for (n, s) in samples.iter().enumerate() {
            let (x, top) = (x0 + layout[n].0, y0 + 40 + layout[n].1);
            for j in 0..s.side {
                for i in 0..s.side {
                    let p = s.pixels[(j * s.side + i) as usize];
                    let [r, g, b, _] = crate::output::png_pixel(Vec4::new(p.x, p.y, p.z, 1.0), Aov::Shading);
                    c.put(x + i as i32, top + j as i32, [r, g, b]);
                }
            }
            // the spot's sigma at the image's scale, as a ring
            let centre = (x + s.side as i32 / 2, top + s.side as i32 / 2);
            if sigma_px >= 2.0 && sigma_px * 2.0 < f64::from(s.side) {
                c.ring(centre, sigma_px.round() as f32, [200, 60, 40]);
            }
            c.text(&labels[n], (x, top + s.side as i32 + 4), 13.0, BLACK);
        }
    }
    for (b, (what, (key, map))) in bars.iter().enumerate() {
        let (bx, by) = at[legend.layers.len() + b];
        let (x0, y0) = (bx as i32 + 12, by as i32);
        let unit = units(key.source);
        let title = if unit.is_empty() {
            format!("{what}: {}", key.name)
        } else {
            format!("{what}: {} ({unit})", key.name)
        };
        c.text(&title, (x0, y0), 17.0, BLACK);
        for i in 0..COLOR_BAR {
            let col = map.eval((i as f32 + 0.5) / COLOR_BAR as f32);
            let [r, g, b, _] = crate::output::png_pixel(Vec4::new(col.x, col.y, col.z, 1.0), Aov::Shading);
            let x = x0 + i as i32;
            c.fill_rect((x, y0 + 22), (x + 1, y0 + 38), [r, g, b]);
        }
        let (lo, hi) = key.range;
        for (f, v) in [(0.0, lo), (0.5, 0.5 * (lo + hi)), (1.0, hi)] {
            let x = x0 + (f * f64::from(COLOR_BAR)) as i32 - if f > 0.9 { 30 } else { 0 };
            c.text(&trim(v), (x, y0 + 42), 13.0, BLACK);
        }
    }
    if !legend.parameters.is_empty() {
        let (bx, by) = at[legend.layers.len() + bars.len()];
        let (x0, y0) = (bx as i32 + 12, by as i32);
        c.text("lighting from data", (x0, y0), 17.0, BLACK);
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
            c.text(&line, (x0, y0 + 22 + 18 * k as i32), 13.0, BLACK);
        }
    }
    if map_block {
        let (bx, by) = at[blocks.len() - 1];
        let (x0, y0) = (bx as i32 + 12, by as i32 + 6);
        if let Some(bar) = legend.scale_bar {
            let len = bar.pixels.round() as i32;
            c.fill_rect((x0, y0 + 20), (x0 + len, y0 + 26), BLACK);
            c.text(&bar.label(), (x0, y0), 14.0, BLACK);
        }
        if let Some(n) = legend.north {
            let centre = (x0 + BLOCK_WIDTH as i32 - 60, y0 + 34);
            let tip = (centre.0 + (n.x * 24.0) as i32, centre.1 + (n.y * 24.0) as i32);
            let tail = (centre.0 - (n.x * 24.0) as i32, centre.1 - (n.y * 24.0) as i32);
            let side = Vec2::new(-n.y, n.x) * 7.0;
            let wing = |s: f32| (centre.0 + (side.x * s) as i32, centre.1 + (side.y * s) as i32);
            c.fill_polygon(&[tip, wing(1.0), tail, wing(-1.0)], BLACK, 0.85);
            let label = (tip.0 + (n.x * 10.0) as i32 - 5, tip.1 + (n.y * 10.0) as i32 - 8);
            c.text("N", label, 15.0, BLACK);
        }
    }
    let rgb = c.rgb;
    let rgba = rgb.chunks_exact(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect();
    Ok(Panel { width, height, rgba })
}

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
