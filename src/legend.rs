//! The key a reader needs to decode a DDS map, drawn into the PNG beside or under the
//! render (docs/design.md §16): per layer its name, the data's units, its spot size and a
//! row of sample spots at the data's low, middle and high values (a dimple where the
//! mapping is signed), each shaded with the scene's own material, lights and perturbation
//! at the image's scale; a scale bar and a north arrow on map views. Drawn on a
//! [`crate::canvas::Canvas`] (text in the bundled Ubuntu Light).

use glam::{DVec2, Vec2, Vec3, Vec4};

use crate::camera::{Camera, Projection};
use crate::canvas::{Canvas, BLACK, WHITE};
use crate::data::Range;
use crate::image::Aov;
use crate::model::{LegendPlace, SourceKind};
use crate::perturb::{modulated_normal, perturbation_from_gradient};
use crate::pipeline::{LayerKey, Prepared};
use crate::shade::{phong, Shading};
use crate::Result;

/// Width of one layer's block of the legend, pixels.
pub const BLOCK_WIDTH: u32 = 300;
/// The most pixels a sample spot's patch spans (three side by side in a block).
pub const MAX_PATCH: u32 = 80;
/// The fewest.
pub const MIN_PATCH: u32 = 14;

/// An 8-bit RGBA panel ([`crate::output::png_pixel`]'s encoding), row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width * height * 4` bytes.
    pub rgba: Vec<u8>,
}

/// One sample spot of the legend: a data value and the patch that shows it.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleSpot {
    /// The data value, data units.
    pub value: f64,
    /// The modulation F it maps to (times the layer's gain in the patch).
    pub modulation: f32,
    /// The patch's side, pixels.
    pub side: u32,
    /// Linear RGB of each patch pixel, row-major, north up.
    pub pixels: Vec<Vec3>,
}

/// The scale bar of a map view: a round length and the pixels it spans.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScaleBar {
    /// Length, metres (1, 2 or 5 times a power of ten).
    pub metres: f64,
    /// Length on the image, pixels.
    pub pixels: f64,
}

impl ScaleBar {
    /// Its label: metres below a kilometre, else kilometres.
    pub fn label(&self) -> String {
        if self.metres >= 1000.0 {
            format!("{} km", trim(self.metres / 1000.0))
        } else {
            format!("{} m", trim(self.metres))
        }
    }
}

/// The legend's geometry: everything drawn, before it is drawn.
#[derive(Clone, Debug)]
pub struct Legend {
    /// Where it goes.
    pub place: LegendPlace,
    /// Pixels per metre of the surface at the image's scale (at the surface's centre).
    pub pixels_per_metre: f64,
    /// One entry per layer: its key and sample spots.
    pub layers: Vec<(LayerKey, Vec<SampleSpot>)>,
    /// The scale bar, on an orthographic view straight down.
    pub scale_bar: Option<ScaleBar>,
    /// North on the image (unit, y down), where north shows.
    pub north: Option<Vec2>,
    /// The data-driven colour's key and map, for a colour bar.
    pub color: Option<(crate::shade::ColorKey, crate::colormap::ColorMap)>,
    /// The data-driven specular colour Os's key and map, for a second colour bar.
    pub specular_color: Option<(crate::shade::ColorKey, crate::colormap::ColorMap)>,
    /// Phong coefficients from data: name (ka, kd, ks, n), what drives it, and its values
    /// at the data's two ends.
    pub parameters: Vec<(&'static str, crate::shade::ColorKey, [f32; 2])>,
}

/// A number with at most three significant decimals and no trailing zeros.
fn trim(v: f64) -> String {
    let s = if v.abs() >= 100.0 || v == v.round() {
        format!("{v:.0}")
    } else if v.abs() >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    };
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// The units of a layer's data, where known.
pub fn units(source: SourceKind) -> &'static str {
    match source {
        SourceKind::Elevation => "m",
        SourceKind::Slope => "deg",
        SourceKind::Aspect => "deg from north",
        SourceKind::Northness => "cos(aspect)",
        SourceKind::Eastness => "sin(aspect)",
        SourceKind::Raster => "raster units",
        SourceKind::Gradient | SourceKind::Radial | SourceKind::Step | SourceKind::Constant => "",
    }
}

