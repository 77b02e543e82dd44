//! The synthetic MCAP run of `tests/mcap_demo.rs`: a small triaxial test written through the
//! public logger API only.

use demae::output::foxglove::norm;
use demae::output::mcap::{
    CrackGlyph, EventGlyph, LocatedGlyph, McapLogger, McapOptions, McapSummary, ParticleView,
    Result, SensorGlyph, TestState,
};
use demae::output::LogLevel;
use std::io::{Seek, Write};
use std::path::Path;

/// Write a small synthetic triaxial run to `path`: 400 spheres in a φ50×100 mm cylinder
/// (all drawn), 41 particle, membrane and platen frames over 8 ms of simulated time, cracks
/// accumulating from 3 ms on, AE events, located events, six sensors, 401 state samples and
/// stage-change logs. Used by `tests/mcap_demo.rs` (CI reads the file it leaves); the counts are in
/// [`DemoCounts`].
pub fn write_demo(path: impl AsRef<Path>) -> Result<McapSummary> {
    let opts = McapOptions {
        particle_view: ParticleView::All,
        ..McapOptions::default()
    };
    let mut log = McapLogger::create(path, opts)?;
    demo_into(&mut log)?;
    log.finish()
}

/// Message counts per topic that [`write_demo`] writes.
pub struct DemoCounts;

impl DemoCounts {
    pub const PARTICLES: u64 = 41;
    pub const MEMBRANE: u64 = 41;
    pub const PLATENS: u64 = 41;
    pub const STATE: u64 = 401;
    /// One batch per frame from frame 15 (3 ms) to frame 40.
    pub const CRACK_BATCHES: u64 = 26;
    /// Snapshots at 3, 4, …, 8 ms (the one at 8 ms is the final one).
    pub const CRACK_SNAPSHOTS: u64 = 6;
    pub const CRACKS: u64 = 26 * 6;
    /// One message per event, from frame 16 on, one event every other frame.
    pub const EVENTS: u64 = 13;
    pub const LOCATED: u64 = 13;
    pub const SENSORS: u64 = 1;
    /// Three stage changes and one warning.
    pub const LOG: u64 = 4;
    /// At the start and at the end.
    pub const TF: u64 = 2;
}

