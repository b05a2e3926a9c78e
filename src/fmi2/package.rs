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
    format!(
        r#"<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>EulerBush FMU</title></head><body>
<h1>EulerBush: FMI 2.0 Co-Simulation FMU</h1>
<p>A rubber or hydro bush simulated by the full-Eulerian fixed-mesh method (rigid shaft,
incompressible neo-Hookean rubber, Newtonian fluid on one Q1 mesh). The shaft displacement is
the input, the force of the bush on the shaft (without the shaft's inertia) the output;
<code>fmi2DoStep</code> sub-steps the Eulerian core with its own stable time step to reach the
communication point exactly.</p>
<h2>Driving it</h2>
<ul>
<li>Set the parameters (<code>scene</code>, <code>grid.cells</code>, material properties) before
<code>fmi2ExitInitializationMode</code>. <code>scene</code> is a preset name
(annulus-elastic, annulus-fluid, couette-sandwich has no shaft and is refused), a TOML file in this
FMU's resources folder, or an absolute path. A scene that fails to load makes initialization
return fmi2Error with the reason in the log. Material parameters apply to materials the scene
has; a parameter left at its start value for a material the scene lacks is ignored.</li>
<li>Inputs <code>shaft.x</code>, <code>shaft.y</code> are displacements from the rest position (m).
With input derivatives (<code>fmi2SetRealInputDerivatives</code>, orders 1 and 2) the shaft
follows x + x' tau + x'' tau^2/2 over the step, joined C1 to its actual motion. Without them it
moves from its actual position towards the new input at the rate that would reach it over
max(h, previous h): continuous, with a delay of about one communication step (which appears as
a damping of -K h in a fit); a jump in the input becomes a finite velocity.</li>
<li>Outputs are at the communication point (the last two core steps are extrapolated to it).</li>
<li>A solver failure rolls the step back and returns fmi2Discard; then
<code>fmi2GetBooleanStatus(fmi2Terminated)</code> is true and
<code>fmi2GetRealStatus(fmi2LastSuccessfulTime)</code> gives the step's start.</li>
<li>States can be got, set and serialized (a versioned, size-checked binary format).</li>
</ul>
<h2>Variables</h2>
<table border="1" cellpadding="3">
<tr><th>name</th><th>value reference</th><th>type</th><th>causality</th><th>unit</th><th>description</th></tr>
{rows}</table>
<h2>Default scene: {name} (<code>scene = "{scene_name}"</code>)</h2>
<pre>{text}</pre>
</body></html>
"#,
        name = esc(&scene.name),
        scene_name = esc(scene_name),
        text = esc(scene_text),
    )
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
    let md = model_description::xml(&scene, &scene_name);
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
