//! What a user describes: the TOML scene schema, the embedded presets, shapes,
//! `--set` overrides and validation.
//!
//! Loading goes TOML text -> `toml::Value` -> overrides applied -> non-finite numbers
//! refused -> typed [`Scene`] (unknown keys refused, errors name the dotted key) ->
//! physical validation ([`validate::validate`]).

pub mod schema;
pub mod shapes;
pub mod validate;

pub use schema::*;

use crate::error::{Error, Result};

/// An embedded preset: name, one-line summary and TOML text.
pub struct Preset {
    /// Contract name.
    pub name: &'static str,
    /// TOML source.
    pub toml: &'static str,
}

/// The embedded presets (names are a contract, see DESIGN.md).
pub const PRESETS: &[Preset] = &[
    Preset {
        name: "annulus-elastic",
        toml: include_str!("presets/annulus-elastic.toml"),
    },
    Preset {
        name: "annulus-fluid",
        toml: include_str!("presets/annulus-fluid.toml"),
    },
    Preset {
        name: "couette-sandwich",
        toml: include_str!("presets/couette-sandwich.toml"),
    },
    Preset {
        name: "bush-model1",
        toml: include_str!("presets/bush-model1.toml"),
    },
    Preset {
        name: "bush-model2",
        toml: include_str!("presets/bush-model2.toml"),
    },
    Preset {
        name: "rubber-pocket",
        toml: include_str!("presets/rubber-pocket.toml"),
    },
];

/// The scene `eulerbush run` uses when none is named.
pub const DEFAULT_SCENE: &str = "annulus-elastic";

/// Looks up a preset's TOML text by name.
pub fn preset_text(name: &str) -> Option<&'static str> {
    PRESETS.iter().find(|p| p.name == name).map(|p| p.toml)
}

impl Scene {
    /// Loads a scene from a preset name or a file path, applies `KEY=VALUE` overrides
    /// and validates it.
    pub fn load(name_or_path: &str, sets: &[String]) -> Result<Scene> {
        let (source, text) = if let Some(t) = preset_text(name_or_path) {
            (name_or_path.to_string(), t.to_string())
        } else {
            let p = std::path::Path::new(name_or_path);
            if !p.is_file() {
                return Err(Error::UnknownScene(name_or_path.to_string()));
            }
            let t = std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?;
            (name_or_path.to_string(), t)
        };
        Scene::from_toml(&source, &text, sets)
    }

    /// Parses TOML text (`source` names it in errors), applies overrides, validates.
    pub fn from_toml(source: &str, text: &str, sets: &[String]) -> Result<Scene> {
        let mut value: toml::Value = toml::from_str(text)
            .map_err(|e| Error::scene(source, "", format!("not valid TOML: {}", e.message())))?;
        for s in sets {
            apply_set(&mut value, s)?;
        }
        check_finite(source, &value, "")?;
        let json = serde_json::to_value(&value)
            .map_err(|e| Error::scene(source, "", format!("cannot convert: {e}")))?;
        let scene: Scene = serde_path_to_error::deserialize(json).map_err(|e| {
            let key = e.path().to_string();
            let key = if key == "." { String::new() } else { key };
            Error::scene(source, &key, e.inner().to_string())
        })?;
        validate::validate(source, &scene)?;
        Ok(scene)
    }

    /// The scene as TOML text (what `eulerbush show` prints).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// End time of the run (s).
    pub fn end_time(&self) -> f64 {
        match (self.time.end, &self.drive) {
            (Some(t), _) => t,
            (None, Some(d)) => d.periods / d.frequency,
            (None, None) => 0.0,
        }
    }
}

/// Applies one `KEY=VALUE` override to a TOML tree. VALUE is read as TOML; a bare word
/// that is not TOML is taken as a string.
pub fn apply_set(root: &mut toml::Value, set: &str) -> Result<()> {
    let (key, val) = set.split_once('=').ok_or_else(|| {
        Error::scene(
            "--set",
            set,
            "expected KEY=VALUE (for example grid.cells=96)",
        )
    })?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(|k| k.is_empty()) {
        return Err(Error::scene("--set", key, "empty key or key part"));
    }
    let val = val.trim();
    let parsed: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {val}")) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or(toml::Value::String(val.to_string())),
        Err(_) => toml::Value::String(val.to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    let mut cur = root;
    for (i, part) in parts.iter().enumerate() {
        let table = cur.as_table_mut().ok_or_else(|| {
            Error::scene(
                "--set",
                &parts[..i].join("."),
                "is not a table, cannot set a key inside it",
            )
        })?;
        if i + 1 == parts.len() {
            table.insert(part.to_string(), parsed);
            return Ok(());
        }
        cur = table
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    }
    Ok(())
}

fn check_finite(source: &str, v: &toml::Value, path: &str) -> Result<()> {
    match v {
        toml::Value::Float(f) if !f.is_finite() => Err(Error::scene(
            source,
            path,
            format!("{f} is not allowed: expected a finite number"),
        )),
        toml::Value::Table(t) => {
            for (k, x) in t {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                check_finite(source, x, &p)?;
            }
            Ok(())
        }
        toml::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                check_finite(source, x, &format!("{path}[{i}]"))?;
            }
            Ok(())
        }
        _ => Ok(()),
    }
}
