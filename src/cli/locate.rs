//! `demae locate`: locate events from a picks file, or run the known-source check.
//!
//! ```text
//! demae locate --sensors sensors/paper-six.toml --picks picks.csv --out located.csv
//! demae locate --sensors sensors/paper-six.toml --known-sources grid --out resolution.csv
//! ```

use anyhow::{bail, Context};
use demae::output::sensor_files::{plot_resolution_png, save_located_csv, save_resolution_csv};
use demae::sensors::known::{grid_sources, resolution_map};
use demae::sensors::locate::{LocateConfig, LocateStatus, Locator, ELLIPSOID_CONFIDENCE};
use demae::sensors::picks::{
    group_by_event, parse_origins_mm, parse_picks, parse_points_mm, LocatedEvent,
};
use demae::sensors::stats::{median, quantile};
use demae::sensors::travel::vp_from_elastic;
use demae::sensors::{SensorArray, Specimen};
use std::collections::HashMap;
use std::path::PathBuf;

/// Arguments of `demae locate`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct LocateArgs {
    /// Sensor array file (TOML, positions in mm), e.g. sensors/paper-six.toml.
    #[arg(long)]
    pub sensors: PathBuf,
    /// Picks CSV, one row per hit: event_id,sensor_id,arrival_s and optionally amplitude_db.
    #[arg(
        long,
        required_unless_present = "known_sources",
        conflicts_with = "known_sources"
    )]
    pub picks: Option<PathBuf>,
    /// Output CSV: located events (with --picks) or the resolution map (with --known-sources;
    /// the PNG plot goes next to it with extension .png).
    #[arg(long, default_value = "located.csv")]
    pub out: PathBuf,
    /// P-wave velocity in m/s. If absent: vp = sqrt(E(1-nu)/(rho(1+nu)(1-2nu))) from
    /// --e-gpa, --nu, --density-kg-m3.
    #[arg(long)]
    pub vp_m_s: Option<f64>,
    /// Young's modulus in GPa for the default vp (paper's average, section 3.1).
    #[arg(long, default_value_t = 21.34)]
    pub e_gpa: f64,
    /// Poisson's ratio for the default vp (mean of the paper's Table 1).
    #[arg(long, default_value_t = 0.208)]
    pub nu: f64,
    /// Bulk density in kg/m3 for the default vp (our assumption; the paper gives none).
    #[arg(long, default_value_t = 2500.0)]
    pub density_kg_m3: f64,
    /// Specimen radius in mm (paper: 25).
    #[arg(long, default_value_t = 25.0)]
    pub radius_mm: f64,
    /// Specimen height in mm (paper: 100).
    #[arg(long, default_value_t = 100.0)]
    pub height_mm: f64,
    /// Pick standard deviation in us: the a-priori sigma of the covariance, and the noise of the
    /// known-source check (0: exact arrivals).
    #[arg(long, default_value_t = 0.2)]
    pub pick_sigma_us: f64,
    /// CSV of known origins (event_id,x_mm,y_mm,z_mm; or a run's events.csv, its `id` column) to
    /// compare located events against.
    #[arg(long)]
    pub origins: Option<PathBuf>,
    /// Known-source check: `grid` (a grid through the specimen) or a CSV of x_mm,y_mm,z_mm.
    #[arg(long)]
    pub known_sources: Option<String>,
    /// Grid spacing of the known-source grid in mm.
    #[arg(long, default_value_t = 5.0)]
    pub grid_spacing_mm: f64,
    /// Noisy trials per known source.
    #[arg(long, default_value_t = 10)]
    pub trials: usize,
    /// Seed of the pick noise (Xoshiro256PlusPlus).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Vertical (along the core axis) P-wave velocity in m/s: an elliptically anisotropic core
    /// (bedding normal to the axis); --vp-m-s is then the horizontal one.
    #[arg(long)]
    pub vp_vertical_m_s: Option<f64>,
    /// Fit the velocity from the picks themselves (joint fit over the events, started from the
    /// given or default velocity) before locating: `isotropic` or `elliptical`. The fit, with its
    /// uncertainty, goes to velocity_fit.json beside --out.
    #[arg(long, value_parser = ["isotropic", "elliptical"])]
    pub fit_velocity: Option<String>,
    /// Largest 95 % semi-axis of a located event in mm; beyond it: poorly constrained.
    #[arg(long, default_value_t = 3.0)]
    pub max_semi_axis_mm: f64,
    /// Blunder guard in us: an event is poorly constrained when a pick error of this size in
    /// one of its picks would go undetected and move it more than 5 mm (0: no guard).
    #[arg(long, default_value_t = 5.0)]
    pub blunder_guard_us: f64,
    /// Keep every pick (no outlier rejection).
    #[arg(long)]
    pub no_reject: bool,
}

