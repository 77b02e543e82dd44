//! The speed/accuracy study (`demae tradeoff`): the triaxial test of a scene run over the settings
//! that cost time, one at a time, each against the most accurate value of its own setting (the
//! finest resolution, the smallest timestep, the slowest platens), the others at the scene's
//! values; the cost of each optional feature (AE, sensors, MCAP) against the scene as it is; and
//! the seed-to-seed spread of the scene, so that an error smaller than the spread is not read as
//! a difference. Every run is kept in `DIR/runs/<id>.json` as soon as it ends: a stopped study
//! run again goes on with the runs it has not made; a setting whose scene is one already run
//! (the scene's own values appear in several groups) is not run twice.

use crate::run::{build_specimen, run_test, RunError, RunOptions, TestResults};
use crate::scene::Scene;
use crate::units::Stress;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One run of the study: what was changed, and whether it is its group's reference.
#[derive(Debug, Clone)]
pub struct Setting {
    /// `resolution`, `timestep`, `platen_velocity`, `damping`, `membrane_facet`, `feature`,
    /// `preset`, `seed` (at the scene's settings) or `seed_recommended` (at [`RECOMMENDED`]).
    pub group: &'static str,
    /// The value, as the scene key says it (`R_min 0.8 mm`, `safety 0.5`, `20 mm/s`, ...).
    pub label: String,
    pub reference: bool,
    /// The scene of the run.
    pub scene: Scene,
}

impl Setting {
    /// A file-name-safe id.
    pub fn id(&self) -> String {
        let l: String = self
            .label
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '.' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        format!("{}-{l}", self.group)
    }
}

/// What one run measured.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Outcome {
    pub group: String,
    pub label: String,
    pub reference: bool,
    pub wall_time_s: f64,
    pub particles: usize,
    pub steps: u64,
    pub particle_steps: f64,
    pub q_peak_mpa: f64,
    pub e_gpa: f64,
    pub nu: f64,
    pub strain_at_peak: f64,
    pub tensile: usize,
    pub shear: usize,
    pub platen_imbalance_mean: f64,
    pub single_crack_share: Option<f64>,
    pub mw_mean: Option<f64>,
    pub b_value: Option<f64>,
    pub located_share: Option<f64>,
}

impl Outcome {
    fn of(s: &Setting, t: &TestResults) -> Outcome {
        let m = &t.output.summary;
        let ae = t.ae.as_ref().map(|a| &a.summary);
        Outcome {
            group: s.group.to_string(),
            label: s.label.clone(),
            reference: s.reference,
            wall_time_s: m.wall_time_s,
            particles: m.particles,
            steps: m.steps,
            particle_steps: m.particles as f64 * m.steps as f64,
            q_peak_mpa: m.peak_deviatoric_mpa,
            e_gpa: m.young_modulus_gpa,
            nu: m.poisson_ratio,
            strain_at_peak: m.axial_strain_at_peak,
            tensile: m.tensile_cracks,
            shear: m.shear_cracks,
            platen_imbalance_mean: m.platen_imbalance_mean,
            single_crack_share: ae.map(|a| a.single_crack_fraction),
            mw_mean: ae.and_then(|a| a.mw_mean),
            b_value: ae.and_then(|a| a.b_value.map(|b| b.b)),
            located_share: t.sensors.as_ref().map(|s| s.report.share_located),
        }
    }
}

/// The preset the study recommends, whose seed-to-seed spread it measures (`seed_recommended`);
/// the study's summary says whether it is the fastest preset within the tolerance of `fine`.
pub const RECOMMENDED: &str = "balanced";

