//! The domain's named choices, below every file format: how exact a render is
//! ([`Quality`]), the reflection model ([`Brdf`]), where a layer's data comes from
//! ([`SourceKind`]), how data modulates spots ([`Modulation`]), where the legend goes
//! ([`LegendPlace`]), the generated shapes ([`ShapeKind`]) and the camera's projection
//! ([`ProjectionKind`]).
//!
//! Each is one enum with its names ([`Named`]): the scene file (TOML) and the command
//! line (clap) both parse them with [`std::str::FromStr`] and print them with
//! [`std::fmt::Display`], so neither keeps a copy of its own, and nothing below them knows
//! either format. Enums of one stage (the perturbation's derivative, tangent frames, the
//! renderer) live in their stage's module and get their names with [`named_enum!`].

/// A choice with a fixed set of names: the text each variant is written as, and what it
/// means (the help the command line shows).
pub trait Named: Sized + Copy + 'static {
    /// Every variant: (name, variant, help).
    const NAMES: &'static [(&'static str, Self, &'static str)];

    /// What this kind of choice is called in messages (`quality`, `brdf`, ...).
    const WHAT: &'static str;

    /// The variant's name.
    fn name(self) -> &'static str
    where
        Self: PartialEq,
    {
        Self::NAMES
            .iter()
            .find(|(_, v, _)| *v == self)
            .map(|(n, _, _)| *n)
            .unwrap_or("?")
    }

    /// The variant called `text`, or a message listing the names.
    fn parse_name(text: &str) -> Result<Self, String> {
        Self::NAMES
            .iter()
            .find(|(n, _, _)| *n == text)
            .map(|(_, v, _)| *v)
            .ok_or_else(|| {
                let names: Vec<String> = Self::NAMES.iter().map(|(n, _, _)| format!("{n:?}")).collect();
                format!("unknown {} {text:?}; expected one of {}", Self::WHAT, names.join(", "))
            })
    }
}

