//! Map tiles of plan-view renders (`drape tiles`): a pyramid of PNG tiles, seamless by
//! construction, that any web map shows, plus its TileJSON and an HTML page.
//!
//! The pipeline is the seed's, cut per tile: [`TileSet::open`] loads the scene once and
//! fixes everything that must not change from tile to tile (the layers' spots and
//! data-to-bump mappings, the colour's, the lights), from the whole DEM at a coarse
//! level; [`TileSet::render`] then reads only the cells of the DEM level its zoom needs
//! under the tile (plus a halo of two cells for the gradients), places only the spots
//! whose Gaussians reach it, and shades every sample on its own with the plan kernel's
//! lane loop, at the samples and layer filtering each zoom's quality plan picks
//! ([`render`]). Nothing a sample computes depends on which tile it is in, so a block of
//! tiles rendered one by one is bit for bit the block rendered as one image.
//!
//! [`pyramid`] is the tile arithmetic; `dem` how the DEM's cells and CRS are reached;
//! [`page`] writes `tiles.json`, `index.html` (with Leaflet, vendored) and `legend.png`.

mod dem;
pub mod lock;
pub mod page;
pub mod pyramid;
pub mod render;
mod tileset;
mod zoom_plan;

pub use pyramid::{Scheme, TileId, TileRange};
pub use render::{LATTICE_TOLERANCE_CELLS, LATTICE_TOLERANCE_PX};
pub use tileset::{complete_png, SchemeKind, TileOptions, TileOutcome, TileSet, MAX_LISTED_SPOTS};
pub use zoom_plan::ZoomPlan;
