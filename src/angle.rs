//! The angle between two directions, the one measure of normal and tangent error that
//! the renderers, the suite and the tests share.

use glam::Vec3;

/// Angle between `a` and `b`, degrees (any lengths; 0 when either is zero), computed in
/// f64 as `atan2(|a x b|, a . b)` so that tiny angles are not lost.
#[inline]
pub fn angle_deg(a: Vec3, b: Vec3) -> f64 {
    let (a, b) = (a.as_dvec3(), b.as_dvec3());
    a.cross(b).length().atan2(a.dot(b)).to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn right_angles_parallels_and_tiny_angles() {
        assert_eq!(angle_deg(Vec3::X, Vec3::Y), 90.0);
        assert_eq!(angle_deg(Vec3::X * 3.0, Vec3::X), 0.0);
        assert_eq!(angle_deg(Vec3::ZERO, Vec3::X), 0.0);
        // 1e-4 deg survives where acos of a dot product in f32 gives 0
        let t = 1e-4f32.to_radians();
        let d = angle_deg(Vec3::Z, Vec3::new(t.sin(), 0.0, t.cos()));
        assert!((d - 1e-4).abs() < 1e-7, "{d}");
    }
}
