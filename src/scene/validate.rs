//! Physical and numerical validation of a typed scene. Every refusal names the key.

use super::schema::*;
use crate::error::{Error, Result};

/// The mesh a grid spec resolves to: cells, spacing and lower corner per axis.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedGrid {
    /// Cells per axis.
    pub n: Vec<usize>,
    /// Spacing per axis (m).
    pub h: Vec<f64>,
    /// Lower corner (m).
    pub min: Vec<f64>,
}

impl ResolvedGrid {
    /// Cells along the longest side (the `cells` of summary.json).
    pub fn cells_longest(&self) -> usize {
        let mut best = 0;
        let mut len = 0.0;
        for (k, &n) in self.n.iter().enumerate() {
            let l = n as f64 * self.h[k];
            if l > len * (1.0 + 1e-12) {
                len = l;
                best = n;
            }
        }
        best
    }
}

/// Resolves `grid` for the given dimension; a 2D box in a 3D scene becomes a z slab of
/// `cells_z` cubic cells.
pub fn resolve_grid(source: &str, dim: usize, g: &GridSpec) -> Result<ResolvedGrid> {
    let nbox = g.min.len();
    if g.max.len() != nbox || !(nbox == 2 || (nbox == 3 && dim == 3)) {
        return Err(Error::scene(
            source,
            "grid.min",
            format!(
                "expected grid.min and grid.max with {} entries each (x, y{}), got {} and {}",
                if dim == 3 { "2 or 3" } else { "2" },
                if dim == 3 { " [, z]" } else { "" },
                g.min.len(),
                g.max.len()
            ),
        ));
    }
    for k in 0..nbox {
        if g.max[k] <= g.min[k] {
            return Err(Error::scene(
                source,
                "grid.max",
                format!(
                    "grid.max[{k}] = {} must exceed grid.min[{k}] = {}",
                    g.max[k], g.min[k]
                ),
            ));
        }
    }
    let len: Vec<f64> = (0..nbox).map(|k| g.max[k] - g.min[k]).collect();
    let mut n: Vec<usize> = match &g.cells {
        Cells::Longest(c) => {
            if *c < 1 {
                return Err(Error::scene(
                    source,
                    "grid.cells",
                    "expected at least 1 cell",
                ));
            }
            let lmax = len.iter().cloned().fold(0.0, f64::max);
            let h = lmax / *c as f64;
            len.iter()
                .map(|l| ((l / h).round() as usize).max(1))
                .collect()
        }
        Cells::PerAxis(v) => {
            if v.len() != nbox {
                return Err(Error::scene(
                    source,
                    "grid.cells",
                    format!(
                        "expected {nbox} counts (one per axis of grid.min), got {}",
                        v.len()
                    ),
                ));
            }
            if v.iter().any(|&c| c < 1) {
                return Err(Error::scene(
                    source,
                    "grid.cells",
                    "every count must be >= 1",
                ));
            }
            v.iter().map(|&c| c as usize).collect()
        }
    };
    let mut h: Vec<f64> = (0..nbox).map(|k| len[k] / n[k] as f64).collect();
    let mut min = g.min.clone();
    if dim == 3 && nbox == 2 {
        if g.cells_z < 1 {
            return Err(Error::scene(source, "grid.cells_z", "expected at least 1"));
        }
        n.push(g.cells_z as usize);
        h.push(h[0]);
        min.push(0.0);
    }
    Ok(ResolvedGrid { n, h, min })
}

fn pos(source: &str, key: &str, v: f64) -> Result<()> {
    if v > 0.0 {
        Ok(())
    } else {
        Err(Error::scene(
            source,
            key,
            format!("expected a positive number, got {v}"),
        ))
    }
}

fn nonneg(source: &str, key: &str, v: f64) -> Result<()> {
    if v >= 0.0 {
        Ok(())
    } else {
        Err(Error::scene(
            source,
            key,
            format!("expected a number >= 0, got {v}"),
        ))
    }
}