/// The settings of the study around `base` (its σ3: the first of its pressures). `quick`: three
/// values per setting, a coarse specimen (for a test of the command itself, not for figures).
pub fn settings(base: &Scene, quick: bool, seeds: usize) -> Result<Vec<Setting>, String> {
    let s3 = *base
        .confining
        .first()
        .ok_or("the scene has no confining pressure")?;
    let mut base = base.clone();
    base.confining = vec![s3];
    base.output.mcap = None;
    base.output.vtk = None;
    let coarse = if quick { 2.0 } else { 1.0 };
    let at = |s: Scene| s.with_resolution(coarse);
    // with_resolution scales the scene's own R_min (at scale 1)
    let r0 = base.rmin / base.resolution_scale * 1e3;
    let mut out = Vec::new();
    // resolution: R_min from 2 mm down; the finest is the reference
    let rmins: &[f64] = if quick {
        &[3.0, 2.5, 2.0]
    } else {
        &[2.0, 1.5, 1.25, 1.0, 0.8, 0.5]
    };
    for (k, &r) in rmins.iter().enumerate() {
        out.push(Setting {
            group: "resolution",
            label: format!("R_min {r} mm"),
            reference: k + 1 == rmins.len(),
            scene: base.clone().with_resolution(r / r0)?,
        });
    }
    let safeties: &[f64] = if quick {
        &[0.5, 0.8, 0.95]
    } else {
        &[0.5, 0.65, 0.8, 0.95]
    };
    for (k, &f) in safeties.iter().enumerate() {
        let mut s = at(base.clone())?;
        s.timestep_safety = f;
        out.push(Setting {
            group: "timestep",
            label: format!("safety {f}"),
            reference: k == 0,
            scene: s,
        });
    }
    let speeds: &[f64] = if quick {
        &[10.0, 20.0, 40.0]
    } else {
        &[5.0, 10.0, 20.0, 40.0, 80.0]
    };
    for (k, &v) in speeds.iter().enumerate() {
        let mut s = at(base.clone())?;
        s.platen_velocity = v * 1e-3;
        out.push(Setting {
            group: "platen_velocity",
            label: format!("{v} mm/s"),
            reference: k == 0,
            scene: s,
        });
    }
    for &a in &[0.5, 0.7, 0.9] {
        let mut s = at(base.clone())?;
        s.damping = a;
        out.push(Setting {
            group: "damping",
            label: format!("{a}"),
            reference: (a - base.damping).abs() < 1e-12,
            scene: s,
        });
    }
    // membrane facets: edge in mean sphere diameters (the scene's default 1); the finest is the
    // reference
    let facets: &[f64] = if quick {
        &[0.5, 1.0]
    } else {
        &[0.5, 0.75, 1.0, 1.5]
    };
    for (k, &f) in facets.iter().enumerate() {
        let mut s = at(base.clone())?;
        let mean_d = s.rmin * (1.0 + s.ratio);
        s.membrane_facet = Some(f * mean_d);
        out.push(Setting {
            group: "membrane_facet",
            label: format!("{f} d"),
            reference: k == 0,
            scene: s,
        });
    }
    // features: the scene as it is (the reference), without AE (and so without sensors), without
    // sensors, with MCAP, with the full energy books (and their balance's watch)
    let full = at(base.clone())?;
    let mut no_ae = full.clone();
    no_ae.ae = None;
    no_ae.sensors = None;
    let mut no_sensors = full.clone();
    no_sensors.sensors = None;
    let mut mcap = full.clone();
    mcap.output.mcap = Some(crate::scene::McapSettings {
        all_particles: false,
        color: crate::scene::McapColor::Displacement,
    });
    let mut books = full.clone();
    books.energy_books = true;
    let mut wall = full.clone();
    wall.lateral = crate::scene::Lateral::RigidWall;
    for (label, s, r) in [
        ("as the scene", full.clone(), true),
        ("no AE, no sensors", no_ae, false),
        ("no sensors", no_sensors, false),
        ("with MCAP", mcap, false),
        ("energy books", books, false),
        ("rigid lateral wall", wall, false),
    ] {
        out.push(Setting {
            group: "feature",
            label: label.into(),
            reference: r,
            scene: s,
        });
    }
    // the presets, each against `fine`
    for (k, p) in ["fine", "paper", "fast", "balanced"]
        .into_iter()
        .enumerate()
    {
        out.push(Setting {
            group: "preset",
            label: p.into(),
            reference: k == 0,
            scene: full.clone().with_preset(p)?,
        });
    }
    // the seed-to-seed spread at the scene's settings and at the recommended preset
    let recommended = full.clone().with_preset(RECOMMENDED)?;
    for (group, scene) in [("seed", &full), ("seed_recommended", &recommended)] {
        for k in 0..seeds {
            let mut s = scene.clone();
            s.seed = base.seed + k as u64;
            out.push(Setting {
                group,
                label: format!("seed {}", s.seed),
                reference: k == 0,
                scene: s,
            });
        }
    }
    Ok(out)
}

