//! The camera stage: the settings' camera (or a framing of the surface's bounds) with the
//! image size.

use glam::Vec3;

use crate::camera::{auto_frame, framed_aspect, Camera, Framing, Projection, MAX_IMAGE_SIDE};
use crate::error::Result;
use crate::model::ProjectionKind;
use crate::settings::Settings;

/// Builds the settings' camera over `bounds` (checked where the settings were resolved).
pub fn build_camera(settings: &Settings, bounds: (Vec3, Vec3)) -> Result<Camera> {
    let c = &settings.camera;
    let perspective = c.projection == ProjectionKind::Perspective;
    let fixed_aspect = c.eye_target.is_some() || perspective;
    let (w, h) = image_size(settings.output.size, || {
        if fixed_aspect {
            4.0 / 3.0
        } else {
            framed_aspect(bounds, c.azimuth, c.elevation)
        }
    });
    if h > MAX_IMAGE_SIDE {
        return Err(settings.error_at(
            &crate::key!["output", "size"],
            format!(
                "image size {w} x {h} (the height from the framed aspect) must be within 1..{MAX_IMAGE_SIDE} per side"
            ),
        ));
    }
    let framing = Framing {
        azimuth: c.azimuth,
        elevation: c.elevation,
        perspective: perspective.then_some(c.fov),
        margin: c.margin,
    };
    let mut cam = match c.eye_target {
        Some((eye, target)) => {
            let up = c.up.unwrap_or(Vec3::Y);
            let projection = if perspective {
                Projection::Perspective { fov_y: c.fov }
            } else {
                let framed = auto_frame(bounds, &framing, w, h);
                match framed.projection {
                    Projection::Orthographic { height, pixel_aspect } => Projection::Orthographic {
                        height: c.view_height.unwrap_or(height),
                        pixel_aspect,
                    },
                    p => p,
                }
            };
            Camera::look_at(eye, target, up, projection, w, h)
        }
        None => auto_frame(bounds, &framing, w, h),
    };
    if let (Some(vh), Projection::Orthographic { .. }) = (c.view_height, cam.projection) {
        cam.projection = Projection::Orthographic {
            height: vh,
            pixel_aspect: 1.0,
        };
    }
    Ok(cam)
}

/// The image size `(w, h)`; a height of 0 follows `aspect()` (width / height).
fn image_size((w, h): (u32, u32), aspect: impl FnOnce() -> f32) -> (u32, u32) {
    let h = if h == 0 {
        ((w as f32 / aspect().clamp(0.05, 20.0)).round() as u32).max(1)
    } else {
        h
    };
    (w, h)
}
