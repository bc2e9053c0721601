//! The TOML scene file: its tables as written ([`spec`]), where it came from
//! ([`SceneOrigin`]) and where each key is in its text, so that errors name the file, the
//! line and the key. Every key, its type, unit, default and range: `docs/scene.md`.
//! Unknown keys are errors. [`crate::settings`] resolves a scene with the command line's
//! flags into checked settings.

pub mod spec;

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
pub use spec::{
    CameraSpec, CellSize, ClassSpec, ColorSpec, LayerSpec, LegendSpec, LightSpec, LightsSpec, MapSpec, MaterialSpec,
    OutputSpec, PerturbationSpec, SceneSpec, SurfaceSpec, VarySpec,
};

/// The scene compiled into the binary: the Jacksboro fault DEM with two derived layers.
pub const DEFAULT_SCENE_TOML: &str = include_str!("../../scenes/default.toml");
/// The DEM the default scene uses, embedded so `drape render` works from any folder.
pub const DEFAULT_SCENE_DEM: &[u8] = include_bytes!("../../scenes/data/jacksboro.tif");
/// The path the default scene gives for its DEM.
pub const DEFAULT_SCENE_DEM_PATH: &str = "data/jacksboro.tif";

/// Where a scene came from, which decides how its relative paths resolve and whether
/// the command line's default layers apply.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SceneOrigin {
    /// A scene file; relative paths resolve against its folder.
    File {
        /// The scene file's folder.
        dir: PathBuf,
    },
    /// The embedded default scene: its DEM is compiled in.
    EmbeddedDefault,
    /// No scene file: a surface given by flags alone (`--dem FILE`, `--mesh FILE`), which
    /// gets the default layers; relative paths resolve against the current folder.
    CommandLine,
}

/// A key path element, for locating keys in the source text.
#[derive(Clone, Debug)]
pub enum KeyPart {
    /// A table key.
    Name(String),
    /// An array index.
    Index(usize),
}

/// Where a scene's text came from, and the text itself: for messages that point at a
/// key's line, for relative paths, and for the records exports keep. What a scene
/// *says* is in [`LoadedScene::spec`] and, resolved, in `crate::settings::Settings`.
#[derive(Clone, Debug)]
pub struct SceneSource {
    /// Scene file path as given (`<embedded default scene>` for the built-in one,
    /// `<command line>` for a surface given by flags alone).
    pub path: PathBuf,
    /// Short name, used for the default output file names and titles.
    pub name: String,
    /// Where the scene came from.
    pub origin: SceneOrigin,
    /// The TOML text as read (empty for a scene of flags alone).
    pub text: String,
}

/// A parsed scene: its tables as written and where they came from.
#[derive(Clone, Debug)]
pub struct LoadedScene {
    /// The scene's tables.
    pub spec: SceneSpec,
    /// Its path, name, origin and text.
    pub source: SceneSource,
}

