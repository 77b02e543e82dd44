//! Export a scene's specimen to LAMMPS (BPM package), for a same-machine speed comparison of
//! `demae bench --phase intact` against LAMMPS's bonded-particle model (benches/lammps/).
//!
//! ```text
//! cargo run --release --example export_lammps -- specimens/argillaceous-sandstone.toml OUT.data \
//!     [--cache DIR] [--strength-factor F] [--bond-types N] [--atom-types N] [--damping-ratio Z]
//! ```
//!
//! The specimen is built through the library exactly as `demae bench` builds it (the same pack,
//! the same bonds; with `--cache` the pack is read from / written to that folder, default
//! `cache`, as `demae triaxial` does), then written as:
//!
//! * `OUT.data`: a LAMMPS data file, `atom_style bpm/sphere` (Atoms: id molecule-ID type
//!   diameter density x y z; all spheres in molecule 1) and one `Bonds` line per parallel bond;
//! * `OUT.bond_coeffs.lmp`: the `bond_coeff` lines of `bond_style bpm/rotational` (Kr Ks Kt Kb
//!   Fcr Fcs Tct Tcb γn γs γr γt; the BPM bond style creates a fix, so it is defined after
//!   `read_data` and its coefficients cannot be in the data file);
//! * `OUT.params.lmp`: LAMMPS `variable` lines (timestep, platen speed, geometry, skin, the
//!   contact stiffnesses of the cheap `gran/hooke/history` variant and of the platens);
//! * `OUT.pair_granular.lmp`: the `pair_coeff` lines of `pair_style granular` (one per pair of
//!   atom types);
//! * `OUT.json`: the demae parameters these were made from.
//!
//! Stiffness mapping (SI units). demae's parallel bond has k̄n = Ē/(Ri + Rj) per unit area and
//! R̄ = λ̄·min(Ri, Rj); LAMMPS's bpm/rotational bond has per-type force and torque stiffnesses:
//! Kr = k̄n·Ā, Ks = k̄s·Ā, Kt = k̄s·J̄ (twist), Kb = k̄n·Ī (bend). LAMMPS coefficients are per
//! bond type, so the bonds are binned by Kr into `--bond-types` log-spaced bins, each with the
//! mean of its bonds' constants (within a few % of each bond's own). The same for the linear
//! contacts, kn = π·min(Ri, Rj)²·E*/(Ri + Rj), ks = kn/κ: the spheres are binned by radius into
//! `--atom-types` types and `pair_granular.lmp` gives each pair of types the kn of its mean radii.
//! Breaking thresholds are demae's mean strengths on the bin's section (Fcr = σ̄c·Ā, Fcs = c̄·Ā,
//! Tct = c̄·J̄/R̄, Tcb = σ̄c·Ī/R̄) times `--strength-factor` (LAMMPS sums the four ratios, demae
//! tests tension and shear apart: a factor keeps the intact phase intact). Damping (demae has
//! PFC's local damping, which LAMMPS does not have) is viscous: bond and contact dashpots at
//! `--damping-ratio` of critical for the mean sphere mass.

use demae::engine::{Engine, Vec3};
use demae::procedure::triaxial::platens;
use demae::run::{build_specimen, RunOptions};
use demae::scene::Scene;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Export a scene's specimen to LAMMPS (BPM package).
#[derive(clap::Parser)]
struct Args {
    /// The scene file.
    scene: PathBuf,
    /// The LAMMPS data file to write (its siblings take its name without the extension).
    out: PathBuf,
    /// Pack cache folder (as `demae triaxial --cache`).
    #[arg(long, default_value = "cache")]
    cache: PathBuf,
    /// Breaking thresholds as a multiple of demae's mean strengths (so that nothing breaks).
    #[arg(long, default_value_t = 10.0)]
    strength_factor: f64,
    /// Bond types (log-spaced bins of Kr).
    #[arg(long, default_value_t = 16)]
    bond_types: usize,
    /// Atom types (radius bins).
    #[arg(long, default_value_t = 4)]
    atom_types: usize,
    /// Bond and contact dashpots as a fraction of critical damping.
    #[arg(long, default_value_t = 0.1)]
    damping_ratio: f64,
}

/// `OUT.data` → `OUT.<suffix>` (the data file's name without its extension, then the suffix).
fn sibling(out: &Path, suffix: &str) -> PathBuf {
    let stem = out.file_stem().map(|s| s.to_string_lossy().into_owned());
    let name = format!("{}.{suffix}", stem.unwrap_or_else(|| "specimen".into()));
    out.with_file_name(name)
}

