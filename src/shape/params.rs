//! What the shape analysis is asked to do: estimator, walk, directions, step, flat test.

crate::named_enum! {
    /// Which principal-curvature estimator to use (`--estimator`).
    pub enum Estimator ("estimator", default Walking) {
        /// The seed's method: kappa(w) = ((N(p + h w) - N(p)) . w) / h along `directions`
        /// walking directions, k1 = max, k2 = min. Needs no smoothness.
        Walking = "walking",
        /// Eigenvalues of the symmetric part of the shape operator dN (dP)^-1, from
        /// central differences: cheaper, exact on smooth fields, assumes the field is
        /// differentiable.
        ShapeOperator = "shape-operator",
    }
}

crate::named_enum! {
    /// How the walking estimator walks from a texel p along a direction w (`--walk`).
    pub enum Walk ("walk", default Forward) {
        /// The seed's walk (docs/design.md §6): from p to p + h w, directions over 360
        /// degrees. First order: it measures the curvature half a step ahead of p.
        Forward = "forward",
        /// From p - h w to p + h w, directions over 180 degrees (kappa(w) = kappa(-w)):
        /// second order, centred on p.
        Central = "central",
    }
}

/// Parameters of the analysis.
#[derive(Clone, Copy, Debug)]
pub struct ShapeParams {
    /// The estimator.
    pub estimator: Estimator,
    /// Walking directions (walking estimator only; at least 4).
    pub directions: usize,
    /// How to walk (walking estimator only).
    pub walk: Walk,
    /// Step length in texels (the walking distance, and the half-baseline of the central
    /// differences of the shape operator).
    pub step: f32,
    /// A point is flat when its RMS curvature times the step is below this: the normal
    /// turns by less than `flat_epsilon` radians over one step. Dimensionless.
    pub flat_epsilon: f32,
}

impl Default for ShapeParams {
    fn default() -> Self {
        ShapeParams {
            estimator: Estimator::Walking,
            directions: 16,
            walk: Walk::Forward,
            step: 1.0,
            flat_epsilon: 1e-4,
        }
    }
}

impl ShapeParams {
    /// The method in words, e.g. `walking, 16 directions, Forward walk`.
    pub fn describe(&self) -> String {
        match self.estimator {
            Estimator::Walking => format!("walking, {} directions, {:?} walk", self.directions, self.walk),
            Estimator::ShapeOperator => "shape operator".to_string(),
        }
    }
}
