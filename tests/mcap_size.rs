//! Measured bytes per sphere, crack, event, state sample and membrane frame at the default
//! settings, and from them the size of a full paper-resolution run (12,000 spheres), which must
//! stay under the 200 MB budget. Files are written to memory; the numbers are printed
//! (`cargo test --test mcap_size -- --nocapture`).

use demae::output::mcap::{
    CrackGlyph, EventGlyph, LocatedGlyph, McapLogger, McapOptions, ParticleView, TestState,
};
use foxglove::{messages::SceneUpdate, Decode};
use std::io::Cursor;

const R: f64 = 0.025;
const H: f64 = 0.1;
const N: usize = 12_000;

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn file_bytes(opts: McapOptions, body: impl FnOnce(&mut McapLogger<Cursor<Vec<u8>>>)) -> f64 {
    let mut log = McapLogger::new(Cursor::new(Vec::new()), opts).unwrap();
    body(&mut log);
    let (_, w) = log.finish_into_inner().unwrap();
    let w = w.expect("a file writer");
    w.into_inner().len() as f64
}

/// A specimen of 12,000 spheres, radii 1.0–1.66 mm (mean 1.33 mm, the paper's resolution).
fn specimen(rng: &mut Rng) -> (Vec<[f64; 3]>, Vec<f64>) {
    let mut p = Vec::with_capacity(N);
    let mut r = Vec::with_capacity(N);
    while p.len() < N {
        let (x, y) = (R * (2.0 * rng.next() - 1.0), R * (2.0 * rng.next() - 1.0));
        if x * x + y * y <= R * R {
            p.push([x, y, H * rng.next()]);
            r.push(1.0e-3 + 0.66e-3 * rng.next());
        }
    }
    (p, r)
}

/// Bytes per particle frame and the number of spheres drawn, for a view. Every particle moves
/// by the axial strain plus a ±5 µm jitter each frame (more than a real test moves between
/// frames near the bottom platen), so nothing compresses across frames for free.
fn particle_frame_bytes(view: ParticleView, frames: usize) -> (f64, usize) {
    let mut rng = Rng(1);
    let (p0, radii) = specimen(&mut rng);
    let opts = || McapOptions {
        particle_view: view.clone(),
        scene_interval_s: 0.0,
        ..McapOptions::default()
    };
    let empty = file_bytes(opts(), |_| {});
    let mut shown = 0;
    let full = file_bytes(opts(), |log| {
        for f in 0..frames {
            let strain = 1e-4 * f as f64;
            let pos: Vec<[f64; 3]> = p0
                .iter()
                .map(|p| {
                    let j = 5e-6 * (2.0 * rng.next() - 1.0);
                    [p[0] + j, p[1] - j, p[2] * (1.0 - strain) + j]
                })
                .collect();
            let disp: Vec<f64> = pos
                .iter()
                .zip(&p0)
                .map(|(a, b)| (a[2] - b[2]).abs())
                .collect();
            assert!(log
                .log_particles(f as f64 * 2e-4, &pos, &radii, &disp, "displacement_m")
                .unwrap());
        }
    });
    if let ParticleView::All = view {
        shown = N;
    } else if shown == 0 {
        // Count the drawn spheres: one more frame on a fresh logger, read back.
        let mut log = McapLogger::new(Cursor::new(Vec::new()), opts()).unwrap();
        log.log_particles(0.0, &p0, &radii, &[], "none").unwrap();
        let (_, w) = log.finish_into_inner().unwrap();
        let bytes = w.expect("a file writer").into_inner();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            if m.channel.topic == "/specimen/particles" {
                let v = <SceneUpdate as Decode>::decode(&m.data[..]).unwrap();
                shown = v.entities[0].spheres.len();
            }
        }
    }
    ((full - empty) / frames as f64, shown)
}