/// Mean constants of the bonds of one type.
#[derive(Default, Clone)]
struct BondBin {
    n: usize,
    kr: f64,
    ks: f64,
    kt: f64,
    kb: f64,
    area: f64,
    i_sec: f64,
    j_sec: f64,
    radius: f64,
    length: f64,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a = <Args as clap::Parser>::parse();
    if a.bond_types == 0 || a.atom_types == 0 {
        return Err("--bond-types and --atom-types must be at least 1".into());
    }
    let scene = Scene::from_file(&a.scene)?;
    let opts = RunOptions {
        cache: Some(a.cache.clone()),
        threads: Some(1),
        ..Default::default()
    };
    let sp = build_specimen(&scene, &opts)?;
    let p = &sp.particles;
    let n = p.len();
    eprintln!(
        "specimen: {} spheres, {} bonds, porosity {:.3} ({} in {:.1} s)",
        n,
        sp.bonds.len(),
        sp.pack.porosity,
        if sp.cached { "cached pack" } else { "packed" },
        sp.wall_time_s
    );

    // demae's own timestep for the bench's configuration (the engine computes it at its first
    // neighbour-list build: safety × the critical timestep)
    let mut walls = platens(&scene);
    walls[0].velocity = Vec3::new(0.0, 0.0, scene.platen_velocity);
    walls[1].velocity = Vec3::new(0.0, 0.0, -scene.platen_velocity);
    let cfg = scene.engine_config(Some(1), false);
    let engine = Engine::new(p.clone(), sp.bonds.clone(), walls, cfg)?;
    let dt = engine.dt();
    let dt_crit = engine.dt_critical();
    drop(engine);
    // the pairs of demae's first neighbour list (gap below the skin) and those touching
    let pairs = demae::engine::neighbors::candidate_pairs(&p.pos, &p.radius, scene.skin);
    let touching = pairs
        .iter()
        .filter(|&&(i, j)| {
            let (i, j) = (i as usize, j as usize);
            (p.pos[j] - p.pos[i]).norm() < p.radius[i] + p.radius[j]
        })
        .count();

    // --- atom types: radius bins ------------------------------------------------------------
    let rmin = p.radius.iter().cloned().fold(f64::INFINITY, f64::min);
    let rmax = p.radius.iter().cloned().fold(0.0, f64::max);
    let nt = a.atom_types;
    let atype = |r: f64| -> usize {
        if rmax <= rmin {
            return 0;
        }
        (((r - rmin) / (rmax - rmin) * nt as f64) as usize).min(nt - 1)
    };
    let mut trad = vec![0.0; nt];
    let mut tmass = vec![0.0; nt];
    let mut tcount = vec![0usize; nt];
    for i in 0..n {
        let t = atype(p.radius[i]);
        trad[t] += p.radius[i];
        tmass[t] += p.mass[i];
        tcount[t] += 1;
    }
    for t in 0..nt {
        if tcount[t] > 0 {
            trad[t] /= tcount[t] as f64;
            tmass[t] /= tcount[t] as f64;
        } else {
            // an empty bin: its centre (unused, but every type needs coefficients)
            trad[t] = rmin + (t as f64 + 0.5) / nt as f64 * (rmax - rmin);
            tmass[t] = 0.0;
        }
    }
    let mean_mass = p.mass.iter().sum::<f64>() / n as f64;
    let mean_radius = p.radius.iter().sum::<f64>() / n as f64;
    let mean_inertia = p.inertia.iter().sum::<f64>() / n as f64;
    let rho: Vec<f64> = (0..n)
        .map(|i| p.mass[i] / (4.0 / 3.0 * PI * p.radius[i].powi(3)))
        .collect();