/// Declares an enum with [`Named`], [`std::str::FromStr`] and [`std::fmt::Display`]:
/// each variant `Name = "text"`, its doc comment the help text; `(what, default V)` also
/// gives it `Default`.
#[macro_export]
macro_rules! named_enum {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident ($what:literal, default $default:ident) { $($body:tt)* }
    ) => {
        $crate::named_enum! { $(#[$meta])* $vis enum $name ($what) { $($body)* } }

        impl Default for $name {
            fn default() -> Self {
                $name::$default
            }
        }
    };
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident ($what:literal) {
            $( $(#[doc = $doc:literal])* $variant:ident = $text:literal ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        $vis enum $name {
            $( $(#[doc = $doc])* $variant ),+
        }

        impl $crate::model::Named for $name {
            const NAMES: &'static [(&'static str, Self, &'static str)] =
                &[$( ($text, $name::$variant, concat!($($doc),*)) ),+];
            const WHAT: &'static str = $what;
        }

        impl std::str::FromStr for $name {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                <$name as $crate::model::Named>::parse_name(s)
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str($crate::model::Named::name(*self))
            }
        }
    };
}

named_enum! {
    /// How exact a render should be (`quality` in a scene, `--quality`): the p99.9
    /// shading-normal error budget the planner (`crate::pipeline::quality`) picks
    /// settings for. The default is [`Quality::Balanced`].
    pub enum Quality ("quality", default Balanced) {
        /// p99.9 normal error at most 2 degrees.
        Draft = "draft",
        /// At most 0.5 degrees (the default).
        Balanced = "balanced",
        /// At most 0.05 degrees.
        Exact = "exact",
        /// No budget and no picks: the scene's settings or the fixed defaults (6 texels
        /// per sigma, truncation 4, one sample at each pixel centre, the DEM level the
        /// view needs), as the peers that shade pixel centres (gdaldem, Mitsuba) do.
        Fixed = "fixed",
    }
}

impl Quality {
    /// The p99.9 normal-error budget, degrees (infinite for [`Quality::Fixed`]).
    pub fn budget_deg(self) -> f64 {
        match self {
            Quality::Draft => 2.0,
            Quality::Balanced => 0.5,
            Quality::Exact => 0.05,
            Quality::Fixed => f64::INFINITY,
        }
    }

    /// True when the level reads the DEM at full resolution: exact, unless a level is
    /// given (`level_given`).
    pub fn full_resolution(self, level_given: bool) -> bool {
        self == Quality::Exact && !level_given
    }
}

named_enum! {
    /// The reflection model (`material.brdf`).
    pub enum Brdf ("brdf", default Phong) {
        /// Phong: `ks Os max(R.V, 0)^n` (the seed's eq. 2.5; the default).
        Phong = "phong",
        /// Cook–Torrance (1982), the seed's Figure 2.25: `ks pi F D G / (4 N.V)` with
        /// Beckmann D of roughness m, the V-cavity G, Schlick's F with F0 = Os.
        CookTorrance = "cook_torrance",
    }
}

named_enum! {
    /// Where a layer's (or the colour's) data comes from.
    pub enum SourceKind ("source") {
        /// DEM elevation, metres.
        Elevation = "elevation",
        /// DEM slope, degrees.
        Slope = "slope",
        /// DEM aspect, degrees clockwise from north.
        Aspect = "aspect",
        /// cos(aspect).
        Northness = "northness",
        /// sin(aspect).
        Eastness = "eastness",
        /// A raster file (`path`).
        Raster = "raster",
        /// Linear -1..1 gradient along `angle`.
        Gradient = "gradient",
        /// Distance from `center`, 0..1.
        Radial = "radial",
        /// `low` / `high` either side of `at` along `angle`.
        Step = "step",
        /// `value` everywhere.
        Constant = "constant",
    }
}

impl SourceKind {
    /// The units of this source's data, where known (empty for a raster, whose layer's
    /// `units` key names them, and for made-up fields).
    pub fn units(self) -> &'static str {
        match self {
            SourceKind::Elevation => "m",
            SourceKind::Slope => "°",
            SourceKind::Aspect => "° from north",
            SourceKind::Northness => "cos(aspect)",
            SourceKind::Eastness => "sin(aspect)",
            SourceKind::Raster
            | SourceKind::Gradient
            | SourceKind::Radial
            | SourceKind::Step
            | SourceKind::Constant => "",
        }
    }
}

named_enum! {
    /// Where the legend goes (`[legend] place`, `--legend`): beside the image, under it,
    /// or not at all. The default is `right` for terrain and `none` for meshes.
    pub enum LegendPlace ("legend place") {
        /// A panel right of the image.
        Right = "right",
        /// A panel under the image.
        Bottom = "bottom",
        /// No legend.
        None = "none",
    }
}

named_enum! {
    /// How a layer's data modulates its spots (seed eq. 2.4; `modulation` in a layer,
    /// `--modulation`).
    pub enum Modulation ("modulation", default Spot) {
        /// Each spot shows one value: its data averaged over the spot (a Gaussian of the
        /// layer's sigma about its centre), the spots' values blended by their weights
        /// between them. Detail finer than the spots, which they could only alias, is
        /// left out, and a reader can decode each spot (the default).
        Spot = "spot",
        /// The seed's texel-by-texel product: every texel of a spot's perturbation times
        /// the data at that texel. Sharp data boundaries show inside spots (the shape
        /// analysis finds them); data that varies within a spot makes it speckle.
        Point = "point",
    }
}

named_enum! {
    /// Generated shapes (`surface.shape`).
    pub enum ShapeKind ("shape") {
        /// A UV sphere.
        Sphere = "sphere",
        /// A torus about the Y axis.
        Torus = "torus",
    }
}

named_enum! {
    /// Camera projections (`camera.projection`).
    pub enum ProjectionKind ("projection") {
        /// Parallel projection (the default for DEMs).
        Orthographic = "orthographic",
        /// Pinhole perspective (the default for meshes).
        Perspective = "perspective",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_list_the_known_ones() {
        for (name, v, help) in Quality::NAMES {
            assert_eq!(name.parse::<Quality>().unwrap(), *v);
            assert_eq!(v.to_string(), *name);
            assert!(!help.trim().is_empty());
        }
        assert_eq!("cook_torrance".parse::<Brdf>().unwrap(), Brdf::CookTorrance);
        let e = "wide".parse::<ProjectionKind>().unwrap_err();
        assert!(
            e.contains("\"orthographic\", \"perspective\"") && e.contains("projection"),
            "{e}"
        );
    }
}
