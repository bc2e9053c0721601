//! Cameras: orthographic and perspective, with automatic framing of a surface's bounds.
//!
//! Image pixel (x, y) has its centre at (x + 0.5, y + 0.5); y grows downward. View space
//! is x right, y up, z toward the viewer (docs/design.md §5).

use glam::{Vec2, Vec3};

/// Largest image side accepted, pixels.
pub const MAX_IMAGE_SIDE: u32 = 16384;

/// How rays leave the camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// Parallel rays; `height` is the world height (metres) the image spans.
    Orthographic {
        /// World height of the view, metres.
        height: f32,
        /// A pixel's world width over its world height: 1 for square pixels; a plan view
        /// on a geographic DEM's own grid has the cells' ratio (narrower than tall away
        /// from the equator).
        pixel_aspect: f32,
    },
    /// Rays from the eye; `fov_y` is the vertical field of view, degrees.
    Perspective {
        /// Vertical field of view, degrees.
        fov_y: f32,
    },
}

/// A placed camera with an image size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position, metres (for orthographic: a point on the image plane's centre line).
    pub eye: Vec3,
    /// Unit viewing direction.
    pub forward: Vec3,
    /// Unit image-right direction.
    pub right: Vec3,
    /// Unit image-up direction.
    pub up: Vec3,
    /// Projection.
    pub projection: Projection,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
}

/// A primary ray.
#[derive(Clone, Copy, Debug)]
pub struct CameraRay {
    /// Origin, metres.
    pub origin: Vec3,
    /// Unit direction.
    pub dir: Vec3,
}

impl Camera {
    /// A camera at `eye` looking at `target` with `up_hint` roughly up.
    pub fn look_at(eye: Vec3, target: Vec3, up_hint: Vec3, projection: Projection, width: u32, height: u32) -> Camera {
        let forward = (target - eye).normalize();
        let mut right = forward.cross(up_hint);
        if right.length_squared() < 1e-12 {
            right = forward.any_orthonormal_vector();
        }
        let right = right.normalize();
        let up = right.cross(forward);
        Camera {
            eye,
            forward,
            right,
            up,
            projection,
            width,
            height,
        }
    }

    /// World direction of a view-space vector (x right, y up, z toward the viewer).
    #[inline]
    pub fn view_to_world(&self, v: Vec3) -> Vec3 {
        self.right * v.x + self.up * v.y - self.forward * v.z
    }

    /// View-space direction of a world vector (the inverse of [`Camera::view_to_world`]).
    #[inline]
    pub fn world_to_view(&self, w: Vec3) -> Vec3 {
        Vec3::new(w.dot(self.right), w.dot(self.up), -w.dot(self.forward))
    }

    /// The ray through image position `p` (pixels; pixel centres at +0.5).
    #[inline]
    pub fn ray(&self, p: Vec2) -> CameraRay {
        let aspect = self.width as f32 / self.height as f32;
        let ndc = Vec2::new(
            2.0 * p.x / self.width as f32 - 1.0,
            1.0 - 2.0 * p.y / self.height as f32,
        );
        match self.projection {
            Projection::Orthographic { height, pixel_aspect } => {
                let half = Vec2::new(0.5 * height * aspect * pixel_aspect, 0.5 * height);
                CameraRay {
                    origin: self.eye + self.right * (ndc.x * half.x) + self.up * (ndc.y * half.y),
                    dir: self.forward,
                }
            }
            Projection::Perspective { fov_y } => {
                let t = (0.5 * fov_y.to_radians()).tan();
                let d = self.forward + self.right * (ndc.x * t * aspect) + self.up * (ndc.y * t);
                CameraRay {
                    origin: self.eye,
                    dir: d.normalize(),
                }
            }
        }
    }

    /// Image position (pixels, the inverse of [`Camera::ray`]) of world point `w`; `None`
    /// behind a perspective eye.
    pub fn to_pixel(&self, w: Vec3) -> Option<Vec2> {
        let aspect = self.width as f32 / self.height as f32;
        let d = w - self.eye;
        let (x, y) = (d.dot(self.right), d.dot(self.up));
        let ndc = match self.projection {
            Projection::Orthographic { height, pixel_aspect } => {
                Vec2::new(x / (0.5 * height * aspect * pixel_aspect), y / (0.5 * height))
            }
            Projection::Perspective { fov_y } => {
                let z = d.dot(self.forward);
                if z <= 0.0 {
                    return None;
                }
                let t = (0.5 * fov_y.to_radians()).tan();
                Vec2::new(x / (z * t * aspect), y / (z * t))
            }
        };
        Some(Vec2::new(
            0.5 * (ndc.x + 1.0) * self.width as f32,
            0.5 * (1.0 - ndc.y) * self.height as f32,
        ))
    }