#[test]
fn size_budget_of_a_full_run_at_defaults() {
    let (surface_frame, surface_n) = particle_frame_bytes(ParticleView::default(), 8);
    let (all_frame, _) = particle_frame_bytes(ParticleView::All, 4);

    // Cracks: 10,000 in 100 batches over 50 ms, with the default snapshots (every 1 ms), and
    // without snapshots.
    let empty = file_bytes(McapOptions::default(), |_| {});
    let cracks = 10_000usize;
    let crack_run = |opts: McapOptions| {
        let mut rng = Rng(2);
        file_bytes(opts, |log| {
            let mut id = 0;
            for b in 0..100 {
                let batch: Vec<CrackGlyph> = (0..cracks / 100)
                    .map(|_| {
                        id += 1;
                        CrackGlyph {
                            id,
                            position: [
                                R * (rng.next() - 0.5),
                                R * (rng.next() - 0.5),
                                H * rng.next(),
                            ],
                            normal: [rng.next() - 0.5, rng.next() - 0.5, rng.next() - 0.5],
                            radius: 0.8e-3 + 0.4e-3 * rng.next(),
                            tensile: rng.next() < 0.7,
                        }
                    })
                    .collect();
                log.log_cracks((b + 1) as f64 * 5e-4, &batch).unwrap();
            }
        })
    };
    let per_crack = (crack_run(McapOptions::default()) - empty) / cracks as f64;
    let no_snap = McapOptions {
        crack_snapshot_interval_s: None,
        ..McapOptions::default()
    };
    let per_crack_increment = (crack_run(no_snap) - empty) / cracks as f64;
    let mut rng = Rng(3);

    // AE: 3,000 events, each with its located event.
    let events = 3_000usize;
    let ev_file = file_bytes(McapOptions::default(), |log| {
        for k in 0..events {
            let t = k as f64 * 1.6e-5;
            let c = [
                R * (rng.next() - 0.5),
                R * (rng.next() - 0.5),
                H * rng.next(),
            ];
            let mw = -8.0 + 2.0 * rng.next();
            log.log_events(
                t,
                &[EventGlyph {
                    id: k as u64,
                    position: c,
                    magnitude: mw,
                }],
            )
            .unwrap();
            let l = [
                c[0] + 2e-3 * rng.next(),
                c[1] + 2e-3 * rng.next(),
                c[2] + 3e-3 * rng.next(),
            ];
            log.log_located(
                t,
                &[LocatedGlyph {
                    id: k as u64,
                    located: l,
                    origin: c,
                    magnitude: mw,
                }],
            )
            .unwrap();
        }
    });
    let per_event = (ev_file - empty) / events as f64;

    // State: 5,000 samples with every field set.
    let states = 5_000usize;
    let st_file = file_bytes(McapOptions::default(), |log| {
        for k in 0..states {
            let e = k as f64 * 2e-6;
            let s = TestState {
                step: k as u64 * 100,
                stage: 1,
                axial_strain: e,
                lateral_strain: -0.3 * e + 1e-7 * rng.next(),
                volumetric_strain: 0.4 * e,
                axial_stress: 1e7 + 1e10 * e + 1e4 * rng.next(),
                confining_stress: 1e7 + 1e4 * rng.next(),
                confining_target: 1e7,
                deviatoric_stress: 1e10 * e + 1e4 * rng.next(),
                tensile_cracks: k as u64,
                shear_cracks: k as u64 / 3,
                ae_events: k as u64 / 2,
                ae_rate: 1e5 * rng.next(),
                strain_energy: rng.next(),
                bond_energy: rng.next(),
                kinetic_energy: 1e-3 * rng.next(),
                friction_work: rng.next(),
                damping_work: rng.next(),
                boundary_work: rng.next(),
                released_bond_energy: rng.next(),
            };
            log.log_state(k as f64 * 1e-5, &s).unwrap();
        }
    });
    let per_state = (st_file - empty) / states as f64;

    // Membrane: 40 × 80 vertices (6,320 triangles), with the default wireframe, and platens.
    let (nth, nz) = (40usize, 80usize);
    let tris: Vec<[u32; 3]> = (0..nz - 1)
        .flat_map(|j| {
            (0..nth).flat_map(move |i| {
                let a = (j * nth + i) as u32;
                let b = (j * nth + (i + 1) % nth) as u32;
                [[a, b, b + nth as u32], [a, b + nth as u32, a + nth as u32]]
            })
        })
        .collect();
    let mem_frames = 10;
    let opts = || McapOptions {
        scene_interval_s: 0.0,
        ..McapOptions::default()
    };
    let mem_empty = file_bytes(opts(), |_| {});
    let mem_file = file_bytes(opts(), |log| {
        for f in 0..mem_frames {
            let bulge = 1e-3 * f as f64;
            let v: Vec<[f64; 3]> = (0..nz)
                .flat_map(|j| {
                    (0..nth).map(move |i| {
                        let a = i as f64 * std::f64::consts::TAU / nth as f64;
                        let z = H * j as f64 / (nz - 1) as f64;
                        let rr = R * (1.0 + bulge * (std::f64::consts::PI * z / H).sin());
                        [rr * a.cos(), rr * a.sin(), z]
                    })
                })
                .collect();
            log.log_membrane(f as f64 * 2e-4, &v, &tris).unwrap();
            log.log_platens(f as f64 * 2e-4, 0.0, H - 1e-5 * f as f64, R)
                .unwrap();
        }
    });
    let per_membrane = (mem_file - mem_empty) / mem_frames as f64;

    // A full paper-resolution test at the defaults: 500 scene frames (the first 150 ms of
    // simulated time: 250 frames at 0.2 ms, then 250 at 0.4 ms), 10,000 cracks, 3,000 events,
    // 5,000 state samples.
    let frames = 500.0;
    let fixed = empty
        + per_crack * 10_000.0
        + per_event * 3_000.0
        + per_state * 5_000.0
        + per_membrane * frames;
    let total = fixed + surface_frame * frames;
    let total_all = fixed + all_frame * frames;
    let mb = 1e6;
    println!(
        "empty file (schemas, metadata, summary): {:.1} kB",
        empty / 1e3
    );
    println!(
        "particles, surface view: {surface_n} of {N} spheres drawn, {:.1} kB/frame = {:.1} B per drawn sphere",
        surface_frame / 1e3,
        surface_frame / surface_n as f64
    );
    println!(
        "particles, all: {:.1} kB/frame = {:.1} B per sphere",
        all_frame / 1e3,
        all_frame / N as f64
    );
    println!("cracks: {per_crack:.1} B per crack (incremental + snapshots every 1 ms over 50 ms); {per_crack_increment:.1} B without snapshots");
    println!("AE: {per_event:.1} B per event (event + located event)");
    println!("state: {per_state:.1} B per sample");
    println!(
        "membrane (3,200 vertices, wireframe) + platens: {:.1} kB per frame",
        per_membrane / 1e3
    );
    println!(
        "full run at defaults (500 scene frames): {:.1} MB; with ParticleView::All: {:.1} MB",
        total / mb,
        total_all / mb
    );
    assert!(
        surface_n > 2_000 && surface_n < 6_000,
        "surface view draws {surface_n}"
    );
    assert!(
        total < 200.0 * mb,
        "default full run {:.1} MB over the 200 MB budget",
        total / mb
    );
}
