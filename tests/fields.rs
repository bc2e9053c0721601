//! Data fields: DEM-derived variables on surfaces with known answers, and rasters
//! resampled onto the surface by georeference.

use drape::data::Field;
use drape::grid::Grid;
use drape::raster::GeoRef;
use drape::surface::{HeightField, Surface};
use glam::Vec2;

fn tilted(w: usize, h: usize, f: impl Fn(f32, f32) -> f32, georef: Option<GeoRef>) -> Surface {
    let (dx, dy) = (10.0f32, 10.0f32);
    let mut e = Vec::new();
    for j in 0..h {
        for i in 0..w {
            e.push(f(i as f32 * dx, j as f32 * dy));
        }
    }
    let hf = HeightField::new(w, h, e, dx, dy, 3.0, georef);
    Surface::from_heightfield(hf, 1024)
}

#[test]
fn slope_and_aspect_of_planes() {
    // rises 1 m per metre to the east: slope 45 degrees, faces west (aspect 270)
    let s = tilted(20, 20, |x, _| x, None);
    let uv = Vec2::new(0.5, 0.5);
    assert!(
        (Field::Slope.sample(&s, uv) - 45.0).abs() < 1e-3,
        "exaggeration must not change slope"
    );
    assert!((Field::Aspect.sample(&s, uv) - 270.0).abs() < 1e-3);
    assert!((Field::Eastness.sample(&s, uv) + 1.0).abs() < 1e-5);
    assert!(Field::Northness.sample(&s, uv).abs() < 1e-5);
    // rising to the south (+row) faces north: aspect 0, northness +1
    let s = tilted(20, 20, |_, y| 0.5 * y, None);
    assert!(Field::Aspect.sample(&s, uv).abs() < 1e-3 || (Field::Aspect.sample(&s, uv) - 360.0).abs() < 1e-3);
    assert!((Field::Northness.sample(&s, uv) - 1.0).abs() < 1e-5);
    assert!((Field::Slope.sample(&s, uv) - 0.5f32.atan().to_degrees()).abs() < 1e-3);
    // flat ground: slope 0, no aspect (NaN), northness and eastness 0
    let s = tilted(8, 8, |_, _| 3.0, None);
    assert_eq!(Field::Slope.sample(&s, uv), 0.0);
    assert!(Field::Aspect.sample(&s, uv).is_nan());
    assert_eq!(Field::Northness.sample(&s, uv), 0.0);
    // elevation is the true height, not exaggerated
    assert!((Field::Elevation.sample(&s, uv) - 3.0).abs() < 1e-6);
}

#[test]
fn rasters_resample_by_georeference() {
    let g = GeoRef {
        west: 1000.0,
        north: 5000.0,
        dx: 10.0,
        dy: 10.0,
        geographic: false,
        ground_scale: 1.0,
    };
    let s = tilted(30, 20, |x, y| 0.1 * x + 0.05 * y, Some(g));
    // the DEM itself as a data raster gives the elevation field
    let Surface {
        source: drape::surface::Source::HeightField(hf),
        ..
    } = &s
    else {
        unreachable!()
    };
    let same = Field::raster_by_georef(
        Grid {
            width: 30,
            height: 20,
            data: hf.elevation.clone(),
        },
        Some(g),
        &s,
    );
    for k in 0..50 {
        let uv = Vec2::new((k as f32 * 0.618).fract(), (k as f32 * 0.377).fract());
        let (a, b) = (same.sample(&s, uv), Field::Elevation.sample(&s, uv));
        assert!((a - b).abs() < 1e-3, "{uv}: {a} vs {b}");
    }
    // a raster over the west half only, at twice the cell size: NaN east of it
    let west = GeoRef {
        west: 1000.0,
        north: 5000.0,
        dx: 20.0,
        dy: 20.0,
        geographic: false,
        ground_scale: 1.0,
    };
    let half = Field::raster_by_georef(Grid::from_fn(8, 10, |i, _| i as f32), Some(west), &s);
    assert!(half.sample(&s, Vec2::new(0.9, 0.5)).is_nan());
    // at u = 0.25 (x = 1075 m) the coarse raster's column centres are at 1010, 1030, ...
    let v = half.sample(&s, Vec2::new(0.25, 0.5));
    assert!((v - (1075.0 - 1010.0) / 20.0).abs() < 1e-3, "{v}");
    // without a georeference: by UV
    let by_uv = Field::raster_by_georef(Grid::from_fn(2, 1, |i, _| i as f32 * 10.0), None, &s);
    assert_eq!(by_uv.sample(&s, Vec2::new(0.75, 0.5)), 10.0);
}

#[test]
fn synthetic_fields() {
    let s = tilted(11, 11, |_, _| 0.0, None);
    let g = Field::Gradient { angle: 0.0 };
    assert!((g.sample(&s, Vec2::new(0.0, 0.3)) + 1.0).abs() < 1e-6);
    assert!((g.sample(&s, Vec2::new(1.0, 0.3)) - 1.0).abs() < 1e-6);
    let st = Field::Step {
        angle: 90.0,
        at: 0.0,
        low: -2.0,
        high: 5.0,
    };
    assert_eq!(st.sample(&s, Vec2::new(0.5, 0.1)), 5.0, "north half is past the step");
    assert_eq!(st.sample(&s, Vec2::new(0.5, 0.9)), -2.0);
    let r = Field::Radial {
        center: Vec2::splat(0.5),
    };
    assert_eq!(r.sample(&s, Vec2::splat(0.5)), 0.0);
    assert!((r.sample(&s, Vec2::ZERO) - 1.0).abs() < 1e-6);
}