    /// World size (width, height) of one pixel of an orthographic view; `None` in
    /// perspective.
    pub fn ortho_pixel(&self) -> Option<Vec2> {
        match self.projection {
            Projection::Orthographic { height, pixel_aspect } => {
                let h = height / self.height as f32;
                Some(Vec2::new(h * pixel_aspect, h))
            }
            Projection::Perspective { .. } => None,
        }
    }

    /// Unit direction from surface point `p` to the eye.
    #[inline]
    pub fn to_eye(&self, p: Vec3) -> Vec3 {
        match self.projection {
            Projection::Orthographic { .. } => -self.forward,
            Projection::Perspective { .. } => (self.eye - p).normalize(),
        }
    }

    /// The range (min, max) of signed distances along the view direction from the eye
    /// to the 8 corners of the box `bounds` (world units; negative behind the eye): the
    /// depth a renderer's clip range must hold. The GPU and the Mitsuba export add their
    /// own margins.
    pub fn depth_extent(&self, bounds: (Vec3, Vec3)) -> (f32, f32) {
        let (lo, hi) = bounds;
        let (mut near, mut far) = (f32::INFINITY, f32::NEG_INFINITY);
        for k in 0..8 {
            let c = Vec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            );
            let d = (c - self.eye).dot(self.forward);
            near = near.min(d);
            far = far.max(d);
        }
        (near, far)
    }
}

/// Unit direction from the target toward a camera at compass `azimuth` (degrees
/// clockwise from north, 180 = from the south) and `elevation` above the horizon.
pub fn view_direction(azimuth: f32, elevation: f32) -> Vec3 {
    let (sa, ca) = azimuth.to_radians().sin_cos();
    let (se, ce) = elevation.to_radians().sin_cos();
    // east +X, north -Z
    Vec3::new(sa * ce, se, -ca * ce).normalize()
}

/// How to frame a box automatically.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Framing {
    /// Compass direction of the camera from the target, degrees clockwise from north.
    pub azimuth: f32,
    /// Camera elevation above the horizon, degrees.
    pub elevation: f32,
    /// `Some(fov_y)` degrees for a perspective camera, `None` for orthographic.
    pub perspective: Option<f32>,
    /// Fraction of the view left around the box.
    pub margin: f32,
}

/// Frames the box `bounds = (lo, hi)` as `framing` says, for a `width x height` image.
/// Looking straight down puts the far side (north, from azimuth 180) at the top.
pub fn auto_frame(bounds: (Vec3, Vec3), framing: &Framing, width: u32, height: u32) -> Camera {
    let Framing {
        azimuth,
        elevation,
        perspective,
        margin,
    } = *framing;
    let ortho = perspective.is_none();
    let fov_y = perspective.unwrap_or(35.0);
    let (lo, hi) = bounds;
    let centre = (lo + hi) * 0.5;
    let radius = ((hi - lo) * 0.5).length().max(1e-6);
    let dir = view_direction(azimuth, elevation);
    let up_hint = if elevation.abs() > 89.0 {
        // straight down: the side away from the camera's azimuth is up
        -Vec3::new(azimuth.to_radians().sin(), 0.0, -azimuth.to_radians().cos())
    } else {
        Vec3::Y
    };
    let aspect = width as f32 / height as f32;
    let corners: Vec<Vec3> = (0..8)
        .map(|k| {
            Vec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            )
        })
        .collect();
    if ortho {
        let probe = Camera::look_at(
            centre + dir * (3.0 * radius),
            centre,
            up_hint,
            Projection::Orthographic {
                height: 1.0,
                pixel_aspect: 1.0,
            },
            width,
            height,
        );
        let (mut hx, mut hy) = (0.0f32, 0.0f32);
        for c in &corners {
            let d = *c - centre;
            hx = hx.max(d.dot(probe.right).abs());
            hy = hy.max(d.dot(probe.up).abs());
        }
        let view_h = (2.0 * hy).max(2.0 * hx / aspect).max(1e-6) * (1.0 + 2.0 * margin);
        Camera {
            projection: Projection::Orthographic {
                height: view_h,
                pixel_aspect: 1.0,
            },
            ..probe
        }
    } else {
        // Smallest distance at which every corner of the box lies inside the frustum.
        let probe = Camera::look_at(
            centre + dir * radius,
            centre,
            up_hint,
            Projection::Perspective { fov_y },
            width,
            height,
        );
        let shrink = 1.0 / (1.0 + 2.0 * margin);
        let tan_v = (0.5 * fov_y.to_radians()).tan() * shrink;
        let tan_h = (0.5 * fov_y.to_radians()).tan() * aspect * shrink;
        let mut dist = 1e-6f32;
        for c in &corners {
            let q = *c - centre;
            let depth = q.dot(probe.forward);
            dist = dist
                .max(q.dot(probe.right).abs() / tan_h - depth)
                .max(q.dot(probe.up).abs() / tan_v - depth);
        }
        let dist = dist.max(radius * 0.01);
        Camera::look_at(
            centre + dir * dist,
            centre,
            up_hint,
            Projection::Perspective { fov_y },
            width,
            height,
        )
    }
}

