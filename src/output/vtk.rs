//! VTK output: one XML ImageData file (`.vti`) per frame and a ParaView collection
//! (`.pvd`) that lists them with their times. The mesh is uniform, so ImageData holds it
//! exactly: cells are the solver's cells, points its nodes (periodic axes closed by
//! repeating the first layer). ASCII with shortest round-trip numbers: files read back
//! bit for bit.
//!
//! Cell data: `pressure` (Pa), `fraction_<material>` for every material present
//! (`shaft`, `housing`, and the deformable ones by name), `B_<material>` (the first
//! elastic material's left Cauchy-Green tensor, cell mean of its Gauss points, as a full
//! 3 x 3 tensor; the identity where the cell holds none of it) and `von_mises` (Pa, see
//! [`Frame::von_mises`]). Point data: `velocity` (m/s, three components; central
//! differences keep it at half steps, so a frame at t holds v(t - dt/2)) and, with a
//! reference map, `map_displacement` (m, u = x - xi, three components). Field data:
//! `TimeValue` (s).

use super::frame::{Frame, Observer};
use crate::error::{Error, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn push_array(s: &mut String, name: &str, comps: usize, vals: impl Iterator<Item = f64>) {
    let _ = write!(
        s,
        "        <DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"ascii\">\n         "
    );
    for (i, v) in vals.enumerate() {
        if i > 0 && i % 12 == 0 {
            s.push_str("\n         ");
        }
        let _ = write!(s, " {v:e}");
    }
    s.push_str("\n        </DataArray>\n");
}

/// The `.vti` text of a frame.
pub fn vti(frame: &Frame) -> String {
    let n = frame.n;
    let ext = format!("0 {} 0 {} 0 {}", n[0], n[1], n[2]);
    // a 2D frame is one layer of points; its z spacing only sets how ParaView draws it
    let hz = if frame.dim == 2 {
        frame.h[0]
    } else {
        frame.h[2]
    };
    let mut s = String::with_capacity(32 * (frame.ncells() * 16 + frame.velocity[0].len() * 3));
    s.push_str("<?xml version=\"1.0\"?>\n");
    s.push_str(
        "<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n",
    );
    let _ = writeln!(
        s,
        "  <ImageData WholeExtent=\"{ext}\" Origin=\"{:e} {:e} {:e}\" Spacing=\"{:e} {:e} {:e}\">",
        frame.min[0], frame.min[1], frame.min[2], frame.h[0], frame.h[1], hz
    );
    s.push_str("    <FieldData>\n");
    let _ = writeln!(
        s,
        "      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\"> {:e} </DataArray>",
        frame.time
    );
    s.push_str("    </FieldData>\n");
    let _ = writeln!(s, "    <Piece Extent=\"{ext}\">");
    s.push_str("      <PointData Vectors=\"velocity\">\n");
    let np = frame.velocity[0].len();
    push_array(
        &mut s,
        "velocity",
        3,
        (0..np)
            .flat_map(|p| (0..3).map(move |k| (p, k)))
            .map(|(p, k)| frame.velocity[k][p]),
    );
    if let Some(md) = &frame.map_displacement {
        push_array(
            &mut s,
            "map_displacement",
            3,
            (0..np)
                .flat_map(|p| (0..3).map(move |k| (p, k)))
                .map(|(p, k)| md[k][p]),
        );
    }
    s.push_str("      </PointData>\n");
    s.push_str("      <CellData Scalars=\"pressure\">\n");
    push_array(&mut s, "pressure", 1, frame.pressure.iter().cloned());
    for (name, f) in &frame.fractions {
        push_array(&mut s, &format!("fraction_{name}"), 1, f.iter().cloned());
    }
    if let Some((name, b)) = &frame.b {
        // (xx, yy, zz, xy, yz, xz) -> row-major 3 x 3
        let full = |t: &[f64; 6]| [t[0], t[3], t[5], t[3], t[1], t[4], t[5], t[4], t[2]];
        push_array(
            &mut s,
            &format!("B_{name}"),
            9,
            b.iter().flat_map(|t| full(t).into_iter()),
        );
    }
    push_array(&mut s, "von_mises", 1, frame.von_mises.iter().cloned());
    s.push_str("      </CellData>\n    </Piece>\n  </ImageData>\n</VTKFile>\n");
    s
}

/// The `.pvd` text listing `(time, file name)` entries.
pub fn pvd(entries: &[(f64, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (t, f) in entries {
        let _ = writeln!(
            s,
            "    <DataSet timestep=\"{t:e}\" group=\"\" part=\"0\" file=\"{f}\"/>"
        );
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    s
}

/// Writes a frame every `every` steps (and the last one) into `dir` as `STEM_NNNNNNN.vti`
/// and keeps `STEM.pvd` up to date after each, so an interrupted run leaves a readable
/// series.
#[derive(Debug)]
pub struct VtkSeries {
    dir: PathBuf,
    stem: String,
    every: u64,
    t_end: f64,
    written_step: Option<u64>,
    entries: Vec<(f64, String)>,
}

impl VtkSeries {
    /// A series into `dir` (created if missing), one frame every `every` steps (>= 1) and
    /// the state at `t_end`.
    pub fn new(dir: &Path, stem: &str, every: u64, t_end: f64) -> Result<Self> {
        if every == 0 {
            return Err(Error::Invalid(
                "--vtk: expected a number of steps >= 1 between frames, got 0".into(),
            ));
        }
        super::ensure_dir(dir)?;
        Ok(VtkSeries {
            dir: dir.to_path_buf(),
            stem: stem.to_string(),
            every,
            t_end,
            written_step: None,
            entries: vec![],
        })
    }

    /// Files written so far, with their times.
    pub fn entries(&self) -> &[(f64, String)] {
        &self.entries
    }

    /// Path of the `.pvd` file.
    pub fn pvd_path(&self) -> PathBuf {
        self.dir.join(format!("{}.pvd", self.stem))
    }
}

impl Observer for VtkSeries {
    fn wants(&mut self, time: f64, step: u64) -> bool {
        let last = time >= self.t_end * (1.0 - 1e-12);
        (step.is_multiple_of(self.every) || last) && self.written_step != Some(step)
    }

    fn observe(&mut self, frame: Frame) -> Result<()> {
        let name = format!("{}_{:07}.vti", self.stem, frame.step);
        let path = self.dir.join(&name);
        std::fs::write(&path, vti(&frame)).map_err(|e| Error::io(&path, e))?;
        self.written_step = Some(frame.step);
        self.entries.push((frame.time, name));
        let p = self.pvd_path();
        std::fs::write(&p, pvd(&self.entries)).map_err(|e| Error::io(&p, e))
    }
}
