//! `--spots FILE.geojson`: one GeoJSON Point feature per spot the image shows, saying
//! which value it shows (docs/design.md §4.3).
//!
//! Each feature's properties: `layer` (name), `value` (the value the spot shows, data
//! units; a class code for classes), `units`, `sigma` (ground units: metres on terrain),
//! `height` (the bump's signed relative height after the value map and gain: +1 a full
//! bump, -1 a full dimple), and `lon`, `lat` (WGS 84 degrees, where the DEM's CRS is
//! known). Coordinates are in the DEM's CRS, named by a `crs` member as GDAL writes
//! GeoJSON in a projected CRS; on a DEM with no georeference, and on a mesh, they are
//! surface coordinates (world units from the surface's corner, y down the image) with no
//! `crs` member.

use std::io::Write;
use std::path::Path;

use glam::DVec2;
use serde_json::{json, Value};

use crate::error::{Error, Result};
use crate::pipeline::LayerKey;
use crate::raster::crs::{Crs, CrsTransform};
use crate::settings::Settings;
use crate::surface::Surface;

/// Where the spots lie on the map: from world coordinates (the spot frame, metres, y
/// south) to the DEM's CRS and to WGS 84.
pub struct MapPlace {
    /// CRS units (native: feet for a foot CRS) per world unit, x and y; `None` for a
    /// surface with no georeference (coordinates are then world units from its corner).
    per_world: Option<(f64, f64)>,
    /// The surface's corner in the world frame (for surface coordinates).
    anchor: DVec2,
    /// The DEM's CRS, where known.
    crs: Option<Crs>,
    /// From that CRS to WGS 84 longitude/latitude (`None`: it is WGS 84 already, or
    /// unknown).
    to_lonlat: Option<CrsTransform>,
    /// True when the CRS coordinates are longitude/latitude themselves.
    geographic: bool,
}

impl MapPlace {
    /// The map place of `surface` under `settings` (its DEM's CRS: the scene's, the
    /// file's, or WGS 84 for a geographic DEM that names none).
    pub fn of(settings: &Settings, surface: &Surface) -> Result<MapPlace> {
        let anchor = surface.spot_frame.anchor;
        let crate::surface::Source::HeightField(hf) = &surface.source else {
            return Ok(MapPlace::unreferenced(anchor));
        };
        let Some(g) = hf.georef else {
            return Ok(MapPlace::unreferenced(anchor));
        };
        let native = crate::pipeline::to_native(hf.geokeys.as_ref());
        let per_world = (native * g.dx / f64::from(hf.dx), native * g.dy / f64::from(hf.dy));
        let crs = crate::pipeline::dem_crs(settings, hf)?;
        let wgs84 = Crs::from_epsg(4326).map_err(Error::Internal)?;
        let (to_lonlat, geographic) = match &crs {
            Some(c) if c.same_as(&wgs84) => (None, true),
            Some(c) => (Some(CrsTransform::new(c, &wgs84)), c.is_geographic()),
            None => (None, g.geographic),
        };
        Ok(MapPlace {
            per_world: Some(per_world),
            anchor,
            crs,
            to_lonlat,
            geographic,
        })
    }

    fn unreferenced(anchor: DVec2) -> MapPlace {
        MapPlace {
            per_world: None,
            anchor,
            crs: None,
            to_lonlat: None,
            geographic: false,
        }
    }

    /// Coordinates of world point `w`: the DEM's CRS (native units), or surface
    /// coordinates without a georeference.
    pub fn coordinates(&self, w: DVec2) -> (f64, f64) {
        match self.per_world {
            Some((px, py)) => (w.x * px, -w.y * py),
            None => (w.x - self.anchor.x, w.y - self.anchor.y),
        }
    }

    /// WGS 84 longitude and latitude (degrees) of CRS coordinates `(x, y)`, where known.
    pub fn lonlat(&self, (x, y): (f64, f64)) -> Option<(f64, f64)> {
        self.per_world?;
        match &self.to_lonlat {
            Some(t) => t.apply(x, y),
            None if self.geographic => Some((x, y)),
            None => None,
        }
    }

    /// The GeoJSON `crs` member naming the CRS (GDAL's form), where it has a name.
    fn crs_member(&self) -> Option<Value> {
        self.per_world?;
        let name = match (&self.crs, self.geographic) {
            (Some(c), _) if c.epsg == Some(4326) => "urn:ogc:def:crs:OGC:1.3:CRS84".to_string(),
            (Some(c), _) => format!("urn:ogc:def:crs:EPSG::{}", c.epsg?),
            (None, true) => "urn:ogc:def:crs:OGC:1.3:CRS84".to_string(),
            (None, false) => return None,
        };
        Some(json!({ "type": "name", "properties": { "name": name } }))
    }
}

