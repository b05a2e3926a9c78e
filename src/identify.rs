//! Least-squares identification of F = -(K x + C v) (paper Eq. 15, with the force the bush
//! exerts on the shaft, so that K > 0), time-weighted over the samples given.

use serde::Serialize;

/// Running sums of a time-weighted least-squares fit of y = K x + C v, y = -F.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FitSums {
    w: f64,
    xx: f64,
    xv: f64,
    vv: f64,
    xy: f64,
    vy: f64,
    y: f64,
    yy: f64,
}

/// Result of a fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fit {
    /// Stiffness (N/m).
    pub k: f64,
    /// Damping (N s/m).
    pub c: f64,
    /// Coefficient of determination of the fit.
    pub r2: f64,
}

impl FitSums {
    /// Adds a sample (displacement, velocity, force on the shaft) with weight w (its time span).
    pub fn add(&mut self, x: f64, v: f64, f: f64, w: f64) {
        let y = -f;
        self.w += w;
        self.xx += w * x * x;
        self.xv += w * x * v;
        self.vv += w * v * v;
        self.xy += w * x * y;
        self.vy += w * v * y;
        self.y += w * y;
        self.yy += w * y * y;
    }

    /// Multiplies every sum by `factor` (exponential forgetting: the older samples weigh
    /// less).
    pub fn decay(&mut self, factor: f64) {
        for s in [
            &mut self.w,
            &mut self.xx,
            &mut self.xv,
            &mut self.vv,
            &mut self.xy,
            &mut self.vy,
            &mut self.y,
            &mut self.yy,
        ] {
            *s *= factor;
        }
    }

    /// Total weight (time) of the samples.
    pub fn weight(&self) -> f64 {
        self.w
    }

    /// How far x and v are from collinear: 1 - (x.v)^2 / (|x|^2 |v|^2), 0 when the data
    /// cannot tell K from C (no motion, or a motion along one line of the x-v plane).
    pub fn independence(&self) -> f64 {
        let d = self.xx * self.vv;
        if d > 0.0 {
            1.0 - self.xv * self.xv / d
        } else {
            0.0
        }
    }

    /// Solves the normal equations; None if there is no data or the design is singular.
    pub fn solve(&self) -> Option<Fit> {
        let det = self.xx * self.vv - self.xv * self.xv;
        if self.w <= 0.0 || det.abs() <= 1e-300 || !det.is_finite() {
            return None;
        }
        let k = (self.xy * self.vv - self.vy * self.xv) / det;
        let c = (self.vy * self.xx - self.xy * self.xv) / det;
        // residual sum of squares: sum (y - Kx - Cv)^2
        let ss_res = self.yy - 2.0 * (k * self.xy + c * self.vy)
            + k * k * self.xx
            + 2.0 * k * c * self.xv
            + c * c * self.vv;
        let mean = self.y / self.w;
        let ss_tot = self.yy - self.w * mean * mean;
        let r2 = if ss_tot > 0.0 {
            1.0 - ss_res.max(0.0) / ss_tot
        } else {
            0.0
        };
        Some(Fit { k, c, r2 })
    }
}

/// A fit below this r2 is flagged as poor in sweeps: K x + C v then misses more than a
/// tenth of the force's variance, so the bush is far from linear viscoelastic (or the run
/// did not reach a periodic state) and K and C describe it badly.
pub const POOR_FIT_R2: f64 = 0.9;

impl Fit {
    /// Loss angle (degrees) at drive frequency `freq`: atan(C w / K), between the force
    /// and the displacement.
    pub fn loss_angle_deg(&self, freq: f64) -> f64 {
        (self.c * 2.0 * std::f64::consts::PI * freq)
            .atan2(self.k)
            .to_degrees()
    }

    /// Loss factor C w / K at frequency `freq`.
    pub fn loss_factor(&self, freq: f64) -> f64 {
        self.c * 2.0 * std::f64::consts::PI * freq / self.k
    }

    /// Whether the fit is good enough to quote (r2 >= [`POOR_FIT_R2`]).
    pub fn trusted(&self) -> bool {
        self.r2 >= POOR_FIT_R2
    }
}

