//! The tables and the K(f)/C(f) figure of docs/bush.md from the sweeps of
//! `scripts/bush_study.sh`:
//!
//!     cargo run --release --example bush_report -- out/bush-study docs/bush
//!
//! Reads STUDY/<tag>-<cells>/kc.csv for the tags model1, model2 and solid, prints markdown
//! (K and C per frequency and resolution, the error estimated from the three resolutions,
//! run times, the numerical share of C) and draws OUT/kc_resolutions.png.

use eulerbush::output::plot::{kc_curves, KcSeries};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone)]
struct Row {
    f: f64,
    k: f64,
    c: f64,
    r2: f64,
    wall: f64,
    dk: f64,
    dc: f64,
    status: String,
}

fn read(path: &Path) -> Option<Vec<Row>> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next()?.split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n);
    let (kc, cc) = (col("K_last_change_rel"), col("C_last_change_rel"));
    let st = col("status");
    Some(
        lines
            .map(|l| {
                let v: Vec<&str> = l.split(',').collect();
                let num = |i: usize| v[i].parse::<f64>().unwrap_or(f64::NAN);
                Row {
                    f: num(0),
                    k: num(1),
                    c: num(2),
                    r2: num(3),
                    wall: num(4),
                    dk: kc.map_or(f64::NAN, num),
                    dc: cc.map_or(f64::NAN, num),
                    status: st.and_then(|i| v.get(i)).map_or(String::new(), |x| {
                        x.split('(').next().unwrap_or("").to_string()
                    }),
                }
            })
            .collect(),
    )
}

/// Richardson from three resolutions n1 < n2 < n3 (h ~ 1/n): observed order and the
/// extrapolated value, when the three are monotone; else None.
fn richardson(n: [f64; 3], v: [f64; 3]) -> Option<(f64, f64)> {
    let (d1, d2) = (v[1] - v[0], v[2] - v[1]);
    if d1 * d2 <= 0.0 {
        return None;
    }
    let h = n.map(|x| 1.0 / x);
    let ratio = d1 / d2;
    // solve (h1^p - h2^p) / (h2^p - h3^p) = ratio for p by bisection on [0.05, 8]
    let g = |p: f64| (h[0].powf(p) - h[1].powf(p)) / (h[1].powf(p) - h[2].powf(p)) - ratio;
    let (mut a, mut b) = (0.05, 8.0);
    if g(a) * g(b) > 0.0 {
        return None;
    }
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if g(a) * g(m) <= 0.0 {
            b = m;
        } else {
            a = m;
        }
    }
    let p = 0.5 * (a + b);
    // v = v_inf + A h^p through the two finest
    let amp = d2 / (h[2].powf(p) - h[1].powf(p));
    Some((p, v[2] - amp * h[2].powf(p)))
}

