//! The camera stage: the scene's camera (or a framing of the surface's bounds) with the
//! image size.

use glam::Vec3;

use super::overrides::Overrides;
use crate::camera::{auto_frame, framed_aspect, Camera, Framing, Projection};
use crate::error::Result;
use crate::key;
use crate::scene::{LoadedScene, ProjectionKind};

/// Largest image side accepted, pixels.
pub const MAX_IMAGE_SIDE: u32 = 16384;

/// Builds the camera for the scene over `bounds`.
pub fn build_camera(scene: &LoadedScene, ov: &Overrides, bounds: (Vec3, Vec3), mesh: bool) -> Result<Camera> {
    let c = &scene.spec.camera;
    let default = if mesh {
        ProjectionKind::Perspective
    } else {
        ProjectionKind::Orthographic
    };
    let perspective = c.projection.unwrap_or(default) == ProjectionKind::Perspective;
    let azimuth = c.azimuth.unwrap_or(if mesh { 160.0 } else { 180.0 });
    let elevation = c.elevation.unwrap_or(if mesh {
        20.0
    } else if perspective {
        35.0
    } else {
        90.0
    });
    let fov = c.fov.unwrap_or(35.0);
    if !(fov > 0.0 && fov < 179.0) {
        return Err(scene.error_at(
            &key!["camera", "fov"],
            format!("field of view must be within 0..179 degrees, got {fov}"),
        ));
    }
    // a DEM seen straight down is a map: its extent fills the image (gdaldem's and every
    // GIS's convention), so W x H pixels of a W x H DEM are its cells; other views keep a
    // little space around the surface
    let plan = !mesh && !perspective && elevation.abs() > 89.0;
    let margin = c.margin.unwrap_or(if plan { 0.0 } else { 0.02 });
    // every number as it enters: a NaN or infinite one would give an empty or NaN image
    let finite = |name: &'static str, v: f32, range: std::ops::RangeInclusive<f32>, what: &str| {
        if v.is_finite() && range.contains(&v) {
            Ok(())
        } else {
            Err(scene.error_at(&key!["camera", name], format!("must be {what}, got {v}")))
        }
    };
    finite("azimuth", azimuth, -1e6..=1e6, "a finite angle in degrees")?;
    finite("elevation", elevation, -90.0..=90.0, "within -90..90 degrees")?;
    finite(
        "margin",
        margin,
        0.0..=10.0,
        "a fraction of the framed size within 0..10",
    )?;
    if let Some(vh) = c.view_height {
        finite("view_height", vh, f32::MIN_POSITIVE..=1e30, "a positive finite height")?;
    }
    for (name, v) in [("eye", c.eye), ("target", c.target), ("up", c.up)] {
        if let Some(v) = v.filter(|v| !v.iter().all(|x| x.is_finite() && x.abs() <= 1e30)) {
            return Err(scene.error_at(
                &key!["camera", name],
                format!("must be three finite numbers, got {v:?}"),
            ));
        }
    }
    let explicit = c.eye.zip(c.target);
    let fixed_aspect = explicit.is_some() || perspective;
    let (w, h) = image_size(scene, ov, || {
        if fixed_aspect {
            4.0 / 3.0
        } else {
            framed_aspect(bounds, azimuth, elevation)
        }
    })?;
    let framing = Framing {
        azimuth,
        elevation,
        perspective: perspective.then_some(fov),
        margin,
    };
    let mut cam = match explicit {
        Some((eye, target)) => {
            let up = c.up.map_or(Vec3::Y, Vec3::from);
            let projection = if perspective {
                Projection::Perspective { fov_y: fov }
            } else {
                let framed = auto_frame(bounds, &framing, w, h);
                match framed.projection {
                    Projection::Orthographic { height } => Projection::Orthographic {
                        height: c.view_height.unwrap_or(height),
                    },
                    p => p,
                }
            };
            if (Vec3::from(eye) - Vec3::from(target)).length_squared() == 0.0 {
                return Err(scene.error_at(&key!["camera", "eye"], "eye and target must differ"));
            }
            Camera::look_at(eye.into(), target.into(), up, projection, w, h)
        }
        None => auto_frame(bounds, &framing, w, h),
    };
    if let (Some(vh), Projection::Orthographic { .. }) = (c.view_height, cam.projection) {
        cam.projection = Projection::Orthographic { height: vh };
    }
    Ok(cam)
}

/// The image size from the flags or the scene (default 1024 x 0); a height of 0 follows
/// `aspect()` (width / height). Refuses sides outside 1..[`MAX_IMAGE_SIDE`].
fn image_size(scene: &LoadedScene, ov: &Overrides, aspect: impl FnOnce() -> f32) -> Result<(u32, u32)> {
    let (w, h) = ov
        .size
        .or(scene.spec.output.size.map(|[w, h]| (w, h)))
        .unwrap_or((1024, 0));
    let h = if h == 0 {
        ((w as f32 / aspect().clamp(0.05, 20.0)).round() as u32).max(1)
    } else {
        h
    };
    if w == 0 || w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE {
        return Err(scene.error_at(
            &key!["output", "size"],
            format!("image size {w} x {h} must be within 1..{MAX_IMAGE_SIDE} per side"),
        ));
    }
    Ok((w, h))
}