    // --- bond types: log-spaced bins of Kr = k̄n·Ā ----------------------------------------------
    let nb = a.bond_types;
    let kr_of = |k: usize| sp.bonds[k].kn * sp.bonds[k].a;
    let (krmin, krmax) = (0..sp.bonds.len()).fold((f64::INFINITY, 0.0f64), |(lo, hi), k| {
        (lo.min(kr_of(k)), hi.max(kr_of(k)))
    });
    let btype = |kr: f64| -> usize {
        if krmax <= krmin {
            return 0;
        }
        let x = (kr / krmin).ln() / (krmax / krmin).ln();
        ((x * nb as f64) as usize).min(nb - 1)
    };
    let mut bins = vec![BondBin::default(); nb];
    let mut bond_type = Vec::with_capacity(sp.bonds.len());
    for b in &sp.bonds {
        let t = btype(b.kn * b.a);
        bond_type.push(t);
        let bin = &mut bins[t];
        bin.n += 1;
        bin.kr += b.kn * b.a;
        bin.ks += b.ks * b.a;
        bin.kt += b.ks * b.j_sec;
        bin.kb += b.kn * b.i_sec;
        bin.area += b.a;
        bin.i_sec += b.i_sec;
        bin.j_sec += b.j_sec;
        bin.radius += b.radius;
        bin.length += (p.pos[b.j as usize] - p.pos[b.i as usize]).norm();
    }
    for bin in bins.iter_mut() {
        if bin.n > 0 {
            let k = bin.n as f64;
            bin.kr /= k;
            bin.ks /= k;
            bin.kt /= k;
            bin.kb /= k;
            bin.area /= k;
            bin.i_sec /= k;
            bin.j_sec /= k;
            bin.radius /= k;
            bin.length /= k;
        }
    }
    // the largest relative gap between a bond's own Kr and its type's
    let kr_err = sp
        .bonds
        .iter()
        .zip(&bond_type)
        .map(|(b, &t)| ((b.kn * b.a) / bins[t].kr - 1.0).abs())
        .fold(0.0, f64::max);

    let sc = scene.bond.tensile_strength.0;
    let coh = scene.bond.cohesion.0;
    let f = a.strength_factor;
    let z = a.damping_ratio;
    // dashpots at z of critical for two spheres of the mean mass (reduced mass m/2) and the
    // mean moment of inertia (reduced I/2)
    let m_eff = 0.5 * mean_mass;
    let i_eff = 0.5 * mean_inertia;

    // --- the data file ---------------------------------------------------------------------
    let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
    for x in &p.pos {
        lo = lo.inf(x);
        hi = hi.sup(x);
    }
    // a box well beyond the specimen (fixed boundaries: an atom leaving it would be lost)
    let margin = 0.25 * scene.radius;
    let (blo, bhi) = (
        Vec3::new(-scene.radius - margin, -scene.radius - margin, -margin),
        Vec3::new(
            scene.radius + margin,
            scene.radius + margin,
            scene.height + margin,
        ),
    );
    let (blo, bhi) = (
        blo.inf(&(lo - Vec3::repeat(margin))),
        bhi.sup(&(hi + Vec3::repeat(margin))),
    );
    let mut s = String::with_capacity(100 * (n + sp.bonds.len()));
    writeln!(
        s,
        "LAMMPS data file (atom_style bpm/sphere, SI units) from demae scene '{}': {} spheres, {} parallel bonds\n",
        scene.name,
        n,
        sp.bonds.len()
    )?;
    writeln!(s, "{n} atoms")?;
    writeln!(s, "{} bonds", sp.bonds.len())?;
    writeln!(s, "{nt} atom types")?;
    writeln!(s, "{nb} bond types\n")?;
    writeln!(s, "{:.9e} {:.9e} xlo xhi", blo.x, bhi.x)?;
    writeln!(s, "{:.9e} {:.9e} ylo yhi", blo.y, bhi.y)?;
    writeln!(s, "{:.9e} {:.9e} zlo zhi\n", blo.z, bhi.z)?;
    let mut bc = String::new();
    writeln!(
        bc,
        "# bond_style bpm/rotational: bond_coeff type Kr[N/m] Ks[N/m] Kt[N m/rad] Kb[N m/rad] Fcr[N] Fcs[N] Tct[N m] Tcb[N m] gamma_n gamma_s gamma_r gamma_t"
    )?;
    for (t, bin) in bins.iter().enumerate() {
        // an empty bin still needs coefficients: copy the nearest non-empty one's
        let bin = if bin.n > 0 {
            bin.clone()
        } else {
            bins.iter().find(|b| b.n > 0).cloned().unwrap_or_default()
        };
        let rb = bin.radius.max(1e-12);
        let fcr = f * sc * bin.area;
        let fcs = f * coh * bin.area;
        let tct = f * coh * bin.j_sec / rb;
        let tcb = f * sc * bin.i_sec / rb;
        let gn = 2.0 * z * (bin.kr * m_eff).sqrt();
        let gs = 2.0 * z * (bin.ks * m_eff).sqrt();
        // LAMMPS's rolling/twisting dashpot torques are 0.5·γr·r×(Δω×n) and 0.5·γt·Δωn
        let gr = 2.0 * 2.0 * z * (bin.kb * i_eff).sqrt() / bin.length.max(1e-12);
        let gt = 2.0 * 2.0 * z * (bin.kt * i_eff).sqrt();
        writeln!(
            bc,
            "bond_coeff {} {:.9e} {:.9e} {:.9e} {:.9e} {:.9e} {:.9e} {:.9e} {:.9e} {:.9e} {:.9e} {:.9e} {:.9e}",
            t + 1,
            bin.kr,
            bin.ks,
            bin.kt,
            bin.kb,
            fcr,
            fcs,
            tct,
            tcb,
            gn,
            gs,
            gr,
            gt
        )?;
    }
    std::fs::write(sibling(&a.out, "bond_coeffs.lmp"), bc)?;
    writeln!(s, "Atoms # bpm/sphere\n")?;
    for (i, &rho_i) in rho.iter().enumerate().take(n) {
        let x = p.pos[i];
        writeln!(
            s,
            "{} 1 {} {:.12e} {:.9e} {:.12e} {:.12e} {:.12e}",
            i + 1,
            atype(p.radius[i]) + 1,
            2.0 * p.radius[i],
            rho_i,
            x.x,
            x.y,
            x.z
        )?;
    }
    writeln!(s, "\nBonds\n")?;
    for (k, b) in sp.bonds.iter().enumerate() {
        writeln!(s, "{} {} {} {}", k + 1, bond_type[k] + 1, b.i + 1, b.j + 1)?;
    }
    std::fs::write(&a.out, s)?;

