//! drape: DDS bump-mapping (data-driven spots) — several spatial variables shown at once
//! as fields of Gaussian bumps of different sizes on terrain and meshes.
//!
//! The pipeline, module by module:
//! load ([`raster`]) -> surface with frames ([`surface`]) -> layers ([`data`], [`spots`])
//! -> perturbation ([`perturb`]) -> shade ([`shade`], [`cpu`], [`gpu`]) -> image ([`output`]);
//! analyse ([`shape`]: shape index and curvedness of the shading normals).
//! [`scene`] reads the TOML scene file and [`pipeline`] wires the stages together.

pub mod camera;
pub mod chart;
pub mod cli;
pub mod colormap;
pub mod cpu;
pub mod data;
pub mod error;
pub mod export;
pub mod gpu;
pub mod grid;
pub mod output;
pub mod perturb;
pub mod pipeline;
pub mod raster;
pub mod scene;
pub mod shade;
pub mod shape;
pub mod spots;
pub mod surface;
pub mod tangent;
pub mod viewer;

pub use error::{Error, Result};