/// Formats a key path like `layers[1].sigma`.
pub fn key_string(parts: &[KeyPart]) -> String {
    let mut s = String::new();
    for p in parts {
        match p {
            KeyPart::Name(n) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(n);
            }
            KeyPart::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

fn line_of_offset(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

impl LoadedScene {
    /// Parses scene TOML `text` read from `path`.
    pub fn parse(text: String, path: PathBuf, origin: SceneOrigin) -> Result<LoadedScene> {
        let de = toml::Deserializer::parse(&text).map_err(|e| Error::Scene {
            path: path.clone(),
            line: e.span().map(|s| line_of_offset(&text, s.start)),
            key: None,
            message: e.message().to_string(),
        })?;
        let spec: SceneSpec = serde_path_to_error::deserialize(de).map_err(|e| {
            let key = e.path().to_string();
            let inner = e.into_inner();
            Error::Scene {
                path: path.clone(),
                line: inner.span().map(|s| line_of_offset(&text, s.start)),
                key: (key != ".").then_some(key),
                message: inner.message().to_string(),
            }
        })?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scene".into());
        Ok(LoadedScene {
            spec,
            source: SceneSource {
                path,
                name,
                origin,
                text,
            },
        })
    }

    /// Reads and parses a scene file.
    pub fn load(path: &Path) -> Result<LoadedScene> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let text = String::from_utf8(bytes).map_err(|_| Error::input(path, "scene file is not UTF-8 text"))?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        LoadedScene::parse(text, path.to_path_buf(), SceneOrigin::File { dir })
    }

    /// The embedded default scene.
    pub fn embedded_default() -> LoadedScene {
        let mut s = LoadedScene::parse(
            DEFAULT_SCENE_TOML.to_string(),
            PathBuf::from("<embedded default scene>"),
            SceneOrigin::EmbeddedDefault,
        )
        .expect("the embedded default scene parses");
        s.source.name = "default".into();
        s
    }

    /// A scene with no file (for `--dem FILE` or `--mesh FILE` without a scene).
    pub fn empty(name: &str) -> LoadedScene {
        LoadedScene {
            spec: SceneSpec::default(),
            source: SceneSource {
                path: PathBuf::from("<command line>"),
                name: name.to_string(),
                origin: SceneOrigin::CommandLine,
                text: String::new(),
            },
        }
    }

    /// The scene a command names (the rule the command line and the Python package
    /// share): the scene file when one is given, else a scene of flags alone named after
    /// the DEM or mesh given, else the embedded default scene.
    pub fn for_command(scene: Option<&Path>, dem: Option<&Path>, mesh: Option<&Path>) -> Result<LoadedScene> {
        match (scene, dem.or(mesh)) {
            (Some(p), _) => LoadedScene::load(p),
            (None, Some(p)) => Ok(LoadedScene::empty(
                &p.file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "surface".into()),
            )),
            (None, None) => Ok(LoadedScene::embedded_default()),
        }
    }

    /// A scene error at the key `parts`.
    pub fn error_at(&self, parts: &[KeyPart], message: impl Into<String>) -> Error {
        self.source.error_at(parts, message)
    }
}

impl SceneSource {
    /// Resolves a path written in the scene (relative to the scene's folder).
    pub fn resolve(&self, p: &Path) -> PathBuf {
        match &self.origin {
            SceneOrigin::File { dir } if p.is_relative() => dir.join(p),
            SceneOrigin::CommandLine if p.is_relative() => Path::new(".").join(p),
            _ => p.to_path_buf(),
        }
    }

    /// Line (1-based) of a key in the scene text, when it can be found.
    pub fn line_of(&self, parts: &[KeyPart]) -> Option<usize> {
        let doc = toml::de::DeTable::parse(self.text.as_str()).ok()?;
        locate_in(doc.get_ref(), parts).map(|s| line_of_offset(&self.text, s.start))
    }

    /// True when the scene's text sets the key `parts` (or a table under it).
    pub fn has(&self, parts: &[KeyPart]) -> bool {
        toml::de::DeTable::parse(self.text.as_str())
            .ok()
            .is_some_and(|doc| find_in(doc.get_ref(), parts).is_some())
    }

    /// A scene error at the key `parts`.
    pub fn error_at(&self, parts: &[KeyPart], message: impl Into<String>) -> Error {
        Error::Scene {
            path: self.path.clone(),
            line: self.line_of(parts),
            key: Some(key_string(parts)),
            message: message.into(),
        }
    }
}

/// Byte span of the deepest part of `parts` found under `table`.
fn locate_in(table: &toml::de::DeTable, parts: &[KeyPart]) -> Option<std::ops::Range<usize>> {
    use toml::de::DeValue;
    let (first, rest) = parts.split_first()?;
    let KeyPart::Name(n) = first else { return None };
    let (key, item) = table.get_key_value(n.as_str())?;
    let deeper = match (rest.first(), item.get_ref()) {
        (None, _) => None,
        (Some(KeyPart::Index(i)), DeValue::Array(a)) => a.get(*i).and_then(|v| match v.get_ref() {
            DeValue::Table(t) => locate_in(t, &rest[1..]).or(Some(v.span())),
            _ => Some(v.span()),
        }),
        (Some(KeyPart::Name(_)), DeValue::Table(t)) => locate_in(t, rest),
        _ => None,
    };
    deeper.or(Some(key.span()))
}

/// The value at the key `parts` under `table`, when the text sets it.
fn find_in<'a, 'i>(table: &'a toml::de::DeTable<'i>, parts: &[KeyPart]) -> Option<&'a toml::de::DeValue<'i>> {
    use toml::de::DeValue;
    let (first, rest) = parts.split_first()?;
    let KeyPart::Name(n) = first else { return None };
    let mut value = table.get(n.as_str())?.get_ref();
    let mut rest = rest;
    while let Some((part, tail)) = rest.split_first() {
        value = match (part, value) {
            (KeyPart::Index(i), DeValue::Array(a)) => a.get(*i)?.get_ref(),
            (KeyPart::Name(n), DeValue::Table(t)) => t.get(n.as_str())?.get_ref(),
            _ => return None,
        };
        rest = tail;
    }
    Some(value)
}

/// Shorthand for a key path from names and indices.
#[macro_export]
macro_rules! key {
    ($($p:expr),* $(,)?) => { [$($crate::scene::KeyPart::from($p)),*] };
}

impl From<&str> for KeyPart {
    fn from(s: &str) -> Self {
        KeyPart::Name(s.to_string())
    }
}

impl From<usize> for KeyPart {
    fn from(i: usize) -> Self {
        KeyPart::Index(i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(t: &str) -> Result<LoadedScene> {
        LoadedScene::parse(
            t.to_string(),
            PathBuf::from("s.toml"),
            SceneOrigin::File {
                dir: PathBuf::from("."),
            },
        )
    }

    #[test]
    fn default_scene_parses() {
        let s = LoadedScene::embedded_default();
        assert!(s.spec.layers.len() >= 2);
    }

    #[test]
    fn unknown_key_names_line_and_key() {
        let e =
            parse("[surface]\ndem = \"a.tif\"\n\n[[layers]]\nsource = \"slope\"\nsigma = 3\nsigmaa = 4\n").unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("s.toml:7:"), "{msg}");
        assert!(msg.contains("sigmaa"), "{msg}");
    }

    #[test]
    fn wrong_type_names_the_key() {
        let e = parse("[camera]\nfov = \"wide\"\n").unwrap_err().to_string();
        assert!(e.contains("s.toml:2"), "{e}");
        assert!(e.contains("camera.fov"), "{e}");
    }

    #[test]
    fn keys_are_located() {
        let s = parse("[surface]\ndem = \"a.tif\"\n\n[[layers]]\nsource = \"slope\"\nsigma = 3\n\n[[layers]]\nsource = \"aspect\"\nsigma = 3\n").unwrap();
        assert_eq!(s.source.line_of(&key!["layers", 1usize, "sigma"]), Some(10));
        assert_eq!(s.source.line_of(&key!["surface", "dem"]), Some(2));
        assert_eq!(s.source.line_of(&key!["layers", 0usize]), Some(4));
    }
}
