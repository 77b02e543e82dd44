//! ParaView output (`--vtk`, `[output] vtk`): the particles, the cracks and the membrane of the
//! loading stage as XML VTK unstructured grids (`.vtu`, written by `vtkio`: base64 inline data,
//! zlib-compressed) in the test folder's `vtk/`, with `.pvd` collections that name every frame by
//! its simulated time. SI units, the specimen frame (origin at the centre of the bottom face, z up
//! the axis).
//!
//! Frame `NNNN` (a frame every `every` records of the loading stage, counting from its first
//! record, and one at its last record):
//!
//! * `particles_NNNN.vtu`: a vertex per sphere at its centre \[m\], point data `id`, `radius`
//!   \[m\], `displacement` \[m\] (from the sphere's position when the specimen was built, before
//!   consolidation), `velocity` \[m/s\] and `bonded_fraction` (the sphere's intact bonds over its
//!   bonds at the start; 0 for a sphere that never had one);
//! * `cracks_NNNN.vtu`: every crack so far (consolidation's too), a vertex at the bond's contact
//!   point \[m\], point data `id` (its row in `cracks.csv`), `type` (0 tensile, 1 shear), `time`
//!   \[s\], `axial_strain`, `event_id` (the AE event it joined, known when it forms; −1 without the
//!   AE model), `bond_radius` \[m\] (the crack's size) and `normal`;
//! * `membrane_NNNN.vtu` (a confined test): the membrane's triangles on its nodes \[m\].
//!
//! `run.pvd` names the three of each frame as parts of one collection (ParaView opens it as one
//! multiblock source); `particles.pvd`, `cracks.pvd` and `membrane.pvd` name one kind each (a
//! source each, to be styled on its own: spheres as Point Gaussian scaled by `radius`). Every file
//! is written to a temporary name and renamed, and the collections are rewritten after every
//! frame, so a stopped or killed run leaves collections that name whole frames only.
//!
//! On `--resume` the observer goes on from a checkpoint ([`VtkObserver::resume`]): every input of
//! a frame is in the checkpoint (the records, the cracks, the AE model's crack → event map) or in
//! the specimen (the positions the displacements start from), so the frames written before it are
//! kept, those written after it (by a killed run) are written again, and the folder ends as an
//! uninterrupted run's.

use super::files::OutputError;
use crate::engine::membrane::Membrane;
use crate::engine::{CrackKind, Engine, Vec3};
use crate::procedure::triaxial::{CrackRow, Record};
use crate::scene::VtkSettings;
use std::path::{Path, PathBuf};
use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataArray, DataSet, ElementType, IOBuffer,
    UnstructuredGridPiece, Version, VertexNumbers, Vtk,
};
use vtkio::xml::Compressor;

/// The folder of the files, in the test's folder.
pub const FOLDER: &str = "vtk";
/// The collection of all three kinds.
pub const COLLECTION: &str = "run.pvd";
/// The kinds of frame file, in the order of their `part` number in [`COLLECTION`].
pub const PARTS: [&str; 3] = ["particles", "cracks", "membrane"];
/// zlib's level: 1 (fastest) writes files about as small as 6 on these arrays of floats.
const ZLIB_LEVEL: u32 = 1;

/// The name of frame `index`'s file of kind `part` (one of [`PARTS`]).
pub fn frame_file(part: &str, index: usize) -> String {
    format!("{part}_{index:04}.vtu")
}

/// What the finished folder holds.
#[derive(Debug, Clone)]
pub struct VtkFiles {
    pub dir: PathBuf,
    pub frames: usize,
    /// Bytes of every file in the folder.
    pub bytes: u64,
    /// Wall time spent writing \[s\].
    pub wall_time_s: f64,
}

/// The state of the test at one record, kept until the next (the last one becomes the last frame).
#[derive(Default)]
struct Snapshot {
    time: f64,
    pos: Vec<f64>,
    displacement: Vec<f32>,
    velocity: Vec<f32>,
    bonded: Vec<f32>,
    membrane: Vec<f64>,
    cracks: usize,
    written: bool,
}

/// Writes the ParaView frames of one test.
pub struct VtkObserver {
    dir: PathBuf,
    every: u64,
    confined: bool,
    /// Positions the displacements are measured from (the specimen as built).
    initial: Vec<Vec3>,
    radius: Vec<f64>,
    triangles: Vec<u64>,
    cracks: Vec<CrackRow>,
    /// The AE event of each crack so far (shorter than `cracks` without the AE model).
    events: Vec<i32>,
    /// Loading records seen.
    records: u64,
    /// The simulated time of each frame written.
    frames: Vec<f64>,
    last: Option<Snapshot>,
    error: Option<OutputError>,
    /// Wall time spent writing \[s\].
    pub wall_time_s: f64,
}

