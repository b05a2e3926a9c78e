//! Frequency sweeps (runs side by side, kc.csv, pictures) and VTK output.

use eulerbush::identify::{sweep, SweepEvent, SweepSpec};
use eulerbush::output::{frame::Observer, vtk::VtkSeries, RowStatus, SweepRow};
use eulerbush::{Scene, Simulation};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("eulerbush-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn is_png(p: &Path) -> bool {
    let b = std::fs::read(p).unwrap_or_default();
    b.len() > 2000 && b.starts_with(&[0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a])
}

fn read_csv(p: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let head = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (head, rows)
}

const SETS: [&str; 1] = ["grid.cells=16"];

/// Two scenes at two frequencies, run two at a time: each row is what a run of its own
/// gives, bit for bit (no cross-talk between the runs side by side), kc.csv has the
/// contract's columns first and a loss angle that is atan(C w / K), and the pictures are
/// there.
#[test]
fn a_sweep_side_by_side_gives_what_each_run_gives_alone() {
    let out = tmp("pair");
    let spec = SweepSpec {
        scenes: vec!["annulus-elastic".into(), "annulus-fluid".into()],
        freqs: vec![200.0, 400.0],
        sets: SETS.iter().map(|s| s.to_string()).collect(),
        periods: Some(2.0),
        out: out.clone(),
        jobs: 2,
        threads: 1,
        pictures: true,
    };
    let seen = std::sync::Mutex::new(HashMap::new());
    let rep = sweep(&spec, &|j, ev| {
        if let SweepEvent::Done(r) = ev {
            seen.lock().unwrap().insert(j, r);
        }
    })
    .unwrap();
    assert_eq!(seen.lock().unwrap().len(), 4);
    assert_eq!(rep.failures(), 0);
    for (si, scene) in ["annulus-elastic", "annulus-fluid"].iter().enumerate() {
        let (name, dir, rows) = &rep.scenes[si];
        assert_eq!(name, scene);
        assert_eq!(dir, &out.join(scene));
        let (head, csv) = read_csv(&dir.join("kc.csv"));
        assert_eq!(
            head[..5],
            ["freq_hz", "K_N_per_m", "C_Ns_per_m", "r2", "wall_s"].map(String::from)
        );
        let col = |n: &str| head.iter().position(|h| h == n).unwrap();
        for (fi, f) in [200.0, 400.0].iter().enumerate() {
            let mut sets: Vec<String> = SETS.iter().map(|s| s.to_string()).collect();
            sets.push(format!("drive.frequency={f}"));
            sets.push("drive.periods=2".into());
            let sc = Scene::load(scene, &sets).unwrap();
            let alone = Simulation::new(&sc).unwrap().run(&mut |_, _| {}).unwrap();
            let fit = alone.fit.unwrap();
            let r = &rows[fi];
            assert_eq!((r.k, r.c, r.r2), (fit.k, fit.c, fit.r2), "{scene} {f} Hz");
            assert_eq!(r.steps, alone.steps);
            // what kc.csv holds
            let line = &csv[fi];
            let k: f64 = line[col("K_N_per_m")].parse().unwrap();
            let c: f64 = line[col("C_Ns_per_m")].parse().unwrap();
            assert!((k - fit.k).abs() <= 1e-8 * fit.k.abs());
            let ang: f64 = line[col("loss_angle_deg")].parse().unwrap();
            let om = 2.0 * std::f64::consts::PI * f;
            assert!((ang.to_radians().tan() - c * om / k).abs() < 1e-5 * (c * om / k).abs());
            assert_eq!(line[col("status")], "ok");
            assert_eq!(line[col("cells")], "16");
            let share: f64 = line[col("numerical_share_of_C")].parse().unwrap();
            let want = alone.numerical_share_of_c();
            assert!(
                want.is_finite() && (share - want).abs() <= 1e-4 * want.abs(),
                "{share} {want}"
            );
            // the run's own files and its picture of the flow
            let fd = dir.join(format!("f{f}"));
            assert!(fd.join("history.csv").is_file() && fd.join("summary.json").is_file());
            assert!(is_png(&fd.join("flow.png")), "{}", fd.display());
        }
        assert!(is_png(&dir.join("loops.png")));
        assert!(is_png(&dir.join("kc.png")));
    }
    assert!(is_png(&out.join("kc.png")));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_sweep_refuses_bad_input_before_it_runs_anything() {
    let out = tmp("bad");
    let mut spec = SweepSpec {
        scenes: vec!["annulus-elastic".into(), "no-such-scene".into()],
        freqs: vec![200.0],
        sets: vec!["grid.cells=16".into()],
        periods: None,
        out: out.clone(),
        jobs: 1,
        threads: 1,
        pictures: false,
    };
    let e = sweep(&spec, &|_, _| panic!("nothing may run")).unwrap_err();
    assert!(e.to_string().contains("no-such-scene"), "{e}");
    spec.scenes.pop();
    spec.periods = Some(1.0);
    let e = sweep(&spec, &|_, _| panic!("nothing may run")).unwrap_err();
    assert!(e.to_string().contains("--periods"), "{e}");
    spec.periods = None;
    spec.freqs = vec![200.0, -3.0];
    let e = sweep(&spec, &|_, _| panic!("nothing may run")).unwrap_err();
    assert!(e.to_string().contains("-3"), "{e}");
    assert!(!out.exists());
    // the command line: exit 2 and the message
    let o = Command::new(env!("CARGO_BIN_EXE_eulerbush"))
        .args(["sweep", "annulus-elastic", "--freq", "200,0", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--freq"));
}

#[test]
fn kc_csv_flags_a_poor_fit_and_keeps_a_failed_run() {
    let dir = tmp("rows");
    std::fs::create_dir_all(&dir).unwrap();
    let row = |freq, r2, status| SweepRow {
        freq,
        k: 1e6,
        c: 100.0,
        r2,
        wall_s: 1.0,
        cells: 16,
        steps: 10,
        last_change: [0.01, 0.2],
        regions: "rubber 1->1, fluid 1->2".into(),
        numerical_share: 0.25,
        status,
    };
    eulerbush::output::write_kc(
        &dir,
        &[
            row(200.0, 0.99, RowStatus::Ok),
            row(300.0, 0.5, RowStatus::PoorFit),
            row(350.0, 0.99, RowStatus::Unsettled),
            row(
                400.0,
                f64::NAN,
                RowStatus::Failed("solver: diverged, at t = 1".into()),
            ),
        ],
    )
    .unwrap();
    let (head, rows) = read_csv(&dir.join("kc.csv"));
    assert_eq!(rows.len(), 4);
    assert!(rows.iter().all(|r| r.len() == head.len()), "{rows:?}");
    let st = head.iter().position(|h| h == "status").unwrap();
    let rg = head.iter().position(|h| h == "regions").unwrap();
    assert_eq!(rows[0][rg], "rubber 1->1; fluid 1->2");
    assert_eq!(rows[0][st], "ok");
    assert!(rows[1][st].starts_with("poor-fit"));
    assert!(rows[2][st].starts_with("unsettled"));
    assert!(rows[3][st].starts_with("error: solver: diverged; at t = 1"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `Name -> (components, values)` of every DataArray of a VTK XML file.
fn data_arrays(text: &str) -> HashMap<String, (usize, Vec<f64>)> {
    use quick_xml::events::Event;
    let mut r = quick_xml::Reader::from_str(text);
    let mut out = HashMap::new();
    let mut cur: Option<(String, usize)> = None;
    loop {
        match r.read_event().unwrap() {
            Event::Start(e) if e.name().as_ref() == b"DataArray" => {
                let mut name = String::new();
                let mut comps = 1;
                for a in e.attributes() {
                    let a = a.unwrap();
                    let v = String::from_utf8_lossy(&a.value).into_owned();
                    match a.key.as_ref() {
                        b"Name" => name = v,
                        b"NumberOfComponents" => comps = v.parse().unwrap(),
                        _ => {}
                    }
                }
                cur = Some((name, comps));
            }
            Event::Text(t) => {
                if let Some((name, comps)) = cur.take() {
                    let vals = String::from_utf8_lossy(&t)
                        .split_whitespace()
                        .map(|x| x.parse::<f64>().unwrap())
                        .collect();
                    out.insert(name, (comps, vals));
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    out
}

/// A VTK series of a short run: the .pvd lists every file written, in time order, one
/// every N steps and the last state; the last file holds the final state bit for bit
/// (pressure, velocity at the points, the fractions summing to one, B, von Mises).
#[test]
fn vtk_series_holds_the_state_bit_for_bit() {
    let dir = tmp("vtk");
    let sc = Scene::load(
        "bush-model1",
        &["grid.cells=24".into(), "time.end=1.0e-4".into()],
    )
    .unwrap();
    let mut sim = Simulation::new(&sc).unwrap();
    let mut vs = VtkSeries::new(&dir, "bush", 7, sc.end_time()).unwrap();
    let o = sim
        .run_observed(&mut |_, _| {}, Some(&mut vs as &mut dyn Observer))
        .unwrap();
    let steps = o.steps;
    let expect = (steps / 7 + 1 + u64::from(!steps.is_multiple_of(7))) as usize;
    assert_eq!(vs.entries().len(), expect, "{steps} steps");
    // the pvd
    let pvd = std::fs::read_to_string(vs.pvd_path()).unwrap();
    let files: Vec<&str> = pvd
        .split("file=\"")
        .skip(1)
        .map(|s| s.split('"').next().unwrap())
        .collect();
    assert_eq!(files.len(), expect);
    let times: Vec<f64> = pvd
        .split("timestep=\"")
        .skip(1)
        .map(|s| s.split('"').next().unwrap().parse().unwrap())
        .collect();
    assert!(times.windows(2).all(|w| w[1] > w[0]) && times[0] == 0.0);
    assert_eq!(*times.last().unwrap(), sim.time());
    for f in &files {
        assert!(dir.join(f).is_file());
    }
    // the last file against the final state
    let fr = sim.frame();
    let text = std::fs::read_to_string(dir.join(files.last().unwrap())).unwrap();
    let arr = data_arrays(&text);
    let nc = 24 * 24;
    assert_eq!(arr["pressure"], (1, fr.pressure.clone()));
    assert_eq!(arr["TimeValue"].1, vec![sim.time()]);
    let (c3, v) = &arr["velocity"];
    assert_eq!((*c3, v.len()), (3, 25 * 25 * 3));
    for p in 0..25 * 25 {
        for k in 0..2 {
            assert_eq!(v[3 * p + k], fr.velocity[k][p]);
        }
        assert_eq!(v[3 * p + 2], 0.0);
    }
    let names = ["shaft", "housing", "rubber", "fluid"];
    for c in 0..nc {
        let s: f64 = names
            .iter()
            .map(|n| arr[&format!("fraction_{n}")].1[c])
            .sum();
        assert!((s - 1.0).abs() < 1e-12, "cell {c}: {s}");
    }
    assert_eq!(arr["fraction_fluid"].1, fr.fraction("fluid").unwrap());
    let (c9, b) = &arr["B_rubber"];
    assert_eq!((*c9, b.len()), (9, 9 * nc));
    for c in 0..nc {
        let t = &b[9 * c..9 * c + 9];
        assert_eq!((t[1], t[2], t[5]), (t[3], t[6], t[7]), "symmetric");
        assert_eq!(t[0], fr.b.as_ref().unwrap().1[c][0]);
    }
    assert_eq!(arr["von_mises"].1, fr.von_mises);
    // something moved: the final state is not the initial one
    assert!(fr.von_mises.iter().any(|&s| s > 0.0));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_writes_a_vtk_series_from_the_command_line() {
    let out = tmp("vtkcli");
    let o = Command::new(env!("CARGO_BIN_EXE_eulerbush"))
        .args([
            "run",
            "annulus-elastic",
            "--set",
            "grid.cells=16",
            "--set",
            "time.end=2e-5",
            "--vtk",
            "5",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let pvd = std::fs::read_to_string(out.join("vtk/annulus-elastic.pvd")).unwrap();
    assert!(pvd.matches("<DataSet").count() >= 2);
    let o = Command::new(env!("CARGO_BIN_EXE_eulerbush"))
        .args(["run", "annulus-elastic", "--vtk", "0", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--vtk"));
    let _ = std::fs::remove_dir_all(&out);
}