    // --- pair_coeff lines of pair_style granular -----------------------------------------------
    let cm = &scene.contact;
    let mut pc = String::new();
    writeln!(
        pc,
        "# pair_style granular: demae's linear contact kn = pi*min(Ri,Rj)^2*E/(Ri+Rj), ks = kn/{:.4}, mu = {:.4}, per pair of radius bins",
        cm.stiffness_ratio, cm.friction
    )?;
    for ti in 0..nt {
        for tj in ti..nt {
            let (ri, rj) = (trad[ti], trad[tj]);
            let kn = cm.kn(ri, rj);
            let kt = kn / cm.stiffness_ratio;
            // mass_velocity damping: F = eta·m_eff·vn, critical eta = 2·sqrt(kn/m_eff)
            let (mi, mj) = (tmass[ti].max(1e-30), tmass[tj].max(1e-30));
            let me = mi * mj / (mi + mj);
            let eta = 2.0 * z * (kn / me).sqrt();
            writeln!(
                pc,
                "pair_coeff {} {} hooke {:.9e} {:.9e} tangential linear_history {:.9e} 1.0 {:.9e} damping mass_velocity",
                ti + 1,
                tj + 1,
                kn,
                eta,
                kt,
                cm.friction
            )?;
        }
    }
    std::fs::write(sibling(&a.out, "pair_granular.lmp"), pc)?;

