//! The viewer's orbit camera: azimuth, elevation and distance around a target.

use glam::{Vec2, Vec3};

use crate::camera::{view_direction, Camera, Projection};

/// Orbit camera state around a target.
#[derive(Clone, Copy, Debug)]
pub struct Orbit {
    /// The point orbited, world units.
    pub target: Vec3,
    /// Compass azimuth of the eye, degrees.
    pub azimuth: f32,
    /// Elevation of the eye above the horizon, degrees.
    pub elevation: f32,
    /// Eye-target distance, world units.
    pub distance: f32,
    /// Projection (orthographic height or perspective field of view).
    pub projection: Projection,
}

impl Orbit {
    /// The orbit that reproduces `cam` around `target`.
    pub fn from_camera(cam: &Camera, target: Vec3) -> Orbit {
        let d = cam.eye - target;
        let dir = d.normalize_or(Vec3::Y);
        Orbit {
            target,
            azimuth: dir.x.atan2(-dir.z).to_degrees(),
            elevation: dir.y.clamp(-1.0, 1.0).asin().to_degrees(),
            distance: d.length().max(1e-6),
            projection: cam.projection,
        }
    }

    /// The camera for a `width x height` image.
    pub fn camera(&self, width: u32, height: u32) -> Camera {
        let dir = view_direction(self.azimuth, self.elevation);
        let up = if self.elevation.abs() > 89.0 {
            -Vec3::new(self.azimuth.to_radians().sin(), 0.0, -self.azimuth.to_radians().cos())
        } else {
            Vec3::Y
        };
        Camera::look_at(
            self.target + dir * self.distance,
            self.target,
            up,
            self.projection,
            width,
            height,
        )
    }

    /// Orbits by a mouse drag of `d` pixels (0.3 degrees per pixel).
    pub fn rotate(&mut self, d: Vec2) {
        self.azimuth -= 0.3 * d.x;
        self.elevation = (self.elevation + 0.3 * d.y).clamp(-89.9, 90.0);
    }

    /// Moves the target with a drag of `d` pixels on a `width x height` image, so the
    /// surface follows the pointer.
    pub fn pan(&mut self, d: Vec2, width: u32, height: u32) {
        let cam = self.camera(width, height);
        let scale = match cam.projection {
            Projection::Orthographic { height, .. } => height / cam.height as f32,
            Projection::Perspective { .. } => self.distance / cam.height as f32,
        };
        self.target += (-cam.right * d.x + cam.up * d.y) * scale;
    }

    /// Zooms by `lines` wheel lines (10 % each).
    pub fn zoom(&mut self, lines: f32) {
        let f = 0.9f32.powf(lines);
        match &mut self.projection {
            Projection::Orthographic { height, .. } => *height *= f,
            Projection::Perspective { .. } => self.distance *= f,
        }
    }
}