impl VtkObserver {
    /// The observer before its first record, its files not touched yet.
    fn empty(dir: &Path, settings: &VtkSettings, initial: &[Vec3], confined: bool) -> Self {
        VtkObserver {
            dir: dir.join(FOLDER),
            every: settings.every.max(1),
            confined,
            initial: initial.to_vec(),
            radius: Vec::new(),
            triangles: Vec::new(),
            cracks: Vec::new(),
            events: Vec::new(),
            records: 0,
            frames: Vec::new(),
            last: None,
            error: None,
            wall_time_s: 0.0,
        }
    }

    /// A new folder `dir/vtk` (created; frame files of an earlier run in it are removed).
    /// `initial` holds the spheres' positions when the specimen was built; `confined`: the test
    /// has a membrane.
    pub fn create(
        dir: &Path,
        settings: &VtkSettings,
        initial: &[Vec3],
        confined: bool,
    ) -> Result<VtkObserver, OutputError> {
        let o = VtkObserver::empty(dir, settings, initial, confined);
        std::fs::create_dir_all(&o.dir).map_err(OutputError::io(&o.dir))?;
        o.remove_frames_from(0)?;
        // an earlier confined test's membrane collection must not outlive it
        let membrane = o.dir.join(format!("{}.pvd", PARTS[2]));
        if membrane.is_file() {
            std::fs::remove_file(&membrane).map_err(OutputError::io(&membrane))?;
        }
        o.write_collections()?;
        Ok(o)
    }

    /// The observer of a test resumed from a checkpoint holding `records` and `cracks` (and
    /// `events`, the AE model's event of each crack; empty without it), if the frames that
    /// test had written are all in `dir/vtk`; None if one is missing (the test must then run
    /// from its start for its frames to be whole). Frames written after the checkpoint are
    /// removed: the resumed test writes them again.
    pub fn resume(
        dir: &Path,
        settings: &VtkSettings,
        initial: &[Vec3],
        confined: bool,
        records: &[Record],
        cracks: &[CrackRow],
        events: &[u64],
    ) -> Result<Option<VtkObserver>, OutputError> {
        let mut o = VtkObserver {
            cracks: cracks.to_vec(),
            events: events.iter().map(|&e| e as i32).collect(),
            records: records.len() as u64,
            ..VtkObserver::empty(dir, settings, initial, confined)
        };
        o.frames = (1..=o.records)
            .filter(|&c| o.due(c))
            .map(|c| records[c as usize - 1].time_s)
            .collect();
        let kinds = o.parts().len();
        let whole = (0..o.frames.len()).all(|i| {
            PARTS[..kinds]
                .iter()
                .all(|p| o.dir.join(frame_file(p, i)).is_file())
        });
        if !whole {
            return Ok(None);
        }
        o.remove_frames_from(o.frames.len())?;
        o.write_collections()?;
        Ok(Some(o))
    }

    /// Whether record number `c` (1 = the first of the loading stage) is a frame.
    fn due(&self, c: u64) -> bool {
        c >= 1 && (c - 1).is_multiple_of(self.every)
    }