/// Checks a typed scene; the first problem found is returned.
pub fn validate(source: &str, s: &Scene) -> Result<()> {
    if s.dimension != 2 && s.dimension != 3 {
        return Err(Error::scene(
            source,
            "dimension",
            format!("expected 2 (plane strain) or 3, got {}", s.dimension),
        ));
    }
    let dim = s.dimension as usize;
    pos(source, "axial_length", s.axial_length)?;
    let grid = resolve_grid(source, dim, &s.grid)?;

    // boundaries
    let sides = [
        ("boundary.x", &s.boundary.x),
        ("boundary.y", &s.boundary.y),
        ("boundary.z", &s.boundary.z),
        ("boundary.x_min", &s.boundary.x_min),
        ("boundary.x_max", &s.boundary.x_max),
        ("boundary.y_min", &s.boundary.y_min),
        ("boundary.y_max", &s.boundary.y_max),
    ];
    for (key, side) in sides {
        match side {
            None => {}
            Some(SideSpec::Named(n)) if n == "wall" || n == "periodic" => {}
            Some(SideSpec::Named(n)) => {
                return Err(Error::scene(
                    source,
                    key,
                    format!("expected \"wall\", \"periodic\" or a moving_wall table, got \"{n}\""),
                ))
            }
            Some(SideSpec::Moving(m)) => {
                if m.kind != "moving_wall" {
                    return Err(Error::scene(
                        source,
                        &format!("{key}.type"),
                        format!("expected \"moving_wall\", got \"{}\"", m.kind),
                    ));
                }
                if m.velocity.len() != 2 {
                    return Err(Error::scene(
                        source,
                        &format!("{key}.velocity"),
                        "expected two entries [vx, vy]",
                    ));
                }
                nonneg(source, &format!("{key}.frequency"), m.frequency)?;
            }
        }
    }
    let bc = crate::grid::Boundaries::from_spec(&s.boundary, dim);
    for k in 0..dim {
        if bc.periodic[k] != bc.is_periodic_side(k, 0)
            || bc.periodic[k] != bc.is_periodic_side(k, 1)
        {
            return Err(Error::scene(
                source,
                "boundary",
                format!("axis {k}: periodic must be set on both sides"),
            ));
        }
    }

    // materials
    if s.materials.is_empty() {
        return Err(Error::scene(
            source,
            "materials",
            "expected at least one material",
        ));
    }
    for (name, m) in &s.materials {
        let k = format!("materials.{name}");
        pos(source, &format!("{k}.density"), m.density)?;
        match m.model {
            Model::Rigid => {
                if m.shear_modulus.is_some() || m.viscosity.is_some() {
                    return Err(Error::scene(
                        source,
                        &k,
                        "a rigid material takes only `density`",
                    ));
                }
            }
            Model::NeoHookean => {
                let g = m.shear_modulus.ok_or_else(|| {
                    Error::scene(
                        source,
                        &format!("{k}.shear_modulus"),
                        "required for neo-hookean",
                    )
                })?;
                pos(source, &format!("{k}.shear_modulus"), g)?;
                nonneg(
                    source,
                    &format!("{k}.viscosity"),
                    m.viscosity.unwrap_or(0.0),
                )?;
            }
            Model::Newtonian => {
                if m.shear_modulus.is_some() {
                    return Err(Error::scene(
                        source,
                        &format!("{k}.shear_modulus"),
                        "a newtonian fluid has no shear modulus",
                    ));
                }
                let mu = m.viscosity.ok_or_else(|| {
                    Error::scene(source, &format!("{k}.viscosity"), "required for newtonian")
                })?;
                pos(source, &format!("{k}.viscosity"), mu)?;
            }
        }
    }
    let deformable = |key: &str, name: &str| -> Result<()> {
        match s.materials.get(name) {
            None => Err(Error::scene(
                source,
                key,
                format!(
                    "unknown material `{name}`; defined: {}",
                    s.materials.keys().cloned().collect::<Vec<_>>().join(", ")
                ),
            )),
            Some(m) if m.model == Model::Rigid => Err(Error::scene(
                source,
                key,
                format!("material `{name}` is rigid; expected a deformable one (neo-hookean or newtonian)"),
            )),
            _ => Ok(()),
        }
    };
    deformable("background", &s.background)?;
    let mut used = vec![s.background.clone()];
    for (i, r) in s.regions.iter().enumerate() {
        let key = format!("regions[{i}]");
        deformable(&format!("{key}.material"), &r.material)?;
        if !used.contains(&r.material) {
            used.push(r.material.clone());
        }
        validate_shape(source, &format!("{key}.shape"), &r.shape)?;
    }
    if used.len() > 2 {
        return Err(Error::scene(
            source,
            "regions",
            format!(
                "{} deformable materials are painted ({}); at most two are supported: the Youngs/PLIC reconstruction places one plane per cell, between two materials (three would need a nested, multi-material reconstruction)",
                used.len(),
                used.join(", ")
            ),
        ));
    }

    if s.solver.strain == crate::scene::schema::Strain::ReferenceMap {
        // the map is one field of one material, bonded where it meets rigid bodies and
        // continued into the fluids beside it
        let elastic: Vec<&String> = used
            .iter()
            .filter(|m| s.materials.get(m.as_str()).map(|x| x.model) == Some(Model::NeoHookean))
            .collect();
        if elastic.len() != 1 {
            return Err(Error::scene(
                source,
                "solver.strain",
                format!(
                    "\"reference-map\" needs exactly one neo-hookean material (its map is one \
                     field; fluids carry none, and B is carried beside them as with \"b\"); this \
                     scene paints {} of them among {}: take \"b\"",
                    elastic.len(),
                    used.join(", ")
                ),
            ));
        }
        if let Some((key, _)) = sides
            .iter()
            .find(|(_, side)| matches!(side, Some(SideSpec::Moving(_))))
        {
            return Err(Error::scene(
                source,
                key,
                "\"reference-map\" does not take moving walls yet (their nodes' map is \
                 carried with one-sided stencils, not verified): take solver.strain = \"b\"",
            ));
        }
        if s.solver.cut_cell != crate::scene::schema::CutCell::Concentrated {
            return Err(Error::scene(
                source,
                "solver.cut_cell",
                "\"reference-map\" takes the cut-cell rule \"concentrated\" (its cut cells' \
                 gradients are the rubber's own; with \"voigt\" the annulus at 5 mm folded \
                 within a period, and \"edge\" is not built for it)",
            ));
        }
    }

    // time
    let t = &s.time;
    if !(t.safety > 0.0 && t.safety <= 1.0) {
        return Err(Error::scene(
            source,
            "time.safety",
            format!("expected 0 < safety <= 1, got {}", t.safety),
        ));
    }
    pos(source, "time.dt_floor", t.dt_floor)?;
    if let Some(dm) = t.dt_max {
        pos(source, "time.dt_max", dm)?;
        if dm < t.dt_floor {
            return Err(Error::scene(
                source,
                "time.dt_max",
                format!(
                    "expected at least time.dt_floor = {:e} s (every step would fall below \
                     the floor), got {dm:e}",
                    t.dt_floor
                ),
            ));
        }
    }
    if let Some(e) = t.end {
        pos(source, "time.end", e)?;
    } else if s.drive.is_none() {
        return Err(Error::scene(
            source,
            "time.end",
            "required when the scene has no drive",
        ));
    }

    // solver
    if !(s.solver.poisson_tolerance > 0.0 && s.solver.poisson_tolerance < 1.0) {
        return Err(Error::scene(
            source,
            "solver.poisson_tolerance",
            format!(
                "expected 0 < tolerance < 1, got {}",
                s.solver.poisson_tolerance
            ),
        ));
    }
    let fr = s.solver.poisson_fail_residual;
    if !(fr >= s.solver.poisson_tolerance && fr.is_finite()) {
        return Err(Error::scene(
            source,
            "solver.poisson_fail_residual",
            format!(
                "expected a finite residual >= solver.poisson_tolerance ({}), got {fr}",
                s.solver.poisson_tolerance
            ),
        ));
    }
    let vt = s.solver.viscous_pass_tolerance;
    if !(vt > 0.0 && vt < 1.0) {
        return Err(Error::scene(
            source,
            "solver.viscous_pass_tolerance",
            format!("expected 0 < tolerance < 1, got {vt}"),
        ));
    }
    if s.solver.viscous_passes < 1 {
        return Err(Error::scene(
            source,
            "solver.viscous_passes",
            "expected at least 1 pass, got 0",
        ));
    }
    let f = s.solver.cut_cell_min_fraction;
    if !(f > 0.0 && f <= 1.0) {
        return Err(Error::scene(
            source,
            "solver.cut_cell_min_fraction",
            format!("expected 0 < fraction <= 1, got {f}"),
        ));
    }
    let mf = s.solver.map_min_fraction;
    if !(0.0..=1.0).contains(&mf) {
        return Err(Error::scene(
            source,
            "solver.map_min_fraction",
            format!(
                "expected 0 <= fraction <= 1 (the least rubber fraction of a cell that takes \
                 B from the reference map), got {mf}"
            ),
        ));
    }
    let snap = s.solver.node_snap;
    if !(0.0..=0.5).contains(&snap) {
        return Err(Error::scene(
            source,
            "solver.node_snap",
            format!(
                "expected 0 <= snap <= 0.5 (cells outside a rigid surface within which a \
                 node moves with the body), got {snap}"
            ),
        ));
    }
    if s.solver.poisson_max_iterations < 1 {
        return Err(Error::scene(
            source,
            "solver.poisson_max_iterations",
            "expected >= 1",
        ));
    }
    let guesses = s.solver.poisson_guesses;
    if guesses < 1 || guesses as usize > crate::step::projection::MAX_GUESSES {
        return Err(Error::scene(
            source,
            "solver.poisson_guesses",
            format!(
                "expected 1 <= guesses <= {} (the last steps' pressure corrections the \
                 warm start combines; solver.poisson_warm_start = false starts from zero), \
                 got {guesses}",
                crate::step::projection::MAX_GUESSES
            ),
        ));
    }
    if s.solver.projection_sweeps < 1 {
        return Err(Error::scene(
            source,
            "solver.projection_sweeps",
            "expected >= 1",
        ));
    }
    if s.output.history_per_period < 1 {
        return Err(Error::scene(
            source,
            "output.history_per_period",
            "expected >= 1",
        ));
    }

    if s.time.steps_per_period < 4 {
        return Err(Error::scene(
            source,
            "time.steps_per_period",
            format!(
                "expected at least 4 steps per drive period, got {}",
                s.time.steps_per_period
            ),
        ));
    }

    // drive
    if let Some(d) = &s.drive {
        nonneg(source, "drive.amplitude", d.amplitude)?;
        pos(source, "drive.frequency", d.frequency)?;
        pos(source, "drive.periods", d.periods)?;
        nonneg(source, "drive.ramp_periods", d.ramp_periods)?;
        if d.ramp_periods >= d.periods {
            return Err(Error::scene(
                source,
                "drive.ramp_periods",
                format!(
                    "ramp ({}) must be shorter than the run ({} periods)",
                    d.ramp_periods, d.periods
                ),
            ));
        }
        let n = (d.direction[0].powi(2) + d.direction[1].powi(2)).sqrt();
        if n == 0.0 {
            return Err(Error::scene(
                source,
                "drive.direction",
                "must not be the zero vector",
            ));
        }
        if s.shaft.is_none() {
            return Err(Error::scene(source, "drive", "a drive needs a [shaft]"));
        }
    }

    // shaft and housing geometry
    let hmax = grid.h.iter().take(2).cloned().fold(0.0, f64::max);
    let lo = [grid.min[0], grid.min[1]];
    let hi = [
        grid.min[0] + grid.n[0] as f64 * grid.h[0],
        grid.min[1] + grid.n[1] as f64 * grid.h[1],
    ];
    if let Some(sh) = &s.shaft {
        match s.materials.get(&sh.material) {
            Some(m) if m.model == Model::Rigid => {}
            Some(_) => {
                return Err(Error::scene(
                    source,
                    "shaft.material",
                    format!("material `{}` must be rigid", sh.material),
                ))
            }
            None => {
                return Err(Error::scene(
                    source,
                    "shaft.material",
                    format!("unknown material `{}`", sh.material),
                ))
            }
        }
        pos(source, "shaft.radius", sh.radius)?;
        let amp = s.drive.as_ref().map(|d| d.amplitude).unwrap_or(0.0);
        if s.drive.is_none() {
            return Err(Error::scene(source, "drive", "a [shaft] needs a [drive]"));
        }
        for k in 0..2 {
            if sh.centre[k] - sh.radius - amp < lo[k] || sh.centre[k] + sh.radius + amp > hi[k] {
                return Err(Error::scene(
                    source,
                    "shaft",
                    "the shaft, at full drive amplitude, leaves the grid domain",
                ));
            }
        }
        if sh.radius < 2.0 * hmax {
            return Err(Error::scene(
                source,
                "grid.cells",
                format!(
                    "grid too coarse: shaft radius {} m spans fewer than 2 cells (h = {hmax:.3e} m)",
                    sh.radius
                ),
            ));
        }
        if let Some(ho) = &s.housing {
            pos(source, "housing.radius", ho.radius)?;
            pos(source, "housing.density", ho.density)?;
            let off = ((sh.centre[0] - ho.centre[0]).powi(2)
                + (sh.centre[1] - ho.centre[1]).powi(2))
            .sqrt();
            let gap = ho.radius - sh.radius - off - amp;
            if gap <= 0.0 {
                return Err(Error::scene(
                    source,
                    "shaft.radius",
                    format!(
                        "the shaft overlaps the housing: housing radius {} m, shaft radius {} m, offset {off} m, amplitude {amp} m",
                        ho.radius, sh.radius
                    ),
                ));
            }
            if gap < 4.0 * hmax {
                return Err(Error::scene(
                    source,
                    "grid.cells",
                    format!(
                        "grid too coarse: the gap between shaft and housing ({gap:.3e} m at full amplitude) spans fewer than 4 cells (h = {hmax:.3e} m)"
                    ),
                ));
            }
        }
    } else if let Some(ho) = &s.housing {
        pos(source, "housing.radius", ho.radius)?;
        pos(source, "housing.density", ho.density)?;
    }
    if grid.n[0] < 2 && !bc.periodic[0] || grid.n[1] < 3 {
        return Err(Error::scene(
            source,
            "grid.cells",
            "grid too coarse: need at least 3 cells across y and 2 across x",
        ));
    }
    Ok(())
}

