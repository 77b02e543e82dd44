//! Packs are cached on disk, keyed by every parameter that shapes them, so that runs at other
//! confining pressures (or repeated runs) reuse the same pack instead of packing again.

use super::pack::{cylinder_pack, CylinderPackSpec, PackReport};
use crate::engine::{EngineError, Particles, Vec3};
use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Bumped when the packing algorithm changes, so that old caches are not reused (3: the carved
/// genesis; the genesis mode is in the key through the spec's JSON).
const PACK_VERSION: u32 = 3;

#[derive(Serialize, Deserialize)]
struct CachedPack {
    version: u32,
    key: String,
    report: PackReport,
    /// x, y, z, r [m] per sphere.
    spheres: Vec<[f64; 4]>,
    /// [`checksum`] of the key and the spheres: a file whose numbers were changed (a bad disk, a
    /// partial copy that still parses) is detected and rebuilt, never trusted.
    checksum: String,
}

/// FNV-1a 64-bit over the key and the bits of every sphere's numbers.
fn checksum(key: &str, spheres: &[[f64; 4]]) -> String {
    let mut h = crate::hash::Fnv::default();
    h.eat(key.as_bytes());
    for s in spheres {
        for v in s {
            h.eat(&v.to_bits().to_le_bytes());
        }
    }
    h.hex()
}

/// FNV-1a 64-bit hash of the spec's JSON: stable across runs and platforms.
fn pack_key(spec: &CylinderPackSpec) -> String {
    let text = format!(
        "v{PACK_VERSION}:{}",
        serde_json::to_string(spec).unwrap_or_default()
    );
    crate::hash::fnv_hex(text.as_bytes())
}

pub fn cache_path(dir: &Path, spec: &CylinderPackSpec) -> PathBuf {
    dir.join(format!("pack-{}.json", pack_key(spec)))
}

/// The pack for `spec`: read from `dir` if it is there, else made and written there (atomically:
/// a temporary file renamed into place, so an interrupted run leaves no half file).
/// Returns the particles, the packing report, and whether it came from the cache.
pub fn cached_pack(
    spec: &CylinderPackSpec,
    dir: &Path,
    threads: Option<usize>,
) -> Result<(Particles, PackReport, bool), anyhow::Error> {
    let path = cache_path(dir, spec);
    // the folder first: a bad one is refused before a pack of minutes, not after
    let folder = |what: &str| format!("--cache {}: cannot {what} the pack cache", dir.display());
    std::fs::create_dir_all(dir).with_context(|| folder("make the folder of"))?;
    if let Ok(text) = std::fs::read_to_string(&path) {
        match serde_json::from_str::<CachedPack>(&text) {
            Ok(c)
                if c.version == PACK_VERSION
                    && c.key == pack_key(spec)
                    && c.checksum == checksum(&c.key, &c.spheres) =>
            {
                let mut p = Particles::new();
                for s in &c.spheres {
                    p.add_sphere(Vec3::new(s[0], s[1], s[2]), s[3], spec.density);
                }
                return Ok((p, c.report, true));
            }
            _ => log::warn!(
                "pack cache {} is stale, truncated or corrupted (version, key or checksum): packing again",
                path.display()
            ),
        }
    }
    let (p, report): (Particles, PackReport) = cylinder_pack(spec, threads)
        .map_err(|e: EngineError| anyhow::anyhow!("packing failed: {e}"))?;
    let spheres: Vec<[f64; 4]> = (0..p.len())
        .map(|i| [p.pos[i].x, p.pos[i].y, p.pos[i].z, p.radius[i]])
        .collect();
    let key = pack_key(spec);
    let c = CachedPack {
        version: PACK_VERSION,
        checksum: checksum(&key, &spheres),
        key,
        report,
        spheres,
    };
    // a name of this process and call: two runs packing the same spec at once do not share it
    static CALLS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = path.with_extension(format!("json.tmp.{}.{n}", std::process::id()));
    std::fs::write(&tmp, serde_json::to_vec(&c)?).with_context(|| folder("write"))?;
    std::fs::rename(&tmp, &path).with_context(|| folder("write"))?;
    // `cylinder_pack` made its spheres from these centres and radii as the read above does: a
    // fresh pack and a cached one are bit-identical
    Ok((p, c.report, false))
}