/// Run `demae locate`. Prints a summary to stdout; errors name the file, row, field and value.
pub fn run(args: &LocateArgs) -> anyhow::Result<()> {
    let specimen = Specimen::from_mm(args.radius_mm, args.height_mm)?;
    let array = SensorArray::from_file(&args.sensors, &specimen)?;
    let (vp, vp_note) = match args.vp_m_s {
        Some(v) => (v, format!("vp = {v:.1} m/s (--vp-m-s)")),
        None => {
            let v = vp_from_elastic(args.e_gpa * 1e9, args.nu, args.density_kg_m3)?;
            (
                v,
                format!(
                    "vp = {v:.1} m/s = sqrt(E(1-nu)/(rho(1+nu)(1-2nu))) with E = {} GPa, nu = {}, \
                     rho = {} kg/m3",
                    args.e_gpa, args.nu, args.density_kg_m3
                ),
            )
        }
    };
    if !args.pick_sigma_us.is_finite() || args.pick_sigma_us < 0.0 {
        bail!(
            "--pick-sigma-us must be a finite number >= 0, got {}",
            args.pick_sigma_us
        );
    }
    let sigma = args.pick_sigma_us * 1e-6;
    let mut cfg = LocateConfig::new(vp, specimen);
    cfg.pick_sigma_s = Some(sigma).filter(|s| *s > 0.0);
    cfg.vp_vertical_m_s = args.vp_vertical_m_s;
    cfg.max_semi_axis_m = args.max_semi_axis_mm * 1e-3;
    cfg.blunder_s = args.blunder_guard_us * 1e-6;
    cfg.reject_outliers = !args.no_reject;
    let locator = Locator::new(cfg)?;
    println!(
        "array `{}`: {} sensors; {vp_note}",
        array.name,
        array.sensors.len()
    );

    if let Some(ks) = &args.known_sources {
        let sources = if ks == "grid" {
            if !args.grid_spacing_mm.is_finite() || args.grid_spacing_mm <= 0.0 {
                bail!(
                    "--grid-spacing-mm must be a finite number > 0, got {}",
                    args.grid_spacing_mm
                );
            }
            grid_sources(&specimen, args.grid_spacing_mm * 1e-3)
        } else {
            let text = std::fs::read_to_string(ks).with_context(|| format!("reading {ks}"))?;
            parse_points_mm(&text)
                .with_context(|| format!("in {ks}"))?
                .into_iter()
                .map(|(_, p)| p)
                .collect()
        };
        let map = resolution_map(&sources, &array, &locator, sigma, args.trials, args.seed);
        save_resolution_csv(&args.out, &map)?;
        let png = args.out.with_extension("png");
        plot_resolution_png(&png, &map, &array, &specimen)?;
        println!(
            "known sources: {} positions x {} trials, pick sigma {} us: location error \
             median {:.4} mm, p90 {:.4} mm, {:.1} % converged; wrote {} and {}",
            map.points.len(),
            map.points.first().map(|p| p.n_trials).unwrap_or(0),
            args.pick_sigma_us,
            map.median_error_m * 1e3,
            map.p90_error_m * 1e3,
            map.share_converged * 100.0,
            args.out.display(),
            png.display()
        );
        return Ok(());
    }

    let Some(picks_path) = &args.picks else {
        bail!("give --picks FILE or --known-sources grid|FILE");
    };
    let text = std::fs::read_to_string(picks_path)
        .with_context(|| format!("reading {}", picks_path.display()))?;
    let hits =
        parse_picks(&text, &array).with_context(|| format!("in {}", picks_path.display()))?;
    let origins: HashMap<u64, nalgebra::Vector3<f64>> = match &args.origins {
        Some(p) => {
            let t =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            let pts = parse_origins_mm(&t).with_context(|| format!("in {}", p.display()))?;
            pts.into_iter().collect()
        }
        None => HashMap::new(),
    };
    let groups = group_by_event(&hits);
    let locator = match &args.fit_velocity {
        Some(model) => fit_velocity_of(args, &cfg, &groups, &array, model)?,
        None => locator,
    };
    let mut located = Vec::new();
    for (id, h) in groups {
        let loc = locator.locate_hits(&h, &array);
        let origin = origins.get(&id).copied();
        located.push(LocatedEvent::new(id, loc, origin));
    }
    save_located_csv(&args.out, &located)?;
    let mut counts: HashMap<&str, usize> = HashMap::new();
    for e in &located {
        *counts.entry(e.status().as_str()).or_default() += 1;
    }
    let mut c: Vec<_> = counts.into_iter().collect();
    c.sort();
    let errs: Vec<f64> = located
        .iter()
        .filter(|e| e.status() == LocateStatus::Located)
        .filter_map(|e| e.distance_to_origin_m)
        .collect();
    println!(
        "{} events: {}; error ellipsoid semi-axes at {:.0} % confidence; wrote {}",
        located.len(),
        c.iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect::<Vec<_>>()
            .join(", "),
        ELLIPSOID_CONFIDENCE * 100.0,
        args.out.display()
    );
    if let (Some(m), Some(p)) = (median(&errs), quantile(&errs, 0.9)) {
        println!(
            "distance to known origin over {} located events: median {:.4} mm, p90 {:.4} mm",
            errs.len(),
            m * 1e3,
            p * 1e3
        );
    }
    Ok(())
}