/// The synthetic run of [`write_demo`], on any logger.
fn demo_into<W: Write + Seek + Send + 'static>(log: &mut McapLogger<W>) -> Result<()> {
    const R: f64 = 0.025;
    const H: f64 = 0.1;
    const N: usize = 400;
    const FRAMES: usize = 40;
    const DT: f64 = 2e-4; // one frame per 0.2 ms
                          // Deterministic points in the cylinder (splitmix64).
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut rnd = move || {
        seed = seed.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = seed;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut p0 = Vec::with_capacity(N);
    let mut radii = Vec::with_capacity(N);
    while p0.len() < N {
        let (x, y) = (R * (2.0 * rnd() - 1.0), R * (2.0 * rnd() - 1.0));
        if x * x + y * y <= R * R {
            p0.push([x, y, H * rnd()]);
            radii.push(1.0e-3 + 1.5e-3 * rnd());
        }
    }
    let sensors: Vec<SensorGlyph> = (0..6)
        .map(|k| {
            let a = k as f64 * std::f64::consts::PI / 3.0;
            let z = if k % 2 == 0 { 0.03 } else { 0.07 };
            SensorGlyph {
                label: format!("S{}", k + 1),
                position: [R * a.cos(), R * a.sin(), z],
                normal: [-a.cos(), -a.sin(), 0.0],
                diameter: 5e-3,
            }
        })
        .collect();
    log.log_message(0.0, LogLevel::Info, "stage: consolidation to 10 MPa")?;
    log.log_sensors(0.0, &sensors)?;
    let (nth, nz) = (16usize, 11usize);
    let triangles: Vec<[u32; 3]> = (0..nz - 1)
        .flat_map(|j| {
            (0..nth).flat_map(move |i| {
                let a = (j * nth + i) as u32;
                let b = (j * nth + (i + 1) % nth) as u32;
                let c = a + nth as u32;
                let d = b + nth as u32;
                [[a, b, d], [a, d, c]]
            })
        })
        .collect();
    let mut crack_id = 0u64;
    for f in 0..=FRAMES {
        let t = f as f64 * DT;
        let strain = 0.01 * f as f64 / FRAMES as f64; // 1 % axial strain at the end
        let bulge = 0.5 * strain;
        let pos: Vec<[f64; 3]> = p0
            .iter()
            .map(|p| {
                let s = 1.0 + bulge * (std::f64::consts::PI * p[2] / H).sin();
                [p[0] * s, p[1] * s, p[2] * (1.0 - strain)]
            })
            .collect();
        let disp: Vec<f64> = pos
            .iter()
            .zip(&p0)
            .map(|(a, b)| norm([a[0] - b[0], a[1] - b[1], a[2] - b[2]]))
            .collect();
        log.log_particles(t, &pos, &radii, &disp, "displacement_m")?;
        log.log_platens(t, 0.0, H * (1.0 - strain), R)?;
        let verts: Vec<[f64; 3]> = (0..nz)
            .flat_map(|j| {
                (0..nth).map(move |i| {
                    let a = i as f64 * std::f64::consts::TAU / nth as f64;
                    let z = H * j as f64 / (nz - 1) as f64;
                    let rr = R * (1.0 + bulge * (std::f64::consts::PI * z / H).sin());
                    [rr * a.cos(), rr * a.sin(), z * (1.0 - strain)]
                })
            })
            .collect();
        log.log_membrane(t, &verts, &triangles)?;
        if f == 5 {
            log.log_message(t, LogLevel::Info, "stage: axial loading at 0.05 m/s")?;
        }
        if f >= 15 {
            let cracks: Vec<CrackGlyph> = (0..6)
                .map(|k| {
                    crack_id += 1;
                    let a = rnd() * std::f64::consts::TAU;
                    let rr = R * rnd().sqrt() * 0.9;
                    let z = H * (0.2 + 0.6 * rnd()) * (1.0 - strain);
                    CrackGlyph {
                        id: crack_id,
                        position: [rr * a.cos(), rr * a.sin(), z],
                        normal: [rnd() - 0.5, rnd() - 0.5, rnd() - 0.5],
                        radius: 0.8e-3,
                        tensile: k % 3 != 0,
                    }
                })
                .collect();
            log.log_cracks(t, &cracks)?;
        }
        if f >= 16 && f % 2 == 0 {
            let c = [0.005 * (f as f64).cos(), 0.005 * (f as f64).sin(), 0.05];
            let mw = -7.5 + 0.05 * f as f64;
            log.log_events(
                t,
                &[EventGlyph {
                    id: f as u64,
                    position: c,
                    magnitude: mw,
                }],
            )?;
            log.log_located(
                t,
                &[LocatedGlyph {
                    id: f as u64,
                    located: [c[0] + 0.002, c[1] - 0.001, c[2] + 0.003],
                    origin: c,
                    magnitude: mw,
                }],
            )?;
        }
        if f == 30 {
            log.log_message(t, LogLevel::Info, "stage: post-peak")?;
            log.log_message(t, LogLevel::Warning, "confining stress 3 % off target")?;
        }
        // Ten state samples per frame (the last frame has one).
        let samples = if f == FRAMES { 1 } else { 10 };
        for k in 0..samples {
            let ts = t + k as f64 * DT / 10.0;
            let eps = 0.01 * ts / (FRAMES as f64 * DT);
            let cracks = if f >= 15 { (f as u64 - 14) * 6 } else { 0 };
            let state = TestState {
                step: (ts / 1e-8).round() as u64,
                stage: if f < 5 {
                    0
                } else if f < 30 {
                    1
                } else {
                    2
                },
                axial_strain: eps,
                lateral_strain: -0.3 * eps,
                volumetric_strain: 0.4 * eps - 10.0 * eps * eps,
                axial_stress: 10e6 + 8e9 * eps * (1.0 - 40.0 * eps).max(0.2),
                confining_stress: 10e6,
                confining_target: 10e6,
                deviatoric_stress: 8e9 * eps * (1.0 - 40.0 * eps).max(0.2),
                tensile_cracks: cracks * 2 / 3,
                shear_cracks: cracks / 3,
                ae_events: if f >= 16 { (f as u64 - 14) / 2 } else { 0 },
                ae_rate: if f >= 16 { 2500.0 } else { 0.0 },
                strain_energy: 0.5 * eps,
                kinetic_energy: 1e-4 * eps,
                ..TestState::default()
            };
            log.log_state(ts, &state)?;
        }
    }
    Ok(())
}