/// Two fits over successive periods that differ by more than this share of K (or
/// [`UNSETTLED_C`] of C) say the run has not reached a periodic state.
pub const UNSETTLED_K: f64 = 0.02;
/// See [`UNSETTLED_K`].
pub const UNSETTLED_C: f64 = 0.10;

/// Relative change of K and C between the last two period fits, against the whole
/// window's fit: (|K_n - K_n-1| / |K|, |C_n - C_n-1| / |C|). None with fewer than two.
pub fn last_change(whole: &Fit, periods: &[(u32, Fit)]) -> Option<(f64, f64)> {
    let n = periods.len();
    if n < 2 {
        return None;
    }
    let (a, b) = (periods[n - 2].1, periods[n - 1].1);
    Some((
        (b.k - a.k).abs() / whole.k.abs(),
        (b.c - a.c).abs() / whole.c.abs(),
    ))
}

/// Fits samples given as slices.
pub fn fit(x: &[f64], v: &[f64], f: &[f64], w: &[f64]) -> Option<Fit> {
    let mut s = FitSums::default();
    for i in 0..x.len() {
        s.add(x[i], v[i], f[i], w[i]);
    }
    s.solve()
}

/// Which deformable materials of a run changed their number of face-connected regions,
/// as `name a->b` joined by `; ` (None if none did).
pub fn regions_changed(o: &crate::Outputs) -> Option<String> {
    let changed: Vec<String> = o
        .regions_initial
        .iter()
        .zip(&o.regions)
        .zip(&o.material_names)
        .filter(|((a, b), _)| a != b)
        .map(|((a, b), name)| format!("{name} {a}->{b}"))
        .collect();
    (!changed.is_empty()).then(|| changed.join("; "))
}

/// Each deformable material's regions at the start and the end, `rubber 1->1; fluid 9->9`.
pub fn regions_text(o: &crate::Outputs) -> String {
    o.material_names
        .iter()
        .zip(o.regions_initial.iter().zip(&o.regions))
        .map(|(n, (a, b))| format!("{n} {a}->{b}"))
        .collect::<Vec<_>>()
        .join("; ")
}

/// What a frequency sweep runs: every scene at every frequency.
#[derive(Debug, Clone)]
pub struct SweepSpec {
    /// Scenes (preset names or TOML paths).
    pub scenes: Vec<String>,
    /// Drive frequencies (Hz).
    pub freqs: Vec<f64>,
    /// `--set` overrides applied to every scene.
    pub sets: Vec<String>,
    /// Periods per run (None: the scene's).
    pub periods: Option<f64>,
    /// Output directory.
    pub out: std::path::PathBuf,
    /// Runs side by side.
    pub jobs: usize,
    /// Kernel threads per run.
    pub threads: usize,
    /// Draw the pictures (loops, K(f) and C(f), flow at four phases).
    pub pictures: bool,
}

/// What a sweep tells its caller as it goes.
#[derive(Debug, Clone)]
pub enum SweepEvent {
    /// Run `job` has started (its label).
    Started(String),
    /// Run `job` is at time t of t_end.
    Progress(f64, f64),
    /// Run `job` has finished with this row.
    Done(crate::output::SweepRow),
}

/// The results of a sweep: per scene its name, directory and rows (in frequency order).
#[derive(Debug, Clone)]
pub struct SweepReport {
    /// (scene name, directory, rows).
    pub scenes: Vec<(String, std::path::PathBuf, Vec<crate::output::SweepRow>)>,
    /// Pictures written.
    pub pictures: Vec<std::path::PathBuf>,
}

impl SweepReport {
    /// Rows, over all scenes, whose status satisfies `pred`.
    pub fn count(&self, pred: impl Fn(&crate::output::RowStatus) -> bool) -> usize {
        self.scenes
            .iter()
            .flat_map(|s| s.2.iter())
            .filter(|r| pred(&r.status))
            .count()
    }

    /// Rows that failed.
    pub fn failures(&self) -> usize {
        self.count(|s| matches!(s, crate::output::RowStatus::Failed(_)))
    }
}