/// Run (or read back) every setting; `DIR/runs/<id>/` holds each run's files, `DIR/runs/<id>.json`
/// its outcome. `say` is told of each run as it ends.
pub fn run_study(
    settings: &[Setting],
    dir: &Path,
    cache: Option<PathBuf>,
    threads: Option<usize>,
    say: &dyn Fn(&str),
) -> Result<Vec<Outcome>, RunError> {
    let runs = dir.join("runs");
    std::fs::create_dir_all(&runs).map_err(|source| RunError::Folder {
        path: runs.clone(),
        source,
    })?;
    let mut out: Vec<Outcome> = Vec::new();
    // a setting whose scene is one already run (the scene's own values come up in every group)
    // takes that run's outcome
    let mut seen: Vec<(String, usize)> = Vec::new();
    for s in settings {
        let hash = crate::run::scene_hash(&s.scene)?;
        if let Some(&(_, k)) = seen.iter().find(|(h, _)| *h == hash) {
            let mut o = out[k].clone();
            (o.group, o.label, o.reference) = (s.group.to_string(), s.label.clone(), s.reference);
            say(&format!(
                "{} {}: the same run as {} {}",
                s.group, s.label, out[k].group, out[k].label
            ));
            out.push(o);
            continue;
        }
        seen.push((hash, out.len()));
        let json = runs.join(format!("{}.json", s.id()));
        if let Some(mut o) = std::fs::read_to_string(&json)
            .ok()
            .and_then(|t| serde_json::from_str::<Outcome>(&t).ok())
        {
            // which run is its group's reference is the study's, not the kept file's (a group
            // that gained a finer value has a new reference)
            (o.group, o.label, o.reference) = (s.group.to_string(), s.label.clone(), s.reference);
            say(&format!("{} {}: kept", s.group, s.label));
            out.push(o);
            continue;
        }
        let run_dir = runs.join(s.id());
        std::fs::create_dir_all(&run_dir).map_err(|source| RunError::Folder {
            path: run_dir.clone(),
            source,
        })?;
        let opts = RunOptions {
            threads,
            cache: cache.clone(),
            ..Default::default()
        };
        let specimen = build_specimen(&s.scene, &opts)?;
        let s3: Stress = s.scene.confining[0];
        let t = run_test(&s.scene, &specimen, s3, &opts, Some(&run_dir))?;
        if let Err(reason) = crate::run::integrity(&s.scene, &t.output.summary) {
            return Err(RunError::TestFailed {
                sigma3_mpa: s3.mpa(),
                reason: format!("{} {}: {reason}", s.group, s.label),
                dir: Some(run_dir),
            });
        }
        let o = Outcome::of(s, &t);
        say(&format!(
            "{} {}: {} spheres, {:.1} s, q_peak {:.2} MPa, E {:.2} GPa",
            s.group, s.label, o.particles, o.wall_time_s, o.q_peak_mpa, o.e_gpa
        ));
        let text =
            serde_json::to_string_pretty(&o).map_err(|e| RunError::Checkpoint(e.to_string()))?;
        std::fs::write(&json, text).map_err(|source| RunError::Folder {
            path: json.clone(),
            source,
        })?;
        out.push(o);
    }
    Ok(out)
}

/// The relative error of `x` against `r` (absolute for ν), in %.
pub fn rel(x: f64, r: f64) -> f64 {
    100.0 * (x / r - 1.0)
}

/// An outcome against its group's reference: (speed-up, q_peak error %, E error %).
pub fn against(o: &Outcome, r: &Outcome) -> (f64, f64, f64) {
    (
        r.wall_time_s / o.wall_time_s.max(1e-9),
        rel(o.q_peak_mpa, r.q_peak_mpa),
        rel(o.e_gpa, r.e_gpa),
    )
}

/// The reference of each group.
pub fn reference<'a>(all: &'a [Outcome], group: &str) -> Option<&'a Outcome> {
    all.iter().find(|o| o.group == group && o.reference)
}

/// Per group, the fastest setting whose q_peak and E are within `tol` % of its reference.
pub fn fastest_within(all: &[Outcome], group: &str, tol: f64) -> Option<Outcome> {
    let r = reference(all, group)?;
    all.iter()
        .filter(|o| o.group == group)
        .filter(|o| {
            let (_, dq, de) = against(o, r);
            dq.abs() <= tol && de.abs() <= tol
        })
        .min_by(|a, b| a.wall_time_s.total_cmp(&b.wall_time_s))
        .cloned()
}

/// The points of `pts` (cost, error) on the Pareto front: no other point is both cheaper and
/// more accurate.
pub fn pareto(pts: &[(f64, f64)]) -> Vec<bool> {
    pts.iter()
        .map(|&(c, e)| {
            !pts.iter()
                .any(|&(c2, e2)| c2 <= c && e2 <= e && (c2 < c || e2 < e))
        })
        .collect()
}
