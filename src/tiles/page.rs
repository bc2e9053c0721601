//! A pyramid's metadata: `tiles.json` (TileJSON 3.0.0), `index.html` (a Leaflet map of
//! the tiles with the legend; Leaflet 1.9.4 is vendored beside it, BSD-2-Clause, so the
//! page works offline and from `file://`), and `legend.png`.

use std::path::Path;

use serde_json::json;

use super::pyramid::Scheme;
use super::TileSet;
use crate::error::{Error, Result};

/// Leaflet's script, vendored (1.9.4, BSD-2-Clause: `src/tiles/leaflet/LICENSE`).
const LEAFLET_JS: &str = include_str!("leaflet/leaflet.js");
/// Leaflet's style sheet.
const LEAFLET_CSS: &str = include_str!("leaflet/leaflet.css");
/// Leaflet's licence, copied beside it.
const LEAFLET_LICENSE: &str = include_str!("leaflet/LICENSE");

impl TileSet {
    /// The pyramid's TileJSON 3.0.0 document (tile URLs relative to its folder), with
    /// drape's own facts under `"drape"`.
    pub fn tilejson(&self) -> serde_json::Value {
        let (z0, z1) = self.zooms;
        let mut doc = json!({
            "tilejson": "3.0.0",
            "name": self.name,
            "description": "Data-driven spots (DDS bump-mapping) rendered by drape: each layer's data raises bumps or dimples of its own size on the terrain",
            "version": "1.0.0",
            "attribution": "rendered by drape",
            "scheme": "xyz",
            "tiles": ["{z}/{x}/{y}.png"],
            "minzoom": z0,
            "maxzoom": z1,
        });
        let drape = match self.scheme {
            Scheme::Mercator => {
                let b = self.bounds_lonlat.unwrap_or([0.0; 4]);
                // TileJSON's longitudes lie in -180..180: across the antimeridian the
                // east bound is the smaller (west > east), as the spec allows
                let wrap = |lon: f64| if lon > 180.0 { lon - 360.0 } else { lon };
                doc["bounds"] = json!([b[0], b[1], wrap(b[2]), b[3]]);
                doc["center"] = json!([wrap(0.5 * (b[0] + b[2])), 0.5 * (b[1] + b[3]), z0]);
                json!({ "crs": "EPSG:3857" })
            }
            Scheme::Grid { native } => json!({
                "crs": "the DEM's own grid (it has no georeference): at native_zoom a pixel is one cell, row 0 north",
                "cells": [self.dem.cells.0, self.dem.cells.1],
                "native_zoom": native,
            }),
        };
        doc["drape"] = drape;
        doc["drape"]["tile_size"] = json!(self.tile_size);
        doc["drape"]["supersample"] = json!(self.supersample);
        doc["drape"]["samples_by_zoom"] = (self.zooms.0..=self.zooms.1)
            .map(|z| (z.to_string(), json!(self.zoom_plan(z).samples)))
            .collect::<serde_json::Map<_, _>>()
            .into();
        doc["drape"]["legend"] = json!(self.legend.as_ref().map(|_| "legend.png"));
        doc["drape"]["layers"] = self
            .layers
            .iter()
            .map(|l| {
                json!({
                    "name": l.key.name,
                    "sigma_m": l.key.spots.sigma,
                    "data_low": l.key.stats.lo,
                    "data_high": l.key.stats.hi,
                })
            })
            .collect();
        doc
    }

