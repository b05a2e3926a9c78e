//! modelDescription.xml, generated from the variable table (quick-xml). The committed copy
//! in modelDescription/ is checked against this by a test.

use super::instance::CATEGORIES;
use super::variables::{self, Binding, Causality, Ty, VARIABLES};
use super::MODEL_IDENTIFIER;
use crate::Scene;
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
use quick_xml::Writer;

fn start_value(scene: &Scene, scene_name: &str, v: &variables::Var) -> Option<String> {
    match (v.causality, v.binding) {
        (Causality::Input, _) => Some("0.0".into()),
        (Causality::Parameter, Binding::SceneKey("grid.cells")) => {
            Some(variables::cells_start(scene).to_string())
        }
        (Causality::Parameter, Binding::SceneKey(key)) => {
            Some(format!("{:?}", variables::real_start(scene, key)))
        }
        (Causality::Parameter, Binding::SceneName) => Some(scene_name.to_string()),
        (Causality::Parameter, Binding::Threads) => Some("1".into()),
        _ => None,
    }
}

/// The XML text for a default scene (`scene_name` is the `scene` parameter's start value).
pub fn xml(scene: &Scene, scene_name: &str, guid: &str) -> String {
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    let ev = |w: &mut Writer<Vec<u8>>, e: Event| {
        w.write_event(e).expect("writing XML to memory");
    };
    ev(
        &mut w,
        Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)),
    );
    let version = env!("CARGO_PKG_VERSION");
    let tool = format!("EulerBush {version}");
    let desc = format!(
        "Rubber/hydro bush, full-Eulerian fixed-mesh FSI: shaft displacement in, bush reaction force out. Default scene: {}",
        scene.name
    );
    let mut root = BytesStart::new("fmiModelDescription");
    root.extend_attributes([
        ("fmiVersion", "2.0"),
        ("modelName", MODEL_IDENTIFIER),
        ("guid", guid),
        ("description", desc.as_str()),
        ("generationTool", tool.as_str()),
        ("version", version),
        ("variableNamingConvention", "structured"),
        ("numberOfEventIndicators", "0"),
    ]);
    ev(&mut w, Event::Start(root));

    let mut cs = BytesStart::new("CoSimulation");
    cs.extend_attributes([
        ("modelIdentifier", MODEL_IDENTIFIER),
        ("needsExecutionTool", "false"),
        ("canHandleVariableCommunicationStepSize", "true"),
        ("canInterpolateInputs", "true"),
        ("maxOutputDerivativeOrder", "1"),
        ("canRunAsynchronuously", "false"),
        ("canBeInstantiatedOnlyOncePerProcess", "false"),
        ("canNotUseMemoryManagementFunctions", "true"),
        ("canGetAndSetFMUstate", "true"),
        ("canSerializeFMUstate", "true"),
        ("providesDirectionalDerivative", "true"),
    ]);
    ev(&mut w, Event::Empty(cs));

    ev(&mut w, Event::Start(BytesStart::new("UnitDefinitions")));
    for (name, kg, m, s) in variables::UNITS {
        let mut u = BytesStart::new("Unit");
        u.push_attribute(("name", *name));
        ev(&mut w, Event::Start(u));
        let mut b = BytesStart::new("BaseUnit");
        let (kg, m, s) = (kg.to_string(), m.to_string(), s.to_string());
        for (k, v) in [("kg", &kg), ("m", &m), ("s", &s)] {
            if v != "0" {
                b.push_attribute((k, v.as_str()));
            }
        }
        ev(&mut w, Event::Empty(b));
        ev(&mut w, Event::End(BytesEnd::new("Unit")));
    }
    ev(&mut w, Event::End(BytesEnd::new("UnitDefinitions")));

    ev(&mut w, Event::Start(BytesStart::new("LogCategories")));
    for (name, d) in CATEGORIES {
        let mut c = BytesStart::new("Category");
        c.extend_attributes([("name", *name), ("description", *d)]);
        ev(&mut w, Event::Empty(c));
    }
    ev(&mut w, Event::End(BytesEnd::new("LogCategories")));

    let mut de = BytesStart::new("DefaultExperiment");
    de.extend_attributes([
        ("startTime", "0.0"),
        ("stopTime", "0.01"),
        ("stepSize", "0.0001"),
    ]);
    ev(&mut w, Event::Empty(de));

    ev(&mut w, Event::Start(BytesStart::new("ModelVariables")));
    for v in VARIABLES {
        let vr = v.vr.to_string();
        let mut sv = BytesStart::new("ScalarVariable");
        sv.extend_attributes([
            ("name", v.name),
            ("valueReference", vr.as_str()),
            ("description", v.description),
        ]);
        let (causality, variability, initial) = match (v.causality, v.ty) {
            (Causality::Input, _) => ("input", "continuous", None),
            (Causality::Output, Ty::Real) => ("output", "continuous", Some("calculated")),
            (Causality::Output, _) => ("output", "discrete", Some("calculated")),
            (Causality::Parameter, _) => ("parameter", "fixed", Some("exact")),
        };
        sv.extend_attributes([("causality", causality), ("variability", variability)]);
        if let Some(i) = initial {
            sv.push_attribute(("initial", i));
        }
        ev(&mut w, Event::Start(sv));
        let tag = match v.ty {
            Ty::Real => "Real",
            Ty::Integer => "Integer",
            Ty::String => "String",
        };
        let mut t = BytesStart::new(tag);
        if let Some(u) = v.unit {
            t.push_attribute(("unit", u));
        }
        let start = start_value(scene, scene_name, v);
        if let Some(s) = &start {
            t.push_attribute(("start", s.as_str()));
        }
        ev(&mut w, Event::Empty(t));
        ev(&mut w, Event::End(BytesEnd::new("ScalarVariable")));
    }
    ev(&mut w, Event::End(BytesEnd::new("ModelVariables")));

    ev(&mut w, Event::Start(BytesStart::new("ModelStructure")));
    for section in ["Outputs", "InitialUnknowns"] {
        ev(&mut w, Event::Start(BytesStart::new(section)));
        for (i, v) in VARIABLES.iter().enumerate() {
            if v.causality == Causality::Output {
                let idx = (i + 1).to_string();
                let mut u = BytesStart::new("Unknown");
                u.push_attribute(("index", idx.as_str()));
                ev(&mut w, Event::Empty(u));
            }
        }
        ev(&mut w, Event::End(BytesEnd::new(section)));
    }
    ev(&mut w, Event::End(BytesEnd::new("ModelStructure")));
    ev(&mut w, Event::End(BytesEnd::new("fmiModelDescription")));
    let mut s = String::from_utf8(w.into_inner()).expect("XML is UTF-8");
    s.push('\n');
    s
}

/// The XML of the general FMU (default scene annulus-elastic).
pub fn default_xml() -> String {
    let sc = Scene::load(crate::scene::DEFAULT_SCENE, &[]).expect("the default preset loads");
    xml(&sc, crate::scene::DEFAULT_SCENE, super::GUID)
}
