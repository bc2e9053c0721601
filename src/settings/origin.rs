//! Where each setting's value came from ([`Origin`]), so that an error about it names the
//! flag, the scene key and line, or says it was drape's default or the planner's pick.

use std::collections::BTreeMap;

use crate::error::Error;
use crate::model::Quality;
use crate::scene::{key_string, KeyPart, SceneSource};

/// Where a value came from.
#[derive(Clone, Debug, PartialEq)]
pub enum Origin {
    /// A command-line flag (or the Python keyword argument of the same meaning).
    Flag(&'static str),
    /// The scene file's key.
    Scene,
    /// drape's default.
    Default,
    /// What the quality level picked.
    Planner(Quality),
}

/// A value that is either given (by a flag or the scene) or free for the planner to
/// pick: the default until it does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Chosen<T> {
    /// The value in force.
    pub value: T,
    /// True when a flag or the scene gave it: the planner keeps it.
    pub given: bool,
}

impl<T> Chosen<T> {
    /// A value a flag or the scene gave.
    pub fn given(value: T) -> Self {
        Chosen { value, given: true }
    }

    /// drape's default, which the planner may replace.
    pub fn default(value: T) -> Self {
        Chosen { value, given: false }
    }

    /// `given` when it is there, else `default`.
    pub fn or(given: Option<T>, default: T) -> Self {
        match given {
            Some(v) => Chosen::given(v),
            None => Chosen::default(default),
        }
    }
}

/// The keys a flag or the planner set, by key text (`surface.exaggeration`); every other
/// key is the scene's where its text has it, else the default.
#[derive(Clone, Debug, Default)]
pub struct Origins {
    set: BTreeMap<String, Origin>,
}

impl Origins {
    /// Records that `origin` set `key`.
    pub fn set(&mut self, key: &[KeyPart], origin: Origin) {
        self.set.insert(key_string(key), origin);
    }

    /// Where the value at `key` came from.
    pub fn of(&self, scene: &SceneSource, key: &[KeyPart]) -> Origin {
        match self.set.get(&key_string(key)) {
            Some(o) => o.clone(),
            None if scene.has(key) => Origin::Scene,
            None => Origin::Default,
        }
    }

    /// An error about the value at `key`: `--flag: message` (bad usage) for a flag's,
    /// `scene.toml:LINE: key: message` for the scene's, `scene: key (drape's default):
    /// message` for a default and `(picked by quality Q)` for the planner's.
    pub fn error_at(&self, scene: &SceneSource, key: &[KeyPart], message: String) -> Error {
        let scene_error = |note: &str| Error::Scene {
            path: scene.path.clone(),
            line: None,
            key: Some(format!("{}{note}", key_string(key))),
            message: message.clone(),
        };
        match self.of(scene, key) {
            Origin::Flag(flag) => Error::Usage(format!("{flag}: {message}")),
            Origin::Scene => scene.error_at(key, message),
            Origin::Default => scene_error(" (drape's default)"),
            Origin::Planner(q) => scene_error(&format!(" (picked by quality {q})")),
        }
    }
}
