//! drape: DDS bump-mapping (data-driven spots; A. Bokinsky, dissertation, UNC Chapel Hill,
//! 2003, chapter 2) — several spatial variables shown at once as fields of Gaussian bumps
//! of different sizes on terrain and meshes. Conventions and lessons: `docs/design.md`.
//!
//! The pipeline, module by module:
//! load ([`raster`], [`surface::mesh_io`]) -> surface with frames ([`surface`]) -> layers
//! ([`spots`], [`data`]) -> perturbation ([`perturb`]) -> shade ([`shade`]; rendered by
//! [`cpu`] or [`gpu`] through [`render`]) -> image ([`image`], [`output`]); analyse
//! ([`shape`]) and export ([`export`]). [`scene`] reads the TOML scene file and
//! [`pipeline`] runs the stages.

pub mod angle;
pub mod bench;
pub mod budget;
pub mod camera;
pub mod canvas;
#[cfg(feature = "charts")]
pub mod chart;
pub mod cli;
pub mod colormap;
pub mod cpu;
pub mod data;
pub mod dem_grid;
pub mod display;
pub mod error;
pub mod export;
pub mod gpu;
pub mod grid;
pub mod image;
pub mod legend;
pub mod model;
pub mod numbers;
pub mod output;
pub mod perturb;
pub mod pipeline;
pub mod plan_geotiff;
pub mod png_bands;
pub mod raster;
pub mod render;
pub mod scene;
pub mod settings;
pub mod shade;
pub mod shape;
pub mod simd;
pub mod spot_list;
pub mod spot_values;
pub mod spots;
pub mod suite;
pub mod surface;
pub mod terrain;
#[cfg(test)]
mod test_rng;
pub mod tiles;
#[cfg(feature = "viewer")]
pub mod viewer;

pub use error::{Error, Result};