/// Pixels per metre at `depth` along the view (world units): an orthographic view's
/// everywhere, a perspective view's at that depth.
pub fn pixels_per_metre(camera: &Camera, depth: f32) -> f64 {
    let height = f64::from(camera.height);
    match camera.projection {
        Projection::Orthographic { height: h } => height / f64::from(h),
        Projection::Perspective { fov_y } => {
            let dist = f64::from(depth).max(f64::MIN_POSITIVE);
            height / (2.0 * dist * (0.5 * f64::from(fov_y)).to_radians().tan())
        }
    }
}

/// The data values a layer's samples show: low, middle and high of the mapping's bounds
/// (for a signed or zero-centred mapping, its negative end dimples).
pub fn sample_values(key: &LayerKey) -> Vec<f64> {
    if !key.classes.is_empty() {
        // a categorical layer shows each class (its value is modulation already)
        return key.classes.iter().take(MAX_CLASSES).map(|c| c.value).collect();
    }
    let (lo, hi) = (key.stats.lo, key.stats.hi);
    match key.mapping.range {
        Range::Zero => {
            let m = lo.abs().max(hi.abs());
            vec![-m, 0.0, m]
        }
        Range::Signed | Range::Unsigned => vec![lo, 0.5 * (lo + hi), hi],
    }
}

/// A sample spot: one spot of `key`'s layer at modulation F of `value`, centred on a
/// square patch, seen straight on at `pixels_per_metre`, shaded with `shading`'s material
/// and lights. The normal is seed eq. 2.4 for this one layer: the spot's analytic
/// perturbation (`SpotParams::one_spot_gradient`, the spot array's own sum for one
/// spot) times `g F`; the view, the lights and tangent space coincide, as in a plan view.
pub fn sample_spot(key: &LayerKey, value: f64, pixels_per_metre: f64, shading: &Shading) -> SampleSpot {
    let sigma_px = key.spots.sigma * pixels_per_metre;
    let reach = key.spots.truncate * sigma_px;
    let side = ((2.0 * reach).ceil() as u32 + 2).clamp(MIN_PATCH, MAX_PATCH);
    let modulation = key.modulation(value);
    let f = key.gain * modulation;
    let view = Vec3::Z;
    let mut pixels = Vec::with_capacity((side * side) as usize);
    let half = f64::from(side) * 0.5;
    for j in 0..side {
        for i in 0..side {
            // metres from the centre, y down the image (the surface's own v)
            let d = DVec2::new(f64::from(i) + 0.5 - half, f64::from(j) + 0.5 - half) / pixels_per_metre;
            let [dx, dy] = perturbation_from_gradient(key.spots.one_spot_gradient(d));
            let n = modulated_normal([(f, Vec2::new(dx, dy))]);
            pixels.push(phong(
                n,
                view,
                shading.material.od,
                &shading.material,
                &shading.lighting_view,
            ));
        }
    }
    SampleSpot {
        value,
        modulation,
        side,
        pixels,
    }
}

/// The largest 1, 2 or 5 times a power of ten metres that spans at most a quarter of
/// `width` pixels at `pixels_per_metre`.
pub fn scale_bar(width: u32, pixels_per_metre: f64) -> Option<ScaleBar> {
    let most = 0.25 * f64::from(width) / pixels_per_metre;
    if !(most.is_finite() && most > 0.0) {
        return None;
    }
    let power = 10f64.powf(most.log10().floor());
    let metres = [5.0, 2.0, 1.0].iter().map(|m| m * power).find(|&m| m <= most)?;
    Some(ScaleBar {
        metres,
        pixels: metres * pixels_per_metre,
    })
}

/// North (world -z, docs/design.md §2) on `camera`'s image at `depth` along the view,
/// unit with y down; `None` where it points along the view.
pub fn north_on_image(camera: &Camera, depth: f32) -> Option<Vec2> {
    let at = camera.eye + camera.forward * depth;
    let a = camera.to_pixel(at)?;
    let reach = depth.abs().max(1e-6) * 0.01;
    let b = camera.to_pixel(at + Vec3::NEG_Z * reach)?;
    let d = b - a;
    (d.length() > 1e-3 * (camera.width as f32)).then(|| d.normalize())
}

