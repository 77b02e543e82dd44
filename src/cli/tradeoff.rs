//! `demae tradeoff`: the speed/accuracy study ([`demae::tradeoff`]) and its outputs.

use anyhow::{bail, Context};
use demae::scene::Scene;
use demae::tradeoff::{
    against, fastest_within, pareto, reference, run_study, settings, Outcome, RECOMMENDED,
};
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct TradeoffArgs {
    /// The scene (its first confining pressure is the study's).
    pub scene: PathBuf,
    /// Study folder: every run's files and outcome, tradeoff.csv, tradeoff.md, tradeoff.png.
    #[arg(long)]
    pub out: PathBuf,
    /// Seeds at the scene's settings (the seed-to-seed spread).
    #[arg(long, default_value_t = 5)]
    pub seeds: usize,
    /// Three values per setting on a coarse specimen: a check of the command, not figures.
    #[arg(long)]
    pub quick: bool,
    /// Largest error of q_peak and E [%] a recommended setting may have against the reference.
    #[arg(long, default_value_t = 3.0)]
    pub tolerance_pct: f64,
    #[arg(long)]
    pub threads: Option<usize>,
    /// Folder of cached packs.
    #[arg(long, default_value = "cache")]
    pub cache: PathBuf,
}

pub fn run(a: &TradeoffArgs) -> anyhow::Result<()> {
    if !(a.tolerance_pct > 0.0 && a.tolerance_pct.is_finite()) {
        bail!(
            "--tolerance-pct = {}: must be a positive number",
            a.tolerance_pct
        );
    }
    if a.seeds < 2 {
        bail!("--seeds = {}: at least 2 for a spread", a.seeds);
    }
    let scene = Scene::from_file(&a.scene)?;
    let list = settings(&scene, a.quick, a.seeds).map_err(|e| anyhow::anyhow!("{e}"))?;
    let say = |m: &str| eprintln!("{m}");
    let all = run_study(&list, &a.out, Some(a.cache.clone()), a.threads, &say)?;
    write_csv(&a.out.join("tradeoff.csv"), &all)?;
    let md = markdown(&a.scene, &all, a.tolerance_pct, a.quick);
    std::fs::write(a.out.join("tradeoff.md"), &md)
        .with_context(|| format!("writing {}", a.out.join("tradeoff.md").display()))?;
    plot(&a.out.join("tradeoff.png"), &all)?;
    println!("{md}");
    Ok(())
}

/// Today's date (UTC) as YYYY-MM-DD, from the system clock (Howard Hinnant's days-to-civil).
fn today() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let z = secs.div_euclid(86_400) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}

fn write_csv(path: &std::path::Path, all: &[Outcome]) -> anyhow::Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("writing {}", path.display()))?;
    for o in all {
        w.serialize(o)?;
    }
    w.flush()?;
    Ok(())
}