/// Runs a sweep: every (scene, frequency) as one run, `jobs` of them side by side. Each
/// run writes `f<FREQ>/history.csv`, `summary.json` and (with pictures) `flow.png` under
/// its scene's directory (OUT with one scene, `OUT/<scene name>` with several); each scene
/// gets `kc.csv` and `loops.png` and `kc.png`; with several scenes OUT/kc.png compares
/// them. Every scene is loaded and checked before anything runs. A run that fails is a
/// row with status `error`, and the others go on.
pub fn sweep(
    spec: &SweepSpec,
    events: &(dyn Fn(usize, SweepEvent) + Sync),
) -> crate::Result<SweepReport> {
    use crate::output::{self, frame::AtTimes, plot, RowStatus, SweepRow};
    use crate::{Error, Scene, Simulation};
    if spec.scenes.is_empty() {
        return Err(Error::Invalid("sweep: expected at least one scene".into()));
    }
    if spec.freqs.is_empty() {
        return Err(Error::Invalid(
            "sweep --freq: expected at least one frequency".into(),
        ));
    }
    for &f in &spec.freqs {
        if !(f.is_finite() && f > 0.0) {
            return Err(Error::Invalid(format!(
                "sweep --freq: {f} is not a positive frequency in Hz"
            )));
        }
    }
    if let Some(p) = spec.periods {
        if !(p.is_finite() && p >= 2.0) {
            return Err(Error::Invalid(format!(
                "sweep --periods: expected at least 2 (K and C are fitted over the periods after the first), got {p}"
            )));
        }
    }
    // load everything first: bad input is refused before any run starts
    let mut jobs: Vec<(usize, f64, Scene)> = vec![];
    let mut names: Vec<String> = vec![];
    for (si, sc) in spec.scenes.iter().enumerate() {
        for &f in &spec.freqs {
            let mut sets = spec.sets.clone();
            sets.push(format!("drive.frequency={f}"));
            if let Some(p) = spec.periods {
                sets.push(format!("drive.periods={p}"));
            }
            let scene = Scene::load(sc, &sets)?;
            if scene.drive.is_none() {
                return Err(Error::scene(
                    &scene.name,
                    "drive",
                    "a sweep needs a drive (amplitude, frequency)",
                ));
            }
            if names.len() == si {
                names.push(scene.name.clone());
            }
            jobs.push((si, f, scene));
        }
    }
    let dirs: Vec<std::path::PathBuf> = names
        .iter()
        .map(|n| {
            if names.len() == 1 {
                spec.out.clone()
            } else {
                spec.out.join(n)
            }
        })
        .collect();
    let fdir = |si: usize, f: f64| dirs[si].join(format!("f{f}"));
    // longest first, so the workers finish together: steps scale with cells / frequency
    // (the time step is set by the mesh), work per step with cells^dimension
    let cost = |sc: &Scene| {
        let cells = crate::scene::validate::resolve_grid(&sc.name, sc.dimension as usize, &sc.grid)
            .map_or(1.0, |g| g.cells_longest() as f64);
        cells.powi(sc.dimension as i32 + 1) * sc.end_time()
    };
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by(|&a, &b| cost(&jobs[b].2).total_cmp(&cost(&jobs[a].2)));
    let results = crate::par::run_jobs(jobs.len(), spec.jobs, spec.threads, |q| {
        let j = order[q];
        let (si, f, scene) = &jobs[j];
        events(j, SweepEvent::Started(format!("{} {f} Hz", names[*si])));
        let t0 = std::time::Instant::now();
        let dir = fdir(*si, *f);
        let run = || -> crate::Result<(crate::Outputs, Vec<output::frame::Frame>)> {
            let mut sim = Simulation::new(scene)?;
            let mut at = AtTimes::last_period_quarters(scene.end_time(), *f);
            let obs: Option<&mut dyn output::frame::Observer> =
                if spec.pictures { Some(&mut at) } else { None };
            let r = sim.run_observed(&mut |t, te| events(j, SweepEvent::Progress(t, te)), obs);
            let o = output::write_run(&dir, scene, r)?;
            Ok((o, at.frames))
        };
        let r = run();
        let wall = t0.elapsed().as_secs_f64();
        let row = match &r {
            Ok((o, _)) => match o.fit {
                Some(fit) => {
                    let ch = last_change(&fit, &o.period_fits);
                    let unsettled = ch.is_some_and(|(dk, dc)| dk > UNSETTLED_K || dc > UNSETTLED_C);
                    SweepRow {
                        freq: *f,
                        k: fit.k,
                        c: fit.c,
                        r2: fit.r2,
                        wall_s: o.wall_s,
                        cells: o.cells,
                        steps: o.steps,
                        last_change: ch.map_or([f64::NAN; 2], |(a, b)| [a, b]),
                        regions: regions_text(o),
                        numerical_share: o.numerical_share_of_c(),
                        status: if !fit.trusted() {
                            RowStatus::PoorFit
                        } else if let Some(m) = regions_changed(o) {
                            RowStatus::RegionsChanged(m)
                        } else if unsettled {
                            RowStatus::Unsettled
                        } else {
                            RowStatus::Ok
                        },
                    }
                }
                None => SweepRow {
                    freq: *f,
                    k: f64::NAN,
                    c: f64::NAN,
                    r2: f64::NAN,
                    wall_s: o.wall_s,
                    cells: o.cells,
                    steps: o.steps,
                    last_change: [f64::NAN; 2],
                    regions: regions_text(o),
                    numerical_share: f64::NAN,
                    status: RowStatus::Failed(
                        "no K/C fit (needs a whole period after the drive.skip_periods left out)"
                            .into(),
                    ),
                },
            },
            Err(e) => SweepRow {
                freq: *f,
                k: f64::NAN,
                c: f64::NAN,
                r2: f64::NAN,
                wall_s: wall,
                cells: match e {
                    Error::RunFailed { partial, .. } => partial.cells,
                    _ => 0,
                },
                steps: match e {
                    Error::RunFailed { partial, .. } => partial.steps,
                    _ => 0,
                },
                last_change: [f64::NAN; 2],
                regions: String::new(),
                numerical_share: f64::NAN,
                status: RowStatus::Failed(e.to_string()),
            },
        };
        events(j, SweepEvent::Done(row.clone()));
        (row, r.ok())
    })
    .map_err(Error::Invalid)?;
    // back to job order
    let mut slots: Vec<Option<_>> = (0..jobs.len()).map(|_| None).collect();
    for (q, r) in results.into_iter().enumerate() {
        slots[order[q]] = Some(r);
    }
    let results: Vec<_> = slots.into_iter().flatten().collect();
    let mut report = SweepReport {
        scenes: vec![],
        pictures: vec![],
    };
    let mut kc_series = vec![];
    let mut results = results.into_iter();
    for (si, name) in names.iter().enumerate() {
        let dir = &dirs[si];
        output::ensure_dir(dir)?;
        let mine: Vec<_> = (&mut results).take(spec.freqs.len()).collect();
        let rows: Vec<SweepRow> = mine.iter().map(|(r, _)| r.clone()).collect();
        output::write_kc(dir, &rows)?;
        if spec.pictures {
            let scene = &jobs[si * spec.freqs.len()].2;
            let dirv = scene.drive.as_ref().map_or([1.0, 0.0], |d| {
                let n = d.direction[0].hypot(d.direction[1]).max(1e-300);
                [d.direction[0] / n, d.direction[1] / n]
            });
            let mut loops = vec![];
            for (j, (row, res)) in mine.iter().enumerate() {
                let Some((o, frames)) = res else { continue };
                let f = spec.freqs[j];
                let skip = jobs[si * spec.freqs.len() + j]
                    .2
                    .drive
                    .as_ref()
                    .map_or(1, |d| d.skip_periods);
                let t_fit = f64::from(skip) / f;
                loops.push(plot::Loop {
                    label: format!(
                        "{f} Hz: K = {:.3e} N/m, C = {:.3e} N s/m, r2 = {:.3}",
                        row.k, row.c, row.r2
                    ),
                    points: o
                        .history
                        .iter()
                        .filter(|s| s.t >= t_fit * (1.0 - 1e-9))
                        .map(|s| {
                            (
                                1e3 * (s.x[0] * dirv[0] + s.x[1] * dirv[1]),
                                -1e-3 * (s.f[0] * dirv[0] + s.f[1] * dirv[1]),
                            )
                        })
                        .collect(),
                });
                if frames.len() == 4 {
                    let labelled: Vec<(String, output::frame::Frame)> = frames
                        .iter()
                        .enumerate()
                        .map(|(k, fr)| {
                            (
                                format!(
                                    "phase {} deg: t = {:.3} ms, x = {:+.2} mm, v = {:+.2} m/s",
                                    90 * k,
                                    fr.time * 1e3,
                                    fr.shaft_x[0] * 1e3,
                                    fr.shaft_v[0]
                                ),
                                fr.clone(),
                            )
                        })
                        .collect();
                    let p = fdir(si, f).join("flow.png");
                    plot::flow_panels(
                        &p,
                        &format!("{name}, {f} Hz: material map and velocity streamlines over the last period"),
                        &labelled,
                    )?;
                    report.pictures.push(p);
                }
            }
            if !loops.is_empty() {
                let p = dir.join("loops.png");
                plot::loops(
                    &p,
                    &format!("{name}: force-displacement loops (the fitted periods)"),
                    "bush force K x + C v = -force (kN)",
                    &loops,
                )?;
                report.pictures.push(p);
            }
            let series = plot::KcSeries {
                label: name.clone(),
                points: rows
                    .iter()
                    .filter(|r| r.k.is_finite() && r.c.is_finite())
                    .map(|r| (r.freq, r.k, r.c, r.status == RowStatus::Ok))
                    .collect(),
            };
            if !series.points.is_empty() {
                let p = dir.join("kc.png");
                plot::kc_curves(
                    &p,
                    &format!("{name}: K and C against frequency"),
                    std::slice::from_ref(&series),
                )?;
                report.pictures.push(p);
                kc_series.push(series);
            }
        }
        report.scenes.push((name.clone(), dir.clone(), rows));
    }
    if spec.pictures && names.len() > 1 && !kc_series.is_empty() {
        let p = spec.out.join("kc.png");
        plot::kc_curves(&p, "K and C against frequency", &kc_series)?;
        report.pictures.push(p);
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_k_and_c_from_an_ellipse() {
        let (k, c, om) = (3.0e6, 250.0, 2.0 * std::f64::consts::PI * 300.0);
        let n = 1000;
        let dt = 1.0 / 300.0 / n as f64;
        let mut s = FitSums::default();
        for i in 0..n {
            let t = i as f64 * dt;
            let x = 1e-3 * (om * t).sin();
            let v = 1e-3 * om * (om * t).cos();
            s.add(x, v, -(k * x + c * v), dt);
        }
        let f = s.solve().unwrap();
        assert!((f.k - k).abs() < 1e-6 * k);
        assert!((f.c - c).abs() < 1e-6 * c);
        assert!((f.r2 - 1.0).abs() < 1e-9);
        // tan(loss angle) = C w / K
        let tan = (f.loss_angle_deg(300.0).to_radians()).tan();
        assert!((tan - c * om / k).abs() < 1e-9 * tan);
        assert!((f.loss_factor(300.0) - c * om / k).abs() < 1e-9 * tan);
        assert!(f.trusted());
    }

    #[test]
    fn a_force_that_is_not_k_x_plus_c_v_gives_a_poor_fit() {
        // a force at twice the drive frequency: orthogonal to x and v over a period
        let om = 2.0 * std::f64::consts::PI * 200.0;
        let n = 2000;
        let dt = 1.0 / 200.0 / n as f64;
        let mut s = FitSums::default();
        for i in 0..n {
            let t = i as f64 * dt;
            let x = 1e-3 * (om * t).sin();
            let v = 1e-3 * om * (om * t).cos();
            s.add(x, v, -(1e6 * x) + 5e3 * (2.0 * om * t).cos(), dt);
        }
        let f = s.solve().unwrap();
        assert!(f.r2 < POOR_FIT_R2 && !f.trusted(), "{}", f.r2);
    }
}