fn validate_shape(source: &str, key: &str, sh: &Shape) -> Result<()> {
    match sh {
        Shape::Circle { radius, .. } => pos(source, &format!("{key}.radius"), *radius),
        Shape::Annulus { inner, outer, .. } | Shape::Sector { inner, outer, .. } => {
            nonneg(source, &format!("{key}.inner"), *inner)?;
            if outer <= inner {
                return Err(Error::scene(
                    source,
                    &format!("{key}.outer"),
                    format!("outer radius {outer} must exceed inner radius {inner}"),
                ));
            }
            if let Shape::Sector {
                theta_min,
                theta_max,
                ..
            } = sh
            {
                if theta_max <= theta_min || theta_max - theta_min > 360.0 {
                    return Err(Error::scene(
                        source,
                        &format!("{key}.theta_max"),
                        "expected theta_min < theta_max <= theta_min + 360 (degrees)",
                    ));
                }
            }
            Ok(())
        }
        Shape::Box { min, max } => {
            if max[0] <= min[0] || max[1] <= min[1] {
                return Err(Error::scene(
                    source,
                    &format!("{key}.max"),
                    "max must exceed min",
                ));
            }
            Ok(())
        }
        Shape::Polygon { points } => {
            if points.len() < 3 {
                return Err(Error::scene(
                    source,
                    &format!("{key}.points"),
                    "a polygon needs at least 3 points",
                ));
            }
            Ok(())
        }
    }
}
