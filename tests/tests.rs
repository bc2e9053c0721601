//! drape's integration tests, one binary with a module per area (shared helpers in
//! `util`). Tests that need a tool that is missing (a GPU adapter, Xvfb, scikit-image,
//! Mitsuba, Node and Chromium) print SKIPPED; `DRAPE_REQUIRE_<TOOL>=1` (CI sets them all)
//! turns that into a failure.

mod util;

mod cli;
mod decode;
mod dem_formats;
mod export_gltf;
mod fields;
mod geotiff_out;
mod gpu;
mod legend;
mod levels;
mod material_data;
mod meshes;
mod mitsuba_check;
mod mutations;
mod perturbation;
mod python;
mod quality;
mod render;
mod reproject;
mod settings;
mod shape;
mod spot_list;
mod structure;
mod suite;
mod terrain;
mod tiles;
mod viewer;