/// `--fit-velocity`: fit, print, write velocity_fit.json beside --out, and return the locator
/// with the fitted velocity.
fn fit_velocity_of(
    args: &LocateArgs,
    cfg: &LocateConfig,
    groups: &[(u64, Vec<demae::sensors::Hit>)],
    array: &SensorArray,
    model: &str,
) -> anyhow::Result<Locator> {
    use demae::sensors::{fit_velocity, FitModel, Observation};
    let model = if model == "elliptical" {
        FitModel::Elliptical
    } else {
        FitModel::Isotropic
    };
    if let (FitModel::Isotropic, Some(v)) = (model, args.vp_vertical_m_s) {
        anyhow::bail!(
            "--fit-velocity isotropic with --vp-vertical-m-s {v}: an isotropic fit has one speed; \
             use --fit-velocity elliptical to fit both, or leave out --vp-vertical-m-s"
        );
    }
    let events: Vec<Vec<Observation>> = groups
        .iter()
        .map(|(_, h)| {
            h.iter()
                .filter(|h| h.recorded)
                .filter_map(|h| {
                    array.index_of(&h.sensor_id).map(|i| Observation {
                        sensor: array.sensors[i].position,
                        arrival_s: h.arrival_s,
                    })
                })
                .collect()
        })
        .collect();
    let fit = fit_velocity(cfg, &events, model)?;
    match (fit.vp_vertical_m_s, fit.vp_vertical_sigma_m_s) {
        (Some(vz), Some(sz)) => println!(
            "velocity fitted from the picks: v_h = {:.1} ± {:.1} m/s, v_z = {vz:.1} ± {sz:.1} m/s \
             (correlation {:.2}), {} events, {} picks, a-posteriori pick sigma {:.3} us",
            fit.vp_m_s,
            fit.vp_sigma_m_s,
            fit.correlation.unwrap_or(f64::NAN),
            fit.n_events,
            fit.n_picks,
            fit.pick_sigma_posterior_s * 1e6
        ),
        _ => println!(
            "velocity fitted from the picks: vp = {:.1} ± {:.1} m/s, {} events, {} picks, \
             a-posteriori pick sigma {:.3} us",
            fit.vp_m_s,
            fit.vp_sigma_m_s,
            fit.n_events,
            fit.n_picks,
            fit.pick_sigma_posterior_s * 1e6
        ),
    }
    let path = args.out.with_file_name("velocity_fit.json");
    std::fs::write(&path, serde_json::to_string_pretty(&fit)?)
        .with_context(|| format!("writing {}", path.display()))?;
    let mut c = *cfg;
    c.vp_m_s = fit.vp_m_s;
    c.vp_vertical_m_s = fit.vp_vertical_m_s;
    Ok(Locator::new(c)?)
}