    /// The kinds of file of each frame of this test.
    fn parts(&self) -> &'static [&'static str] {
        if self.confined {
            &PARTS
        } else {
            &PARTS[..2]
        }
    }

    /// After every step of both stages: keep the step's cracks.
    pub fn on_step(&mut self, e: &Engine, axial_strain: f64) {
        self.cracks.extend(e.cracks().iter().map(|&crack| CrackRow {
            crack,
            axial_strain,
        }));
    }

    /// At every record of the loading stage; `events` is the AE model's event of each crack so
    /// far (empty without it). A frame when one is due; an error stops the writing, and
    /// [`VtkObserver::failed`] then asks the test to stop.
    pub fn on_record(
        &mut self,
        e: &Engine,
        membrane: Option<&Membrane>,
        r: &Record,
        events: &[u64],
    ) {
        if self.error.is_some() {
            return;
        }
        let t0 = std::time::Instant::now();
        self.records += 1;
        let known = self.events.len().min(events.len());
        self.events
            .extend(events[known..].iter().map(|&v| v as i32));
        self.take_snapshot(e, membrane, r);
        if self.due(self.records) {
            if let Err(err) = self.write_last() {
                self.error = Some(err);
            }
        }
        self.wall_time_s += t0.elapsed().as_secs_f64();
    }

    /// The state now, into the snapshot's buffers.
    fn take_snapshot(&mut self, e: &Engine, membrane: Option<&Membrane>, r: &Record) {
        let p = &e.particles;
        if self.radius.is_empty() {
            self.radius = p.radius.clone();
        }
        if let (Some(m), true) = (membrane, self.triangles.is_empty()) {
            self.triangles = m.triangles().iter().flatten().map(|&i| i as u64).collect();
        }
        let s = self.last.get_or_insert_with(Snapshot::default);
        s.time = r.time_s;
        s.cracks = self.cracks.len();
        s.written = false;
        s.pos.clear();
        s.pos.extend(p.pos.iter().flat_map(|x| [x.x, x.y, x.z]));
        s.displacement.clear();
        s.displacement.extend(
            p.pos
                .iter()
                .zip(&self.initial)
                .flat_map(|(a, b)| [(a.x - b.x) as f32, (a.y - b.y) as f32, (a.z - b.z) as f32]),
        );
        s.velocity.clear();
        s.velocity.extend(
            p.vel
                .iter()
                .flat_map(|v| [v.x as f32, v.y as f32, v.z as f32]),
        );
        s.bonded.clear();
        s.bonded.extend(
            super::mcap_observer::bonded_fraction(e)
                .iter()
                .map(|&f| f as f32),
        );
        s.membrane.clear();
        if let Some(m) = membrane {
            s.membrane
                .extend(m.vertices().iter().flat_map(|x| [x.x, x.y, x.z]));
        }
    }

    /// Whether writing failed (the test should stop: [`VtkObserver::finish`] reports it).
    pub fn failed(&self) -> bool {
        self.error.is_some()
    }

    /// The last frame (the test's last record, if it was not a frame already); the folder's
    /// size. The first error met while writing is returned here.
    pub fn finish(mut self) -> Result<VtkFiles, OutputError> {
        if let Some(err) = self.error.take() {
            return Err(err);
        }
        let t0 = std::time::Instant::now();
        if self.last.as_ref().is_some_and(|s| !s.written) {
            self.write_last()?;
        }
        self.wall_time_s += t0.elapsed().as_secs_f64();
        let bytes = std::fs::read_dir(&self.dir)
            .map_err(OutputError::io(&self.dir))?
            .flatten()
            .filter_map(|d| d.metadata().ok())
            .map(|m| m.len())
            .sum();
        Ok(VtkFiles {
            dir: self.dir,
            frames: self.frames.len(),
            bytes,
            wall_time_s: self.wall_time_s,
        })
    }

    /// The snapshot as the next frame, then the collections naming it.
    fn write_last(&mut self) -> Result<(), OutputError> {
        let Some(s) = self.last.as_ref() else {
            return Ok(());
        };
        let index = self.frames.len();
        let at = |part: &str| self.dir.join(frame_file(part, index));
        write_vtu(
            &at(PARTS[0]),
            PARTICLES_ABOUT,
            particles_piece(s, &self.radius),
        )?;
        let cracks = cracks_piece(&self.cracks[..s.cracks], &self.events);
        write_vtu(&at(PARTS[1]), CRACKS_ABOUT, cracks)?;
        if self.confined {
            let m = membrane_piece(&s.membrane, &self.triangles);
            write_vtu(&at(PARTS[2]), MEMBRANE_ABOUT, m)?;
        }
        let time = s.time;
        self.frames.push(time);
        if let Some(s) = self.last.as_mut() {
            s.written = true;
        }
        self.write_collections()
    }

    /// `run.pvd` and one collection per kind, naming the frames written.
    fn write_collections(&self) -> Result<(), OutputError> {
        let parts = self.parts();
        let all: Vec<(f64, usize, &str, String)> = self
            .frames
            .iter()
            .enumerate()
            .flat_map(|(i, &t)| {
                parts
                    .iter()
                    .enumerate()
                    .map(move |(k, p)| (t, k, *p, frame_file(p, i)))
            })
            .collect();
        put(&self.dir.join(COLLECTION), pvd(&all).as_bytes())?;
        for (k, p) in parts.iter().enumerate() {
            let one: Vec<(f64, usize, &str, String)> = all
                .iter()
                .filter(|e| e.1 == k)
                .map(|e| (e.0, 0, e.2, e.3.clone()))
                .collect();
            put(&self.dir.join(format!("{p}.pvd")), pvd(&one).as_bytes())?;
        }
        Ok(())
    }

    /// Remove the frame files (and left-over temporary files) numbered `first` or more.
    fn remove_frames_from(&self, first: usize) -> Result<(), OutputError> {
        let entries = std::fs::read_dir(&self.dir).map_err(OutputError::io(&self.dir))?;
        for d in entries.flatten() {
            if !d.file_type().is_ok_and(|t| t.is_file()) {
                continue;
            }
            let name = d.file_name().to_string_lossy().to_string();
            let ours = frame_index(&name).is_some_and(|i| i >= first)
                || (name.ends_with(".tmp") && PARTS.iter().any(|p| name.starts_with(p)))
                || name.ends_with(".pvd.tmp");
            if ours {
                let p = d.path();
                std::fs::remove_file(&p).map_err(OutputError::io(&p))?;
            }
        }
        Ok(())
    }
}

