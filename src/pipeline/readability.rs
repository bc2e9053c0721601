//! Whether the image can show each layer's spots (issue 29, item 7): a spot of sigma
//! under [`MIN_SIGMA_PX`] pixels is a texture too fine to read, and two layers whose
//! sigmas are within [`MIN_SIGMA_RATIO`] of each other cannot be told apart by size.
//! What it finds is a warning line, never a failure.

use glam::Vec3;

use crate::camera::{Camera, Projection};
use crate::settings::LayerSettings;

/// Smallest spot sigma, pixels, at which a reader sees a spot as a bump (below it the
/// spots alias into speckle whatever the filtering).
pub const MIN_SIGMA_PX: f64 = 1.5;

/// Smallest ratio of two layers' sigmas at which their spots read as two sizes.
pub const MIN_SIGMA_RATIO: f64 = 1.5;

/// World units per pixel where the view meets the middle of `bounds`.
pub fn pixel_at_centre(camera: &Camera, bounds: (Vec3, Vec3)) -> f64 {
    match camera.projection {
        Projection::Orthographic { height, pixel_aspect } => {
            // the pixel's geometric mean side (square but on a geographic DEM's own grid)
            height as f64 / camera.height as f64 * (pixel_aspect as f64).sqrt()
        }
        Projection::Perspective { fov_y } => {
            let centre = 0.5 * (bounds.0 + bounds.1);
            let depth = (centre - camera.eye).dot(camera.forward).max(1e-6) as f64;
            2.0 * depth * (0.5 * fov_y as f64).to_radians().tan() / camera.height as f64
        }
    }
}

/// The warnings for `layers` seen by `camera` at `pixel` world units (named `unit`: `m`
/// on terrain) a pixel: the layers whose spots are too small, naming the image width
/// that would show them, and the pairs whose sigmas are too close.
pub fn warnings(layers: &[LayerSettings], camera: &Camera, pixel: f64, unit: &str) -> Vec<String> {
    let mut out = Vec::new();
    for l in layers {
        let px = l.spots.sigma / pixel;
        if px.is_finite() && px < MIN_SIGMA_PX {
            let width = (camera.width as f64 * MIN_SIGMA_PX / px).ceil();
            out.push(format!(
                "layer {:?}: its spots (sigma {} {unit}) are {:.2} px at {} x {}, too small to read: render at --size {}x0 or wider, or give it a sigma of at least {} {unit}",
                l.name,
                short(l.spots.sigma),
                px,
                camera.width,
                camera.height,
                width,
                short(MIN_SIGMA_PX * pixel)
            ));
        }
    }
    out.extend(close_sigmas(layers));
    out
}

/// The pairs of layers whose sigmas are within [`MIN_SIGMA_RATIO`] of each other.
pub fn close_sigmas(layers: &[LayerSettings]) -> Vec<String> {
    let mut out = Vec::new();
    for (i, a) in layers.iter().enumerate() {
        for b in &layers[i + 1..] {
            let ratio = a.spots.sigma.max(b.spots.sigma) / a.spots.sigma.min(b.spots.sigma);
            if ratio < MIN_SIGMA_RATIO {
                out.push(format!(
                    "layers {:?} and {:?}: sigmas {} and {} (ratio {:.2}) are too close to tell their spots apart; make one at least {MIN_SIGMA_RATIO}x the other",
                    a.name,
                    b.name,
                    short(a.spots.sigma),
                    short(b.spots.sigma),
                    ratio
                ));
            }
        }
    }
    out
}

/// `v` with at most four significant digits, no trailing zeros.
pub(crate) fn short(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (3 - v.abs().log10().floor() as i32).max(0) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spots::SpotParams;

    fn layer(name: &str, sigma: f64) -> LayerSettings {
        LayerSettings {
            name: name.into(),
            source: crate::settings::DataSource::Field(crate::data::Field::Slope),
            spots: SpotParams::with_sigma(sigma),
            truncate_given: false,
            spacing_given: false,
            gain: 1.0,
            map: crate::data::Mapping::default(),
            modulation: crate::model::Modulation::Spot,
            units: String::new(),
        }
    }

    #[test]
    fn small_spots_and_close_sigmas_are_named() {
        let cam = Camera::look_at(
            Vec3::new(0.0, 10.0, 0.0),
            Vec3::ZERO,
            Vec3::NEG_Z,
            Projection::Orthographic {
                height: 1000.0,
                pixel_aspect: 1.0,
            },
            500,
            500,
        );
        // 2 world units a pixel: sigma 2 is 1 px, sigma 10 is 5 px
        let w = warnings(&[layer("fine", 2.0), layer("coarse", 10.0)], &cam, 2.0, "m");
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].contains("\"fine\"") && w[0].contains("--size 750x0"), "{}", w[0]);
        let w = warnings(&[layer("a", 10.0), layer("b", 12.0)], &cam, 2.0, "m");
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].contains("ratio 1.20"), "{}", w[0]);
        assert!(warnings(&[layer("a", 10.0), layer("b", 20.0)], &cam, 2.0, "m").is_empty());
    }
}