/// Least-squares K, C of each whole period after the first, from a history.csv (rows at
/// their own instants; each row weighted by the interval to the next).
fn period_fits(path: &Path, f: f64) -> Option<Vec<(usize, f64, f64)>> {
    let text = std::fs::read_to_string(path).ok()?;
    let rows: Vec<[f64; 7]> = text
        .lines()
        .skip(1)
        .filter_map(|l| {
            let v: Vec<f64> = l.split(',').filter_map(|x| x.parse().ok()).collect();
            (v.len() >= 7).then(|| [v[0], v[1], v[2], v[3], v[4], v[5], v[6]])
        })
        .collect();
    let t_end = rows.last()?[0];
    let per = 1.0 / f;
    let mut out = vec![];
    let mut p = 1;
    while (p as f64 + 1.0) * per <= t_end + per / 64.0 {
        let (a, b) = (p as f64 * per, (p as f64 + 1.0) * per);
        let mut s = eulerbush::identify::FitSums::default();
        for w in rows.windows(2) {
            if w[0][0] >= a - 1e-12 * per && w[0][0] < b - 1e-9 * per {
                s.add(w[0][1], w[0][3], w[0][5], w[1][0] - w[0][0]);
            }
        }
        if let Some(fit) = s.solve() {
            out.push((p + 1, fit.k, fit.c));
        }
        p += 1;
    }
    Some(out)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let study = PathBuf::from(args.get(1).map_or("out/bush-study", |s| s.as_str()));
    let out = PathBuf::from(args.get(2).map_or("docs/bush", |s| s.as_str()));
    let _ = std::fs::create_dir_all(&out);
    let mut data: BTreeMap<(String, usize), Vec<Row>> = BTreeMap::new();
    for e in std::fs::read_dir(&study)
        .expect("study directory")
        .flatten()
    {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some((tag, cells)) = name.rsplit_once('-') else {
            continue;
        };
        let Ok(cells) = cells.parse::<usize>() else {
            continue;
        };
        if let Some(rows) = read(&e.path().join("kc.csv")) {
            data.insert((tag.to_string(), cells), rows);
        }
    }
    let mut series = vec![];
    for tag in ["model1", "model2", "solid"] {
        let runs: Vec<(usize, &Vec<Row>)> = data
            .iter()
            .filter(|((t, _), _)| t == tag)
            .map(|((_, c), r)| (*c, r))
            .collect();
        if runs.is_empty() {
            continue;
        }
        println!("\n### {tag}\n");
        println!("| cells | f (Hz) | K (N/m) | C (N s/m) | loss factor | r2 | K, C change, last period | status | wall (s) |");
        println!("|---|---|---|---|---|---|---|---|---|");
        for (cells, rows) in &runs {
            for r in rows.iter() {
                let eta = r.c * 2.0 * std::f64::consts::PI * r.f / r.k;
                println!(
                    "| {cells} | {} | {:.4e} | {:.4e} | {:.4} | {:.4} | {:.1} %, {:.1} % | {} | {:.0} |",
                    r.f,
                    r.k,
                    r.c,
                    eta,
                    r.r2,
                    100.0 * r.dk,
                    100.0 * r.dc,
                    r.status,
                    r.wall
                );
            }
            series.push(KcSeries {
                label: format!("{tag}, {cells} cells"),
                points: rows.iter().map(|r| (r.f, r.k, r.c, r.r2 >= 0.9)).collect(),
            });
        }
        if runs.len() >= 3 {
            let last3 = &runs[runs.len() - 3..];
            let n = [last3[0].0, last3[1].0, last3[2].0].map(|c| c as f64);
            println!(
                "\nError estimate from {} / {} / {} cells (Richardson where the three are monotone; otherwise the change between the two finest):\n",
                n[0], n[1], n[2]
            );
            println!("| f (Hz) | K finest | K error | K first-order fit | C finest | C error | C first-order fit |");
            println!("|---|---|---|---|---|---|---|");
            for (i, r) in last3[2].1.iter().enumerate() {
                let est = |pick: fn(&Row) -> f64| {
                    let v = [
                        pick(&last3[0].1[i]),
                        pick(&last3[1].1[i]),
                        pick(&last3[2].1[i]),
                    ];
                    match richardson(n, v) {
                        Some((p, inf)) => format!(
                            "{:+.1} % (order {:.2}, extrapolated {:.4e})",
                            100.0 * (v[2] - inf) / inf,
                            p,
                            inf
                        ),
                        None => format!(
                            "not monotone; {:+.1} % from the next coarser",
                            100.0 * (v[2] - v[1]) / v[2]
                        ),
                    }
                };
                // least squares v = v_inf + a / N through all three: v_inf, the finest's
                // error against it, and the largest residual (how well first order fits)
                let first = |pick: fn(&Row) -> f64| {
                    let v = [
                        pick(&last3[0].1[i]),
                        pick(&last3[1].1[i]),
                        pick(&last3[2].1[i]),
                    ];
                    let h = n.map(|x| 1.0 / x);
                    let (mh, mv) = (h.iter().sum::<f64>() / 3.0, v.iter().sum::<f64>() / 3.0);
                    let sxy: f64 = (0..3).map(|j| (h[j] - mh) * (v[j] - mv)).sum();
                    let sxx: f64 = (0..3).map(|j| (h[j] - mh).powi(2)).sum();
                    let a = sxy / sxx;
                    let inf = mv - a * mh;
                    let res = (0..3)
                        .map(|j| (v[j] - inf - a * h[j]).abs() / v[2].abs())
                        .fold(0.0, f64::max);
                    format!(
                        "{:.4e}: finest {:+.1} %, residual {:.1} %",
                        inf,
                        100.0 * (v[2] - inf) / inf,
                        100.0 * res
                    )
                };
                println!(
                    "| {} | {:.4e} | {} | {} | {:.4e} | {} | {} |",
                    r.f,
                    r.k,
                    est(|r| r.k),
                    first(|r| r.k),
                    r.c,
                    est(|r| r.c),
                    first(|r| r.c)
                );
            }
        }
    }
    // how the fit settles: each period alone, from the history (every period after the
    // first, the skipped ones too)
    println!("\n### K and C of each period alone (from history.csv)\n");
    println!("| run | f (Hz) | period: K (N/m), C (N s/m) |");
    println!("|---|---|---|");
    for ((tag, cells), rows) in &data {
        for r in rows {
            let h = study.join(format!("{tag}-{cells}/f{}/history.csv", r.f));
            let Some(per) = period_fits(&h, r.f) else {
                continue;
            };
            let cells_txt: Vec<String> = per
                .iter()
                .map(|(p, k, c)| format!("{p}: {k:.3e}, {c:.3e}"))
                .collect();
            println!("| {tag} {cells} | {} | {} |", r.f, cells_txt.join("; "));
        }
    }
    // the numerical share of C: the all-rubber bush at the same cells and frequency
    println!("\n### Numerical share of C (all-rubber bush's C / hydro bush's C)\n");
    println!("| model | cells | f (Hz) | C hydro | C all rubber | share |");
    println!("|---|---|---|---|---|---|");
    for tag in ["model1", "model2"] {
        for ((t, cells), rows) in data.iter().filter(|((t, _), _)| t == tag) {
            if let Some(solid) = data.get(&("solid".to_string(), *cells)) {
                for (r, s) in rows.iter().zip(solid) {
                    println!(
                        "| {t} | {cells} | {} | {:.4e} | {:.4e} | {:.0} % |",
                        r.f,
                        r.c,
                        s.c,
                        100.0 * s.c / r.c
                    );
                }
            }
        }
    }
    let png = out.join("kc_resolutions.png");
    let series: Vec<KcSeries> = series
        .into_iter()
        .filter(|s| !s.label.starts_with("solid"))
        .collect();
    if !series.is_empty() {
        kc_curves(
            &png,
            "K and C of the hydro bushes against frequency, three resolutions each",
            &series,
        )
        .expect("plot");
        eprintln!("wrote {}", png.display());
    }
}