/// What a legend is drawn from: the view, the layers' keys and the shading.
#[derive(Clone, Copy, Debug)]
pub struct LegendInputs<'a> {
    /// Where it goes.
    pub place: LegendPlace,
    /// The view.
    pub camera: &'a Camera,
    /// The surface's bounds (world units), for the image's scale at its centre.
    pub bounds: (Vec3, Vec3),
    /// Each layer's key.
    pub keys: &'a [LayerKey],
    /// Material, lights and data-driven colour.
    pub shading: &'a Shading,
    /// True on a georeferenced DEM: a scale bar and north arrow mean something.
    pub georeferenced: bool,
}

/// The legend of `prepared`'s render, or `None` where it has none (`none`, or no
/// layers and nothing to show).
pub fn legend(prepared: &Prepared) -> Option<Legend> {
    legend_of(LegendInputs {
        place: prepared.settings.output.legend,
        camera: &prepared.camera,
        bounds: prepared.surface.bounds(),
        keys: &prepared.keys,
        shading: &prepared.shading,
        georeferenced: prepared.surface.georeferenced(),
    })
}

/// The legend of `inputs`, or `None` where it has none.
pub fn legend_of(inputs: LegendInputs) -> Option<Legend> {
    if inputs.place == LegendPlace::None {
        return None;
    }
    let camera = inputs.camera;
    let (lo, hi) = inputs.bounds;
    let depth = (0.5 * (lo + hi) - camera.eye).dot(camera.forward);
    let ppm = pixels_per_metre(camera, depth);
    let layers: Vec<(LayerKey, Vec<SampleSpot>)> = inputs
        .keys
        .iter()
        .map(|k| {
            let samples = sample_values(k)
                .into_iter()
                .map(|v| sample_spot(k, v, ppm, inputs.shading))
                .collect();
            (k.clone(), samples)
        })
        .collect();
    let straight_down = matches!(camera.projection, Projection::Orthographic { .. }) && camera.forward.y < -0.999;
    let scale_bar = (inputs.georeferenced && straight_down)
        .then(|| scale_bar(camera.width, ppm))
        .flatten();
    let north = if inputs.georeferenced {
        north_on_image(camera, depth)
    } else {
        None
    };
    let color = inputs
        .shading
        .color
        .as_ref()
        .and_then(|c| c.key.clone().map(|k| (k, c.map.clone())));
    let specular_color = inputs
        .shading
        .specular_color
        .as_ref()
        .and_then(|c| c.key.clone().map(|k| (k, c.map.clone())));
    let parameters: Vec<(&'static str, crate::shade::ColorKey, [f32; 2])> = match &inputs.shading.vary {
        Some(v) => (0..4)
            .filter_map(|k| {
                v.keys[k].clone().map(|key| {
                    (
                        crate::shade::parameter_name(k, inputs.shading.material.brdf),
                        key,
                        [v.lo[k], v.hi[k]],
                    )
                })
            })
            .collect(),
        None => Vec::new(),
    };
    if layers.is_empty()
        && scale_bar.is_none()
        && north.is_none()
        && color.is_none()
        && specular_color.is_none()
        && parameters.is_empty()
    {
        return None;
    }
    Some(Legend {
        place: inputs.place,
        pixels_per_metre: ppm,
        layers,
        scale_bar,
        north,
        color,
        specular_color,
        parameters,
    })
}

/// Most classes a categorical layer's legend lists (the rest are counted).
pub const MAX_CLASSES: usize = 12;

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scale_bars_are_round_and_span_their_label() {
        // 2 px a metre on a 1000 px image: a quarter is 125 m, so 100 m over 200 px
        let bar = scale_bar(1000, 2.0).expect("a bar");
        assert_eq!(
            (bar.metres, bar.pixels, bar.label()),
            (100.0, 200.0, "100 m".to_string())
        );
        let bar = scale_bar(1024, 1.0 / 30.0).expect("a bar");
        assert_eq!((bar.metres, bar.label()), (5000.0, "5 km".to_string()));
        assert!((bar.pixels - 5000.0 / 30.0).abs() < 1e-9);
        assert_eq!(scale_bar(100, 0.0), None);
        assert_eq!(trim(2.50), "2.5");
        assert_eq!(trim(12.345), "12.3");
    }
}