/// The index of a frame file's name (`particles_0012.vtu` → 12).
pub fn frame_index(name: &str) -> Option<usize> {
    let stem = name.strip_suffix(".vtu")?;
    let (part, index) = stem.rsplit_once('_')?;
    if !PARTS.contains(&part) || index.is_empty() || !index.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    index.parse().ok()
}

const PARTICLES_ABOUT: &str = "demae particles: a vertex per sphere at its centre [m, specimen frame: origin at the centre of the bottom face, z up]; id, radius [m], displacement [m] from the sphere's position when the specimen was built, velocity [m/s], bonded_fraction (intact bonds / bonds at the start)";
const CRACKS_ABOUT: &str = "demae cracks: every crack so far, a vertex at the bond's contact point [m]; id (its row in cracks.csv), type (0 = tensile, 1 = shear), time [s], axial_strain, event_id (the AE event it joined; -1 without the AE model), bond_radius [m], normal";
const MEMBRANE_ABOUT: &str =
    "demae membrane: the flexible membrane's triangles on its nodes [m, specimen frame]";

/// `n` vertex cells, one per point.
fn vertex_cells(n: usize) -> Cells {
    Cells {
        cell_verts: VertexNumbers::XML {
            connectivity: (0..n as u64).collect(),
            offsets: (1..=n as u64).collect(),
        },
        types: vec![CellType::Vertex; n],
    }
}

fn array(name: &str, elem: ElementType, data: impl Into<IOBuffer>) -> Attribute {
    Attribute::DataArray(DataArray {
        name: name.into(),
        elem,
        data: data.into(),
    })
}

fn scalar(name: &str, data: impl Into<IOBuffer>) -> Attribute {
    array(name, ElementType::Generic(1), data)
}

fn particles_piece(s: &Snapshot, radius: &[f64]) -> UnstructuredGridPiece {
    let n = radius.len();
    UnstructuredGridPiece {
        points: IOBuffer::F64(s.pos.clone()),
        cells: vertex_cells(n),
        data: Attributes {
            point: vec![
                scalar("id", IOBuffer::U32((0..n as u32).collect())),
                scalar("radius", IOBuffer::F64(radius.to_vec())),
                array(
                    "displacement",
                    ElementType::Vectors,
                    IOBuffer::F32(s.displacement.clone()),
                ),
                array(
                    "velocity",
                    ElementType::Generic(3),
                    IOBuffer::F32(s.velocity.clone()),
                ),
                array(
                    "bonded_fraction",
                    ElementType::Scalars {
                        num_comp: 1,
                        lookup_table: None,
                    },
                    IOBuffer::F32(s.bonded.clone()),
                ),
            ],
            cell: Vec::new(),
        },
    }
}

fn cracks_piece(cracks: &[CrackRow], events: &[i32]) -> UnstructuredGridPiece {
    let n = cracks.len();
    let c = |f: fn(&CrackRow) -> [f64; 3]| cracks.iter().flat_map(f);
    UnstructuredGridPiece {
        points: IOBuffer::F64(
            c(|r| [r.crack.position.x, r.crack.position.y, r.crack.position.z]).collect(),
        ),
        cells: vertex_cells(n),
        data: Attributes {
            point: vec![
                scalar("id", IOBuffer::U32((0..n as u32).collect())),
                array(
                    "type",
                    ElementType::Scalars {
                        num_comp: 1,
                        lookup_table: None,
                    },
                    IOBuffer::U8(
                        cracks
                            .iter()
                            .map(|r| (r.crack.kind == CrackKind::Shear) as u8)
                            .collect(),
                    ),
                ),
                scalar(
                    "time",
                    IOBuffer::F64(cracks.iter().map(|r| r.crack.time).collect()),
                ),
                scalar(
                    "axial_strain",
                    IOBuffer::F64(cracks.iter().map(|r| r.axial_strain).collect()),
                ),
                scalar(
                    "event_id",
                    IOBuffer::I32(
                        (0..n)
                            .map(|i| events.get(i).copied().unwrap_or(-1))
                            .collect(),
                    ),
                ),
                scalar(
                    "bond_radius",
                    IOBuffer::F32(cracks.iter().map(|r| r.crack.bond_radius as f32).collect()),
                ),
                array(
                    "normal",
                    ElementType::Normals,
                    IOBuffer::F32(
                        c(|r| [r.crack.normal.x, r.crack.normal.y, r.crack.normal.z])
                            .map(|v| v as f32)
                            .collect(),
                    ),
                ),
            ],
            cell: Vec::new(),
        },
    }
}