/// Image aspect (width / height) of the box `bounds` seen from (`azimuth`, `elevation`)
/// through an orthographic camera: the size a framed view wants.
pub fn framed_aspect(bounds: (Vec3, Vec3), azimuth: f32, elevation: f32) -> f32 {
    let framing = Framing {
        azimuth,
        elevation,
        perspective: None,
        margin: 0.0,
    };
    let cam = auto_frame(bounds, &framing, 1000, 1000);
    let (lo, hi) = bounds;
    let centre = (lo + hi) * 0.5;
    let (mut hx, mut hy) = (0.0f32, 0.0f32);
    for k in 0..8 {
        let c = Vec3::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        );
        hx = hx.max((c - centre).dot(cam.right).abs());
        hy = hy.max((c - centre).dot(cam.up).abs());
    }
    if hy <= 0.0 {
        1.0
    } else {
        hx / hy
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn top_down_view_has_north_up_and_east_right() {
        let b = (Vec3::new(-10.0, 0.0, -5.0), Vec3::new(10.0, 1.0, 5.0));
        let framing = Framing {
            azimuth: 180.0,
            elevation: 90.0,
            perspective: None,
            margin: 0.0,
        };
        let cam = auto_frame(b, &framing, 200, 100);
        assert!((cam.forward - Vec3::NEG_Y).length() < 1e-5);
        assert!((cam.up - Vec3::NEG_Z).length() < 1e-5, "north up, got {}", cam.up);
        assert!((cam.right - Vec3::X).length() < 1e-5);
        // the 20 x 10 box fills a 2:1 image exactly
        match cam.projection {
            Projection::Orthographic { height, .. } => assert!((height - 10.0).abs() < 1e-4),
            _ => unreachable!(),
        }
        assert!((framed_aspect(b, 180.0, 90.0) - 2.0).abs() < 1e-4);
        // view-space "above" light comes from the north, "right" from the east
        assert!((cam.view_to_world(Vec3::Y) - Vec3::NEG_Z).length() < 1e-5);
        assert!((cam.view_to_world(Vec3::Z) - Vec3::Y).length() < 1e-5);
    }

    #[test]
    fn pixel_centres_map_inside_the_view() {
        let cam = Camera::look_at(
            Vec3::new(0.0, 10.0, 0.0),
            Vec3::ZERO,
            Vec3::NEG_Z,
            Projection::Orthographic {
                height: 2.0,
                pixel_aspect: 1.0,
            },
            2,
            2,
        );
        let r = cam.ray(Vec2::new(0.5, 0.5));
        assert!((r.origin - Vec3::new(-0.5, 10.0, -0.5)).length() < 1e-5, "{}", r.origin);
        let p = Camera::look_at(
            Vec3::new(0.0, 0.0, 5.0),
            Vec3::ZERO,
            Vec3::Y,
            Projection::Perspective { fov_y: 90.0 },
            100,
            100,
        );
        let r = p.ray(Vec2::new(50.0, 0.0));
        assert!((r.dir - Vec3::new(0.0, 1.0, -1.0).normalize()).length() < 1e-5);
    }
}