    // --- variables ------------------------------------------------------------------------
    // one global contact stiffness for pair gran/hooke/history: that of two spheres of the mean
    // radius; the platens: PFC's ball-facet kn = pi·R·E* at the mean radius
    let kn_mean = cm.kn(mean_radius, mean_radius);
    let kn_wall = cm.kn_wall(mean_radius);
    let gamma_n = 2.0 * z * (kn_mean / (0.5 * mean_mass)).sqrt(); // 1/s (F = m_eff·γn·vn)
    let gamma_wall = 2.0 * z * (kn_wall / mean_mass).sqrt();
    let mut v = String::new();
    writeln!(
        v,
        "# demae scene '{}' (written by examples/export_lammps.rs)",
        scene.name
    )?;
    writeln!(
        v,
        "variable dt equal {dt:.9e}  # demae's timestep (safety {} x critical {dt_crit:.6e} s)",
        scene.timestep_safety
    )?;
    writeln!(
        v,
        "variable vplaten equal {:.9e}  # each platen [m/s]",
        scene.platen_velocity
    )?;
    writeln!(
        v,
        "variable height equal {:.9e}  # platens at z = 0 and z = height [m]",
        scene.height
    )?;
    writeln!(
        v,
        "variable skin equal {:.9e}  # Verlet skin [m]",
        scene.skin
    )?;
    writeln!(
        v,
        "variable mu equal {:.9e}  # contact friction",
        cm.friction
    )?;
    writeln!(
        v,
        "variable mu_wall equal {:.9e}  # platen friction",
        scene.platen_friction
    )?;
    writeln!(
        v,
        "variable kn_mean equal {kn_mean:.9e}  # contact kn at the mean radius [N/m]"
    )?;
    writeln!(
        v,
        "variable kt_mean equal {:.9e}",
        kn_mean / cm.stiffness_ratio
    )?;
    writeln!(
        v,
        "variable gamman_mean equal {gamma_n:.9e}  # [1/s], F = m_eff*gamma_n*v_n"
    )?;
    writeln!(
        v,
        "variable kn_wall equal {kn_wall:.9e}  # platen kn = pi*R*E at the mean radius [N/m]"
    )?;
    writeln!(
        v,
        "variable kt_wall equal {:.9e}",
        kn_wall / cm.stiffness_ratio
    )?;
    writeln!(v, "variable gamman_wall equal {gamma_wall:.9e}")?;
    // the mass_velocity model of pair granular takes eta in 1/s as well
    writeln!(v, "variable eta_wall equal {gamma_wall:.9e}")?;
    // fix viscous: the stand-in for demae's local damping (a per-atom pass), damping time 1000 steps
    writeln!(
        v,
        "variable gamma_viscous equal {:.9e}  # [N s/m]: m/(1000 dt) for the mean mass",
        mean_mass / (1000.0 * dt)
    )?;
    writeln!(v, "variable natoms_demae equal {n}")?;
    writeln!(v, "variable nbonds_demae equal {}", sp.bonds.len())?;
    std::fs::write(sibling(&a.out, "params.lmp"), v)?;

    // --- the record -------------------------------------------------------------------------
    let json = serde_json::json!({
        "scene": a.scene.display().to_string(),
        "scene_name": scene.name,
        "particles": n,
        "bonds": sp.bonds.len(),
        "neighbour_pairs_initial": pairs.len(),
        "touching_pairs_initial": touching,
        "porosity": sp.pack.porosity,
        "particle_density_kg_m3": sp.pack.particle_density_kg_m3,
        "radius_min_m": rmin,
        "radius_max_m": rmax,
        "radius_mean_m": mean_radius,
        "mass_mean_kg": mean_mass,
        "timestep_s": dt,
        "critical_timestep_s": dt_crit,
        "timestep_safety": scene.timestep_safety,
        "platen_velocity_m_s": scene.platen_velocity,
        "height_m": scene.height,
        "radius_m": scene.radius,
        "skin_m": scene.skin,
        "local_damping": scene.damping,
        "contact": {
            "modulus_pa": cm.modulus,
            "stiffness_ratio": cm.stiffness_ratio,
            "friction": cm.friction,
            "kn_mean_radius_n_m": kn_mean,
            "kn_wall_mean_radius_n_m": kn_wall,
            "platen_friction": scene.platen_friction,
        },
        "bond": {
            "modulus_pa": scene.bond.modulus,
            "stiffness_ratio": scene.bond.stiffness_ratio,
            "radius_multiplier": scene.bond.radius_multiplier,
            "tensile_strength_mean_pa": sc,
            "cohesion_mean_pa": coh,
            "kr_min_n_m": krmin,
            "kr_max_n_m": krmax,
        },
        "lammps_mapping": {
            "atom_types": nt,
            "atom_type_mean_radius_m": trad,
            "atom_type_count": tcount,
            "bond_types": nb,
            "bond_type_count": bins.iter().map(|b| b.n).collect::<Vec<_>>(),
            "bond_type_kr_n_m": bins.iter().map(|b| b.kr).collect::<Vec<_>>(),
            "largest_kr_error_in_type": kr_err,
            "strength_factor": f,
            "damping_ratio": z,
        },
    });
    std::fs::write(
        sibling(&a.out, "json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    eprintln!(
        "wrote {} (+ .bond_coeffs.lmp, .params.lmp, .pair_granular.lmp, .json): dt {:.4e} s, platens {:.4} m/s, {} atom types, {} bond types (Kr within {:.1} % of each bond's)",
        a.out.display(),
        dt,
        scene.platen_velocity,
        nt,
        nb,
        100.0 * kr_err
    );
    Ok(())
}