fn membrane_piece(nodes: &[f64], triangles: &[u64]) -> UnstructuredGridPiece {
    let n = triangles.len() / 3;
    UnstructuredGridPiece {
        points: IOBuffer::F64(nodes.to_vec()),
        cells: Cells {
            cell_verts: VertexNumbers::XML {
                connectivity: triangles.to_vec(),
                offsets: (1..=n as u64).map(|k| 3 * k).collect(),
            },
            types: vec![CellType::Triangle; n],
        },
        data: Attributes::new(),
    }
}

/// One `.vtu` file: an XML comment saying what it holds, then the grid (zlib-compressed
/// base64), written to a temporary file and renamed.
fn write_vtu(path: &Path, about: &str, piece: UnstructuredGridPiece) -> Result<(), OutputError> {
    let vtk = Vtk {
        version: Version::new_xml(1, 0),
        byte_order: ByteOrder::LittleEndian,
        title: String::new(),
        file_path: None,
        data: DataSet::inline(piece),
    };
    let failed = |message: String| OutputError::Vtk {
        path: path.display().to_string(),
        message,
    };
    let file = vtk
        .try_into_xml_format(Compressor::ZLib, ZLIB_LEVEL)
        .map_err(|e| failed(e.to_string()))?;
    let mut bytes = format!("<?xml version=\"1.0\"?>\n<!-- {about} -->\n").into_bytes();
    file.write(&mut bytes).map_err(|e| failed(e.to_string()))?;
    put(path, &bytes)
}

/// Write `bytes` to `path` through a temporary file in the same folder, renamed (not synced: a
/// killed process leaves the old file or the new one, whole).
fn put(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let name = path
        .file_name()
        .map_or_else(Default::default, |n| n.to_string_lossy());
    let tmp = path.with_file_name(format!("{name}.tmp"));
    std::fs::write(&tmp, bytes).map_err(OutputError::io(path))?;
    std::fs::rename(&tmp, path).map_err(OutputError::io(path))
}

/// A ParaView collection (`.pvd`) of `(time, part, name, file)` entries.
fn pvd(entries: &[(f64, usize, &str, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<!-- demae: the frames of the loading stage; timestep = simulated time [s]; lengths in m, specimen frame (origin at the centre of the bottom face, z up) -->\n<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (t, part, name, file) in entries {
        s.push_str(&format!(
            "    <DataSet timestep=\"{t:.9e}\" group=\"\" part=\"{part}\" name=\"{name}\" file=\"{file}\"/>\n"
        ));
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_names_read_back() {
        assert_eq!(frame_file("cracks", 7), "cracks_0007.vtu");
        assert_eq!(frame_index("cracks_0007.vtu"), Some(7));
        assert_eq!(frame_index("membrane_12345.vtu"), Some(12345));
        assert_eq!(frame_index("particles_.vtu"), None);
        assert_eq!(frame_index("other_0001.vtu"), None);
        assert_eq!(frame_index("particles_0001.vtu.tmp"), None);
        assert_eq!(frame_index("particles_00a1.vtu"), None);
    }

    #[test]
    fn collections_name_each_part() {
        let s = pvd(&[
            (1.5e-3, 0, "particles", "particles_0000.vtu".into()),
            (1.5e-3, 1, "cracks", "cracks_0000.vtu".into()),
        ]);
        assert!(s.contains(
            "<DataSet timestep=\"1.500000000e-3\" group=\"\" part=\"1\" name=\"cracks\" file=\"cracks_0000.vtu\"/>"
        ));
        assert_eq!(s.matches("<DataSet ").count(), 2);
        assert!(s.ends_with("</Collection>\n</VTKFile>\n"));
    }
}
