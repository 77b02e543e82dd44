//! Checkpoints of a test: the whole state between two steps in one binary file,
//! `checkpoint.bin` in the test's folder, from which [`super::run_test`] goes on as the
//! interrupted test would have, bit for bit.
//!
//! The file: 8 magic bytes, then a header (format version, demae's version, a hash of the
//! executable, the scene's hash, σ3)
//! and the body (the engine's snapshot, the membrane, the test's state, the AE monitor's state),
//! both in postcard (serde's compact binary format; every f64
//! kept to the bit). A checkpoint of another format, version, build, scene or pressure is refused with
//! the reason, before its body is read. It is written to a temporary file, synced to the disk and
//! renamed over the last one: a crash while writing leaves the previous checkpoint whole.

use super::RunError;
use crate::ae::AeMonitorState;
use crate::engine::membrane::Membrane;
use crate::engine::EngineSnapshot;
use crate::procedure::triaxial::TestState;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The checkpoint's name in a test's folder.
pub const FILE: &str = "checkpoint.bin";
const MAGIC: &[u8; 8] = b"DEMAECKP";
/// The layout of the body; raised whenever a saved type changes.
pub const FORMAT: u32 = 1;

#[derive(Debug, Serialize, Deserialize, PartialEq)]
struct Header {
    format: u32,
    demae: String,
    /// The hash of the executable that wrote it: another build (any change of the code, or a
    /// debug build against a release one) may step differently, so it is refused.
    build: String,
    scene_hash: String,
    confining_pa: f64,
}

/// The hash of this executable's bytes (read once).
fn build_id() -> String {
    static ID: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    ID.get_or_init(|| {
        std::env::current_exe()
            .and_then(std::fs::read)
            .map_or_else(|_| "unknown".into(), |b| crate::hash::fnv_hex(&b))
    })
    .clone()
}

impl Header {
    fn this(scene_hash: &str, confining_pa: f64) -> Header {
        Header {
            format: FORMAT,
            demae: env!("CARGO_PKG_VERSION").to_string(),
            build: build_id(),
            scene_hash: scene_hash.to_string(),
            confining_pa,
        }
    }
}

/// What a checkpoint holds, borrowed to write it ([`Body`] read back: the same fields).
#[derive(Serialize)]
pub struct BodyRef<'a> {
    pub engine: &'a EngineSnapshot,
    pub membrane: Option<&'a Membrane>,
    pub test: &'a TestState,
    pub ae: Option<&'a AeMonitorState>,
    pub ae_wall_time_s: f64,
}

/// A checkpoint read back.
#[derive(Deserialize)]
pub struct Body {
    pub engine: EngineSnapshot,
    pub membrane: Option<Membrane>,
    pub test: TestState,
    pub ae: Option<AeMonitorState>,
    pub ae_wall_time_s: f64,
}

fn err(path: &Path, what: impl std::fmt::Display) -> RunError {
    RunError::Checkpoint(format!("{}: {what}", path.display()))
}

/// Write the checkpoint of the test at `confining_pa` into `dir`, atomically. Returns its size
/// in bytes.
pub fn write(
    dir: &Path,
    scene_hash: &str,
    confining_pa: f64,
    body: &BodyRef,
) -> Result<u64, RunError> {
    let path = dir.join(FILE);
    let tmp: PathBuf = dir.join(format!("{FILE}.tmp"));
    let mut bytes = MAGIC.to_vec();
    bytes = postcard::to_extend(&Header::this(scene_hash, confining_pa), bytes)
        .map_err(|e| err(&path, format!("encoding: {e}")))?;
    bytes = postcard::to_extend(body, bytes).map_err(|e| err(&path, format!("encoding: {e}")))?;
    let written = std::fs::File::create(&tmp).and_then(|mut f| {
        f.write_all(&bytes)?;
        f.sync_all()
    });
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp); // a full disk is not kept full by a partial file
        return Err(err(&tmp, e));
    }
    std::fs::rename(&tmp, &path).map_err(|e| err(&path, e))?;
    Ok(bytes.len() as u64)
}

/// The checkpoint in `dir`, if there is one: `None` without a file; an error for a file that is
/// not a checkpoint of this format, version, scene and pressure, or does not decode.
pub fn read(dir: &Path, scene_hash: &str, confining_pa: f64) -> Result<Option<Body>, RunError> {
    let path = dir.join(FILE);
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(err(&path, e)),
    };
    let rest = bytes
        .strip_prefix(&MAGIC[..])
        .ok_or_else(|| err(&path, "not a demae checkpoint (no magic bytes)"))?;
    let (h, rest): (Header, &[u8]) = postcard::take_from_bytes(rest)
        .map_err(|e| err(&path, format!("unreadable header: {e}")))?;
    let want = Header::this(scene_hash, confining_pa);
    if h.format != want.format || h.demae != want.demae {
        return Err(err(
            &path,
            format!(
                "written by demae {} (checkpoint format {}); this is demae {} (format {}): run the test again without --resume, or with that version",
                h.demae, h.format, want.demae, want.format
            ),
        ));
    }
    if h.build != want.build {
        return Err(err(
            &path,
            "written by another build of demae (the code changed since, or a debug build against a release one); resume with the executable that started the run, or run the test again without --resume",
        ));
    }
    if h.scene_hash != want.scene_hash {
        return Err(err(
            &path,
            "taken with another scene or other settings; resume with the ones the run was started with",
        ));
    }
    if h.confining_pa.to_bits() != confining_pa.to_bits() {
        return Err(err(
            &path,
            format!(
                "taken at σ3 = {} MPa, not {} MPa",
                h.confining_pa * 1e-6,
                confining_pa * 1e-6
            ),
        ));
    }
    let body: Body =
        postcard::from_bytes(rest).map_err(|e| err(&path, format!("unreadable body: {e}")))?;
    Ok(Some(body))
}

/// Remove the checkpoint in `dir` (the test finished: its outputs are the result).
pub fn remove(dir: &Path) -> Result<(), RunError> {
    let path = dir.join(FILE);
    match std::fs::remove_file(&path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(err(&path, e)),
    }
}
