//! The camera as the rasteriser sees it: a world-to-clip matrix whose pixel centres are
//! the CPU's ray positions, and a depth range that holds the whole surface.

use glam::{Mat4, Vec3, Vec4};

use crate::camera::{Camera, Projection};

/// World-to-clip matrix reproducing the camera's rays for a depth range [near, far]
/// (wgpu clip space: z in 0..1).
pub fn view_projection(cam: &Camera, near: f32, far: f32) -> Mat4 {
    let e = cam.eye;
    // rows: x = (p - eye) . right, y = (p - eye) . up, d = (p - eye) . forward
    let row = |a: Vec3| a.extend(-a.dot(e));
    let (rx, ry, rd) = (row(cam.right), row(cam.up), row(cam.forward));
    let aspect = cam.width as f32 / cam.height as f32;
    let rows = match cam.projection {
        Projection::Orthographic { height, pixel_aspect } => {
            let (hw, hh) = (0.5 * height * aspect * pixel_aspect, 0.5 * height);
            [
                rx / hw,
                ry / hh,
                (rd - Vec4::new(0.0, 0.0, 0.0, near)) / (far - near),
                Vec4::W,
            ]
        }
        Projection::Perspective { fov_y } => {
            let t = (0.5 * fov_y.to_radians()).tan();
            let a = far / (far - near);
            [
                rx / (t * aspect),
                ry / t,
                rd * a - Vec4::new(0.0, 0.0, 0.0, a * near),
                rd,
            ]
        }
    };
    Mat4::from_cols(rows[0], rows[1], rows[2], rows[3]).transpose()
}

/// Depth range (near, far) that holds the whole surface in front of the camera:
/// [`Camera::depth_extent`] with a 1 % margin beyond the far corner, and in perspective a
/// near plane at half the nearest corner (at least 1e-5 of far).
pub fn depth_range(cam: &Camera, bounds: (Vec3, Vec3)) -> (f32, f32) {
    let (nearest, farthest) = cam.depth_extent(bounds);
    let far = farthest.max(0.0).max(1e-3) * 1.01 + 1e-3;
    let near = match cam.projection {
        Projection::Orthographic { .. } => nearest.min(0.0) - 0.01 * far,
        Projection::Perspective { .. } => (nearest * 0.5).max(far * 1e-5),
    };
    (near, far)
}
