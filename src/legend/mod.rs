//! The key a reader needs to decode a DDS map, drawn into the PNG beside or under the
//! render (docs/design.md §16): per layer its name, the data's units, its spot size and a
//! row of sample spots at the data's low, middle and high values (a dimple where the
//! mapping is signed), each shaded with the scene's own material, lights and perturbation
//! at the image's scale; a scale bar and a north arrow on map views. What the legend
//! says is made here ([`legend_of`]); [`draw`] lays it out on a
//! [`crate::canvas::Canvas`] (text in the bundled Ubuntu Light) and writes it beside an
//! image.

mod draw;
mod ticks;

pub use draw::{canvas, draw, write_png_with_panel, Composer, COLOR_BAR};
pub use ticks::{round_ticks, sample_ticks, tick_label};

use glam::{DVec2, Vec2, Vec3};

use crate::camera::{Camera, Projection};
use crate::data::Range;
use crate::model::{LegendPlace, SourceKind};
use crate::perturb::{modulated_normal, perturbation_from_gradient};
use crate::pipeline::{LayerKey, Prepared};
use crate::shade::{phong, Shading};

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
    /// What was drawn where: each text, patch, bar and arrow with its box.
    pub elements: Vec<Element>,
}

/// One thing the legend draws and the pixels it covers.
#[derive(Clone, Debug, PartialEq)]
pub struct Element {
    /// What it is: a text's own words, else a name (`sample spot`, `colour bar`, ...).
    pub what: String,
    /// Its box `[x0, y0, x1, y1]` on the panel, pixels, `x1` and `y1` exclusive.
    pub rect: [i32; 4],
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
    /// The relief's vertical exaggeration (said under the scale bar when not 1).
    pub exaggeration: f32,
    /// On tiles, each zoom level and its pixels per metre (ascending): sigma is given
    /// per zoom and no ring is drawn. Empty for one image.
    pub zoom_scales: Vec<(u8, f64)>,
    /// The relief contrast curve the map's pixels go through (the sample spots go
    /// through it too; its gain is said under the scale bar).
    pub tone: Option<crate::display::Tone>,
}

/// A number with at most three significant decimals and no trailing zeros.
pub(crate) fn trim(v: f64) -> String {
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

/// The units of a layer's data, where known ([`SourceKind::units`]).
pub fn units(source: SourceKind) -> &'static str {
    source.units()
}

/// Pixels per metre at `depth` along the view (world units): an orthographic view's
/// everywhere, a perspective view's at that depth.
pub fn pixels_per_metre(camera: &Camera, depth: f32) -> f64 {
    let height = f64::from(camera.height);
    match camera.projection {
        Projection::Orthographic { height: h, .. } => height / f64::from(h),
        Projection::Perspective { fov_y } => {
            let dist = f64::from(depth).max(f64::MIN_POSITIVE);
            height / (2.0 * dist * (0.5 * f64::from(fov_y)).to_radians().tan())
        }
    }
}

/// The data values a layer's samples show: round values ([`sample_ticks`]) low, middle
/// and high in the mapping's bounds (for a zero-centred mapping, symmetric about 0).
pub fn sample_values(key: &LayerKey) -> Vec<f64> {
    if !key.classes.is_empty() {
        // a categorical layer shows each class (its value is modulation already)
        return key.classes.iter().take(MAX_CLASSES).map(|c| c.value).collect();
    }
    let (lo, hi) = (key.stats.lo, key.stats.hi);
    match key.mapping.range {
        Range::Zero => {
            let m = lo.abs().max(hi.abs());
            sample_ticks(-m, m)
        }
        Range::Signed | Range::Unsigned => sample_ticks(lo, hi),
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

/// The longest a scale bar is drawn, pixels (it shares its block with the north arrow).
pub const SCALE_BAR_MAX: f64 = 190.0;

/// The largest 1, 2 or 5 times a power of ten metres that spans at most a quarter of
/// `width` pixels, and at most [`SCALE_BAR_MAX`], at `pixels_per_metre`.
pub fn scale_bar(width: u32, pixels_per_metre: f64) -> Option<ScaleBar> {
    let most = (0.25 * f64::from(width)).min(SCALE_BAR_MAX) / pixels_per_metre;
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
    /// The relief's vertical exaggeration (said when it is not 1).
    pub exaggeration: f32,
    /// The relief contrast curve of the map's pixels.
    pub tone: Option<&'a crate::display::Tone>,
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
        exaggeration: prepared.surface.exaggeration(),
        tone: prepared.tone.as_ref(),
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
        && inputs.tone.is_none()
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
        exaggeration: inputs.exaggeration,
        zoom_scales: Vec::new(),
        tone: inputs.tone.cloned(),
    })
}

/// The zoom level (and its pixels per metre) a tile legend draws `key`'s sample spots
/// at: the deepest of `zoom_scales` whose spot fits a patch of [`MAX_PATCH`] pixels,
/// else the shallowest.
pub fn sample_zoom(key: &LayerKey, zoom_scales: &[(u8, f64)]) -> Option<(u8, f64)> {
    let fits = |ppm: f64| 2.0 * key.spots.truncate * key.spots.sigma * ppm + 2.0 <= f64::from(MAX_PATCH);
    zoom_scales
        .iter()
        .rev()
        .find(|(_, ppm)| fits(*ppm))
        .or(zoom_scales.first())
        .copied()
}

/// Makes `legend` a tile pyramid's: sigma given at each of `zoom_scales` (zoom level,
/// pixels per metre; ascending) and each layer's samples drawn at its
/// [`sample_zoom`].
pub fn at_zooms(legend: &mut Legend, zoom_scales: Vec<(u8, f64)>, shading: &Shading) {
    for (key, samples) in &mut legend.layers {
        if let Some((_, ppm)) = sample_zoom(key, &zoom_scales) {
            *samples = samples
                .iter()
                .map(|s| sample_spot(key, s.value, ppm, shading))
                .collect();
        }
    }
    legend.zoom_scales = zoom_scales;
}

/// Most classes a categorical layer's legend lists (the rest are counted).
pub const MAX_CLASSES: usize = 12;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scale_bars_are_round_and_span_their_label() {
        // 2 px a metre on a 1000 px image: a quarter is 125 m, but the bar is at most
        // 190 px (95 m), so 50 m over 100 px
        let bar = scale_bar(1000, 2.0).expect("a bar");
        assert_eq!((bar.metres, bar.pixels, bar.label()), (50.0, 100.0, "50 m".to_string()));
        let bar = scale_bar(400, 2.0).expect("a bar");
        assert_eq!((bar.metres, bar.pixels), (50.0, 100.0));
        let bar = scale_bar(1024, 1.0 / 30.0).expect("a bar");
        assert_eq!((bar.metres, bar.label()), (5000.0, "5 km".to_string()));
        assert!((bar.pixels - 5000.0 / 30.0).abs() < 1e-9);
        assert_eq!(scale_bar(100, 0.0), None);
        assert_eq!(trim(2.50), "2.5");
        assert_eq!(trim(12.345), "12.3");
    }
}