/// The errors of every measured figure against the group's reference, one row per run.
fn markdown(scene: &std::path::Path, all: &[Outcome], tol: f64, quick: bool) -> String {
    let mut s = String::new();
    let machine = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let date = today();
    let _ = writeln!(
        s,
        "# Speed against accuracy: `demae tradeoff {}`{}\n\nMachine: {machine}, {cores} threads; {date}; written by demae {} (`demae tradeoff`, which regenerates this file from the runs it keeps).\n\nEach setting is changed alone, the others at the scene's values, and compared with the most accurate value of its own group (marked **ref**); errors in % (ν, single-crack share and located share in points; Mw and b as differences). Wall time is the test's own (the pack cached); the work ratio is the reference's particle-steps over the run's, the speed-up a machine that does not vary would measure. A study run again keeps the runs it has (their wall times are from when they ran).\n",
        scene.display(),
        if quick { " --quick (a coarse check, not figures)" } else { "" },
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(s, "| group | setting | spheres | wall (s) | speed-up | work ratio | particle-steps/s | q_peak | E | ν | strain at peak | tensile | shear | single-crack | mean Mw | b | located | platen imbalance |");
    let _ = writeln!(
        s,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for o in all {
        let Some(r) = reference(all, &o.group) else {
            continue;
        };
        let (speed, dq, de) = against(o, r);
        let d = |x: f64, y: f64| format!("{:+.1}", 100.0 * (x / y - 1.0));
        let pts = |x: Option<f64>, y: Option<f64>| match (x, y) {
            (Some(x), Some(y)) => format!("{:+.1}", 100.0 * (x - y)),
            _ => String::new(),
        };
        let diff = |x: Option<f64>, y: Option<f64>| match (x, y) {
            (Some(x), Some(y)) => format!("{:+.2}", x - y),
            _ => String::new(),
        };
        let _ = writeln!(
            s,
            "| {} | {}{} | {} | {:.1} | {:.2} | {:.2} | {:.2e} | {:+.1} | {:+.1} | {:+.3} | {} | {} | {} | {} | {} | {} | {} | {:.4} |",
            o.group,
            o.label,
            if o.reference { " **ref**" } else { "" },
            o.particles,
            o.wall_time_s,
            speed,
            r.particle_steps / o.particle_steps.max(1.0),
            o.particle_steps / o.wall_time_s.max(1e-9),
            dq,
            de,
            o.nu - r.nu,
            d(o.strain_at_peak, r.strain_at_peak),
            d(o.tensile as f64, r.tensile as f64),
            d(o.shear as f64, r.shear as f64),
            pts(o.single_crack_share, r.single_crack_share),
            diff(o.mw_mean, r.mw_mean),
            diff(o.b_value, r.b_value),
            pts(o.located_share, r.located_share),
            o.platen_imbalance_mean,
        );
    }
    // the seed spreads
    for (group, at) in [
        ("seed", "the scene's settings".to_string()),
        (
            "seed_recommended",
            format!("the recommended preset, `{RECOMMENDED}`"),
        ),
    ] {
        seed_spread(&mut s, all, group, &at);
    }
    let _ = writeln!(
        s,
        "\nThe fastest setting of each numerical group with q_peak and E within {tol} % of its reference (damping is a model parameter: reported, not recommended):\n"
    );
    for g in [
        "resolution",
        "timestep",
        "platen_velocity",
        "membrane_facet",
    ] {
        if let (Some(f), Some(r)) = (fastest_within(all, g, tol), reference(all, g)) {
            let (speed, dq, de) = against(&f, r);
            let _ = writeln!(
                s,
                "- {g}: {} ({speed:.2}× the reference's speed; q_peak {dq:+.1} %, E {de:+.1} %)",
                f.label
            );
        }
    }
    presets(&mut s, all, tol);
    if let Some(r) = reference(all, "feature") {
        let walls: Vec<f64> = all
            .iter()
            .filter(|o| o.group == "seed")
            .map(|o| o.wall_time_s)
            .collect();
        let noise = match walls.len() {
            0 | 1 => String::new(),
            _ => {
                let lo = walls.iter().copied().fold(f64::MAX, f64::min);
                let hi = walls.iter().copied().fold(f64::MIN, f64::max);
                format!(" Over the seeds (specimens of the same size) the wall time spans {lo:.1}–{hi:.1} s: a cost within that spread is not measured by one run each.")
            }
        };
        let _ = writeln!(s, "\nThe cost of each optional feature (wall time against the scene as it is, {:.1} s).{noise}\n", r.wall_time_s);
        for o in all.iter().filter(|o| o.group == "feature" && !o.reference) {
            let (_, dq, de) = against(o, r);
            // a feature that changes the model (the rigid wall) says by how much
            let model = if dq.abs() > 1e-9 || de.abs() > 1e-9 {
                format!(
                    " (q_peak {dq:+.1} %, E {de:+.1} %: another boundary, not a numerical setting)"
                )
            } else {
                String::new()
            };
            let _ = writeln!(
                s,
                "- {}: {:+.1} % wall time{model}",
                o.label,
                100.0 * (o.wall_time_s / r.wall_time_s - 1.0)
            );
        }
    }
    s
}

/// The mean and standard deviation of q_peak, E and ν over the runs of a seed group.
fn seed_spread(s: &mut String, all: &[Outcome], group: &str, at: &str) {
    let seeds: Vec<&Outcome> = all.iter().filter(|o| o.group == group).collect();
    if seeds.len() < 2 {
        return;
    }
    let spread = |f: &dyn Fn(&Outcome) -> f64| {
        let v: Vec<f64> = seeds.iter().map(|o| f(o)).collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt();
        (m, sd)
    };
    let (mq, sq) = spread(&|o| o.q_peak_mpa);
    let (me, se) = spread(&|o| o.e_gpa);
    let (mn, sn) = spread(&|o| o.nu);
    let _ = writeln!(
        s,
        "\nSeed to seed ({} seeds at {at}): q_peak {mq:.2} ± {sq:.2} MPa ({:.1} %), E {me:.2} ± {se:.2} GPa ({:.1} %), ν {mn:.3} ± {sn:.3} (standard deviations). An error below these is not a difference.",
        seeds.len(),
        100.0 * sq / mq,
        100.0 * se / me
    );
}

/// The presets against `fine`, and whether the recommended one is the fastest within `tol`.
fn presets(s: &mut String, all: &[Outcome], tol: f64) {
    let Some(r) = reference(all, "preset") else {
        return;
    };
    let _ = writeln!(
        s,
        "\nThe presets (`demae triaxial --preset NAME`) against `{}` ({:.1} s):\n",
        r.label, r.wall_time_s
    );
    for o in all.iter().filter(|o| o.group == "preset" && !o.reference) {
        let (speed, dq, de) = against(o, r);
        let _ = writeln!(
            s,
            "- `{}`: {speed:.2}× faster ({:.2}× fewer particle-steps), q_peak {dq:+.1} %, E {de:+.1} %",
            o.label,
            r.particle_steps / o.particle_steps.max(1.0)
        );
    }
    let best = fastest_within(all, "preset", tol);
    let verdict = match &best {
        Some(b) if b.label == RECOMMENDED => {
            let (speed, _, _) = against(b, r);
            format!(
                "`{RECOMMENDED}`, the recommended preset, is the fastest within {tol} % of `fine` in q_peak and E: {speed:.2}× faster in wall time, {:.2}× fewer particle-steps (the goal: 5×).",
                r.particle_steps / b.particle_steps.max(1.0)
            )
        }
        Some(b) => format!(
            "The fastest preset within {tol} % of `fine` is `{}`, not the recommended `{RECOMMENDED}`: the recommendation needs revising.",
            b.label
        ),
        None => format!("No preset is within {tol} % of `fine`."),
    };
    let _ = writeln!(s, "\n{verdict}");
}

/// Wall time against the larger of the q_peak and E errors, one point per run of the setting
/// groups, the Pareto front marked.
fn plot(path: &std::path::Path, all: &[Outcome]) -> anyhow::Result<()> {
    let mut pts = Vec::new();
    for o in all.iter().filter(|o| {
        [
            "resolution",
            "timestep",
            "platen_velocity",
            "membrane_facet",
            "preset",
        ]
        .contains(&o.group.as_str())
            && !o.reference
    }) {
        if let Some(r) = reference(all, &o.group) {
            let (_, dq, de) = against(o, r);
            pts.push((
                o.wall_time_s,
                dq.abs().max(de.abs()),
                format!("{} {}", o.group, o.label),
            ));
        }
    }
    let front = pareto(&pts.iter().map(|p| (p.0, p.1)).collect::<Vec<_>>());
    demae::output::tradeoff_plot::plot(path, &pts, &front)
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}
