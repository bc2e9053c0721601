//! [`ZoomPlan`]: how one zoom of a tile pyramid is shaded (samples a pixel, each
//! layer's filtering), decided once per zoom by [`crate::tiles::TileSet::zoom_plan`].

use crate::pipeline::quality::QualityPlan;

/// How one zoom's tiles are shaded, decided once for the zoom from the quality rules
/// `drape render` plans by ([`crate::pipeline::quality::plan`]), with the zoom's pixel
/// where it is largest on the DEM.
#[derive(Clone, Debug)]
pub struct ZoomPlan {
    /// Samples per pixel along each axis.
    pub samples: u32,
    /// Per layer (the scene's order), the spacing in pixels (a power of two) of the
    /// lattice its perturbation and modulation are evaluated at and filtered between;
    /// `None`: evaluated at every sample.
    pub node_step: Vec<Option<f64>>,
    /// The plan (`None` at `--quality fixed`, which samples every spot exactly at
    /// `--supersample` or 2 x 2).
    pub quality: Option<QualityPlan>,
}

impl ZoomPlan {
    /// The footprint of one sample on the ground that the spots are prefiltered to
    /// (ground metres, [`crate::spots::SpotParams::prefiltered`]); 0 at `--quality fixed`.
    pub fn footprint(&self) -> f64 {
        self.quality.as_ref().map_or(0.0, |q| q.footprint)
    }
}

impl ZoomPlan {
    /// One line for `-v`.
    pub fn describe(&self, names: &[String]) -> String {
        let nodes: Vec<String> = names
            .iter()
            .zip(&self.node_step)
            .map(|(n, s)| match s {
                Some(t) => format!("{n:?} filtered from nodes {} px apart", crate::numbers::shortest(*t)),
                None => format!("{n:?} exact at each sample"),
            })
            .collect();
        let expected = self
            .quality
            .as_ref()
            .map(|q| {
                if q.sigma_px < 1.0 && q.footprint == 0.0 {
                    // the error rule's fit stops at a pixel: no figure to quote
                    format!(
                        ", spots under a pixel ({:.2} px): the most samples, as drape render takes",
                        q.sigma_px
                    )
                } else {
                    format!(", expected p99.9 {:.3} deg", q.expected_deg())
                }
            })
            .unwrap_or_default();
        let layers = if nodes.is_empty() {
            String::new()
        } else {
            format!("; layers {}", nodes.join(", "))
        };
        format!("{0}x{0} samples a pixel{layers}{expected}", self.samples)
    }
}