    /// The HTML page that shows the pyramid: a full-window Leaflet map, the legend in
    /// a corner, a scale bar for Web Mercator.
    pub fn html(&self) -> String {
        let (z0, z1) = self.zooms;
        let legend = self.legend.as_ref().map(|p| (p.width, p.height));
        let config = match self.scheme {
            Scheme::Mercator => {
                let b = self.bounds_lonlat.unwrap_or([0.0; 4]);
                json!({
                    "mercator": true,
                    "bounds": [[b[1], b[0]], [b[3], b[2]]],
                })
            }
            Scheme::Grid { native } => {
                // L.CRS.Simple: one map unit is one pixel at zoom 0, y up
                let p = 2f64.powi(native as i32);
                let (w, h) = (self.dem.cells.0 as f64 / p, self.dem.cells.1 as f64 / p);
                json!({
                    "mercator": false,
                    "bounds": [[-h, 0.0], [0.0, w]],
                })
            }
        };
        let mut config = config;
        config["tileSize"] = json!(self.tile_size);
        config["minZoom"] = json!(z0);
        config["maxZoom"] = json!(z1);
        config["legend"] = json!(legend.map(|(w, h)| json!({"src": "legend.png", "width": w, "height": h})));
        let title = html_escape(&self.name);
        format!(
            r#"<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title} - drape tiles</title>
<link rel="icon" href="data:,">
<link rel="stylesheet" href="leaflet.css">
<style>
  html, body, #map {{ height: 100%; margin: 0; }}
  #map {{ background: #d9dee3; }}
  .drape-legend img {{ display: block; max-width: 45vw; max-height: 70vh; height: auto; }}
  .drape-legend {{ background: rgba(255, 255, 255, 0.9); padding: 4px; border-radius: 4px; }}
</style>
</head>
<body>
<div id="map"></div>
<script src="leaflet.js"></script>
<script src="spots.js"></script>
<script>
const drape = {config};
const map = L.map("map", drape.mercator ? {{}} : {{ crs: L.CRS.Simple }});
const bounds = L.latLngBounds(drape.bounds);
const tiles = L.tileLayer("{{z}}/{{x}}/{{y}}.png", {{
  tileSize: drape.tileSize,
  minZoom: drape.minZoom,
  maxZoom: drape.maxZoom + 2,
  minNativeZoom: drape.minZoom,
  maxNativeZoom: drape.maxZoom,
  noWrap: true,
  bounds: bounds,
  attribution: "rendered by drape (data-driven spots)",
}});
tiles.on("load", () => {{ window.drapeTilesLoaded = true; }});
tiles.addTo(map);
map.fitBounds(bounds);
if (drape.mercator) L.control.scale().addTo(map);
// each spot's layer, value and units on hover (or a tap): invisible circles of two sigmas
if (drape.mercator && window.drapeSpots && window.drapeSpots.length) {{
  const canvas = L.canvas({{ padding: 0.5 }});
  const spots = L.layerGroup();
  for (const [lat, lon, sigma, label] of window.drapeSpots) {{
    L.circle([lat, lon], {{ radius: 2 * sigma, renderer: canvas, stroke: false, fillOpacity: 0 }})
      .bindTooltip(label, {{ direction: "top", sticky: true }})
      .addTo(spots);
  }}
  spots.addTo(map);
  window.drapeSpotCount = window.drapeSpots.length;
}}
if (drape.legend) {{
  const Legend = L.Control.extend({{
    onAdd() {{
      const div = L.DomUtil.create("div", "drape-legend");
      const img = L.DomUtil.create("img", "", div);
      img.src = drape.legend.src;
      img.alt = "legend";
      img.width = drape.legend.width;
      return div;
    }},
  }});
  new Legend({{ position: "bottomright" }}).addTo(map);
}}
</script>
</body>
</html>
"#
        )
    }

    /// Writes `tiles.json`, `index.html`, Leaflet and `legend.png` into `dir`, each
    /// under a temporary name first.
    pub fn write_metadata(&self, dir: &Path) -> Result<()> {
        let text = |name: &str, body: &str| -> Result<()> {
            let path = dir.join(name);
            crate::output::write_atomic(&path, |tmp| {
                std::fs::write(tmp, body.as_bytes()).map_err(|e| Error::io(&path, e))
            })
        };
        let json = serde_json::to_string_pretty(&self.tilejson()).map_err(|e| Error::Internal(e.to_string()))?;
        text("tiles.json", &json)?;
        text("index.html", &self.html())?;
        text("leaflet.js", LEAFLET_JS)?;
        text("leaflet.css", LEAFLET_CSS)?;
        text("LEAFLET-LICENSE.txt", LEAFLET_LICENSE)?;
        if let Some(p) = &self.legend {
            crate::output::write_rgba8(&dir.join("legend.png"), &p.rgba, p.width, p.height, None)?;
        }
        let spots = serde_json::to_string(&self.spot_list).map_err(|e| Error::Internal(e.to_string()))?;
        text("spots.geojson", &spots)?;
        if let Some(p) = &self.spots_path {
            crate::output::write_atomic(p, |tmp| {
                std::fs::write(tmp, spots.as_bytes()).map_err(|e| Error::io(p, e))
            })?;
        }
        // the page's copy, as a script: a page opened from file:// cannot fetch JSON
        let shown = self.page_spots();
        text("spots.js", &format!("window.drapeSpots = {shown};\n"))?;
        Ok(())
    }
}

/// Most spots the page's hover layer holds (the whole list is in `spots.geojson`).
pub const PAGE_SPOTS: usize = 50_000;

impl TileSet {
    /// The spots the page's hover shows, `[lat, lon, sigma m, "label"]` each (at most
    /// [`PAGE_SPOTS`], the largest layers' first), as JSON.
    fn page_spots(&self) -> String {
        let empty = Vec::new();
        let features = self.spot_list["features"].as_array().unwrap_or(&empty);
        let rows: Vec<serde_json::Value> = features
            .iter()
            .filter_map(|f| {
                let p = &f["properties"];
                let (lat, lon) = (p["lat"].as_f64()?, p["lon"].as_f64()?);
                let units = p["units"].as_str().unwrap_or("");
                let value = &p["value"];
                let label = if units.is_empty() {
                    format!("{}: {value}", p["layer"].as_str().unwrap_or(""))
                } else {
                    format!("{}: {value} {units}", p["layer"].as_str().unwrap_or(""))
                };
                Some(json!([lat, lon, p["sigma"], label]))
            })
            .take(PAGE_SPOTS)
            .collect();
        serde_json::to_string(&rows).unwrap_or_else(|_| "[]".into())
    }
}

/// `s` with HTML's special characters escaped.
fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
