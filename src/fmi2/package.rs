//! Packs EulerBush.fmu: modelDescription.xml, binaries/linux64/EulerBush.so, resources/
//! (the presets, or one designed scene as `default_scene.toml`) and documentation/index.html.

use super::instance::DEFAULT_SCENE_FILE;
use super::model_description;
use super::variables::{Causality, Ty, VARIABLES};
use super::MODEL_IDENTIFIER;
use crate::error::{Error, Result};
use crate::Scene;
use std::io::Write;
use std::path::{Path, PathBuf};

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// documentation/index.html for a default scene.
pub fn documentation(scene: &Scene, scene_name: &str, scene_text: &str) -> String {
    let mut rows = String::new();
    for v in VARIABLES {
        let ty = match v.ty {
            Ty::Real => "Real",
            Ty::Integer => "Integer",
            Ty::String => "String",
        };
        let caus = match v.causality {
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Parameter => "parameter",
        };
        rows.push_str(&format!(
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            esc(v.name),
            v.vr,
            ty,
            caus,
            v.unit.unwrap_or("-"),
            esc(v.description)
        ));
    }
    include_str!("../../fmu/documentation/index.html.in")
        .replace("@ROWS@", &rows)
        .replace("@NAME@", &esc(&scene.name))
        .replace("@SCENE_NAME@", &esc(scene_name))
        .replace("@SCENE_TEXT@", &esc(scene_text))
}

/// Where the cdylib built next to the running executable is.
pub fn default_library() -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let dir = exe.parent()?;
    [dir.join("libeulerbush.so"), dir.join("../libeulerbush.so")]
        .into_iter()
        .find(|c| c.is_file())
}

/// Packs DIR/EulerBush.fmu. With `scene_file`, that scene becomes the default (its values
/// the start values) and is the only scene in resources.
pub fn pack(out_dir: &Path, scene_file: Option<&Path>, library: &Path) -> Result<PathBuf> {
    let lib = std::fs::read(library).map_err(|e| Error::io(library, e))?;
    let (scene, scene_name, scene_text, resources): (Scene, String, String, Vec<(String, String)>) =
        match scene_file {
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?;
                let sc = Scene::from_toml(&p.display().to_string(), &text, &[])?;
                if sc.shaft.is_none() {
                    return Err(Error::scene(
                        &p.display().to_string(),
                        "shaft",
                        "an FMU drives a shaft, and this scene has none",
                    ));
                }
                (
                    sc,
                    DEFAULT_SCENE_FILE.to_string(),
                    text.clone(),
                    vec![(DEFAULT_SCENE_FILE.to_string(), text)],
                )
            }
            None => {
                let name = crate::scene::DEFAULT_SCENE;
                let text = crate::scene::preset_text(name)
                    .unwrap_or_default()
                    .to_string();
                let sc = Scene::load(name, &[])?;
                let res = crate::scene::PRESETS
                    .iter()
                    .map(|p| (format!("{}.toml", p.name), p.toml.to_string()))
                    .collect();
                (sc, name.to_string(), text, res)
            }
        };
    let guid = super::guid_for(scene_file.map(|_| scene_text.as_str()));
    let md = model_description::xml(&scene, &scene_name, &guid);
    let doc = documentation(&scene, &scene_name, &scene_text);
    crate::output::ensure_dir(out_dir)?;
    let path = out_dir.join(format!("{MODEL_IDENTIFIER}.fmu"));
    let file = std::fs::File::create(&path).map_err(|e| Error::io(&path, e))?;
    let mut z = zip::ZipWriter::new(file);
    let opt = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    let mut add = |name: &str, data: &[u8], mode: u32| -> Result<()> {
        z.start_file(name, opt.unix_permissions(mode))
            .map_err(|e| Error::io(&path, e))?;
        z.write_all(data).map_err(|e| Error::io(&path, e))
    };
    add("modelDescription.xml", md.as_bytes(), 0o644)?;
    add(
        &format!("binaries/linux64/{MODEL_IDENTIFIER}.so"),
        &lib,
        0o755,
    )?;
    for (name, text) in &resources {
        add(&format!("resources/{name}"), text.as_bytes(), 0o644)?;
    }
    add("documentation/index.html", doc.as_bytes(), 0o644)?;
    z.finish().map_err(|e| Error::io(&path, e))?;
    Ok(path)
}