/// One spot the image shows.
#[derive(Clone, Debug, PartialEq)]
pub struct ListedSpot {
    /// Its layer's name.
    pub layer: String,
    /// Its centre, world units (the spot frame).
    pub world: DVec2,
    /// The value it shows, data units.
    pub value: f64,
    /// Its bump's signed relative height: gain times the modulation (±1 a full bump).
    pub height: f64,
}

/// Every spot of `keys` centred inside the world rectangle `lo..hi` with a value: what
/// the image of that rectangle shows.
pub fn spots_in(keys: &[LayerKey], lo: DVec2, hi: DVec2) -> Vec<ListedSpot> {
    let mut out = Vec::new();
    for k in keys {
        let sv = &k.spot_values;
        out.extend(sv.shown(lo, hi).map(|m| ListedSpot {
            layer: k.name.clone(),
            world: sv.centres[m],
            value: f64::from(sv.values[m]),
            height: f64::from(k.gain * sv.modulation[m]),
        }));
    }
    out
}

/// The spots a render of `surface` shows: those centred on it.
pub fn spots_on(keys: &[LayerKey], surface: &Surface) -> Vec<ListedSpot> {
    let lo = surface.spot_frame.anchor;
    spots_in(keys, lo, lo + surface.uv_extent.as_dvec2())
}

/// A value rounded to `digits` significant digits (GeoJSON is read by people too).
fn round_sig(v: f64, digits: i32) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let p = digits - 1 - v.abs().log10().floor() as i32;
    let s = 10f64.powi(p.clamp(-300, 300));
    (v * s).round() / s
}

/// The GeoJSON FeatureCollection of `spots` (of `keys`' layers) placed by `place`.
pub fn feature_collection(spots: &[ListedSpot], keys: &[LayerKey], place: &MapPlace) -> Value {
    let features: Vec<Value> = spots
        .iter()
        .map(|s| {
            let key = keys.iter().find(|k| k.name == s.layer);
            let (x, y) = place.coordinates(s.world);
            let (lon, lat) = match place.lonlat((x, y)) {
                Some((lon, lat)) => (json!(round_sig(lon, 10)), json!(round_sig(lat, 10))),
                None => (Value::Null, Value::Null),
            };
            json!({
                "type": "Feature",
                "geometry": { "type": "Point", "coordinates": [round_sig(x, 12), round_sig(y, 12)] },
                "properties": {
                    "layer": s.layer,
                    "value": round_sig(s.value, 6),
                    "units": key.map_or("", |k| k.units.as_str()),
                    "sigma": key.map_or(f64::NAN, |k| round_sig(k.spots.sigma, 6)),
                    "height": round_sig(s.height, 4),
                    "lon": lon,
                    "lat": lat,
                }
            })
        })
        .collect();
    let mut fc = json!({ "type": "FeatureCollection", "name": "drape spots", "features": features });
    if let Some(crs) = place.crs_member() {
        fc["crs"] = crs;
    }
    fc
}

/// Writes `spots` as GeoJSON to `path` (atomically; staged with the image when the
/// caller stages its outputs).
pub fn write_geojson(path: &Path, spots: &[ListedSpot], keys: &[LayerKey], place: &MapPlace) -> Result<()> {
    let fc = feature_collection(spots, keys, place);
    crate::output::write_atomic(path, |tmp| {
        let mut f = std::io::BufWriter::new(std::fs::File::create(tmp).map_err(|e| Error::io(path, e))?);
        serde_json::to_writer(&mut f, &fc).map_err(|e| Error::input(path, format!("writing GeoJSON: {e}")))?;
        f.write_all(b"\n").map_err(|e| Error::io(path, e))?;
        f.flush().map_err(|e| Error::io(path, e))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounding_keeps_significant_digits() {
        assert_eq!(round_sig(123.456789, 4), 123.5);
        assert_eq!(round_sig(-0.000123456, 3), -0.000123);
        assert_eq!(round_sig(0.0, 3), 0.0);
    }

    #[test]
    fn an_unreferenced_surface_lists_surface_coordinates() {
        let p = MapPlace::unreferenced(DVec2::new(10.0, 20.0));
        assert_eq!(p.coordinates(DVec2::new(15.0, 26.0)), (5.0, 6.0));
        assert_eq!(p.lonlat((5.0, 6.0)), None);
        assert!(p.crs_member().is_none());
    }
}
