//! The mechanics: bonded spheres stepped in time. Knows nothing of AE, sensors or files.
//!
//! One [`Engine::step`] runs, in order: neighbour-list rebuild when needed → parallel bonds
//! (with breakage) → linear contacts → walls, damping and central-difference integration →
//! cracks → wall reactions → energy books → stability check → boundaries ([`boundary`]: the
//! membrane computes the forces of the next step and takes its own step).
//! Every pass is a rayon parallel loop over independent items that writes only its own outputs;
//! each particle then gathers its forces in a fixed order from compressed per-particle lists, so
//! the result is bit-for-bit the same for any number of threads. Reductions (energies, wall
//! forces) are summed in fixed-size chunks in a fixed order for the same reason.

pub mod bond;
pub mod boundary;
pub mod contact;
pub mod crack;
pub mod membrane;
pub mod neighbors;
pub mod snapshot;
pub mod state;
pub mod wall;

pub use bond::{Bond, BondModel, PairOut};
pub use boundary::{Boundary, BoundaryId};
pub use contact::{ContactModel, ContactState};
pub use crack::{Crack, CrackKind};
pub use snapshot::EngineSnapshot;
pub use state::Particles;
pub use wall::{Wall, WallShape};

use bond::{update_bond, BondEvent};
use contact::{update_linear, update_pair, ContactEnergy};
use neighbors::Csr;
use rayon::prelude::*;
use std::sync::Arc;
use thiserror::Error;

/// 3-vector of f64 (SI units).
pub type Vec3 = nalgebra::Vector3<f64>;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum EngineError {
    #[error("timestep {requested:.4e} s is above the critical timestep {critical:.4e} s (largest stable step for these masses and stiffnesses); use a smaller timestep or a safety factor below 1")]
    TimestepAboveCritical { requested: f64, critical: f64 },
    #[error("invalid engine setting {field} = {value}: {why}")]
    InvalidSetting {
        field: &'static str,
        value: String,
        why: &'static str,
    },
    #[error("particle {index}: {what}")]
    InvalidParticle { index: usize, what: String },
    #[error("bond {index} between particles {i} and {j}: {what}")]
    InvalidBond {
        index: usize,
        i: u32,
        j: u32,
        what: String,
    },
    #[error("the simulation became unstable at step {step} (particle {particle} has a non-finite position); the timestep is too large for the stiffnesses or an input is inconsistent")]
    Unstable { step: u64, particle: usize },
    #[error("the energy balance broke at step {step}: kinetic + strain + dissipated − work drifted by {drift_j:.3e} J, {pct:.2} % of the energy that has passed through the specimen ({scale_j:.3e} J; the limit is {limit_pct} %): the integration is unstable or a force does work the books do not see")]
    EnergyBalance {
        step: u64,
        drift_j: f64,
        scale_j: f64,
        pct: f64,
        limit_pct: f64,
    },
    #[error("energy came from nowhere at step {step}: kinetic + strain energy exceeds its value after the first step plus the work put in since by {excess_j:.3e} J, {pct:.2} % of the energy that has passed through the specimen ({scale_j:.3e} J; the limit is {limit_pct} %): the integration is unstable or a force does work the books do not see")]
    EnergyExcess {
        step: u64,
        excess_j: f64,
        scale_j: f64,
        pct: f64,
        limit_pct: f64,
    },
    #[error("could not build the thread pool: {0}")]
    ThreadPool(String),
}

/// How the timestep is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Timestep {
    /// dt = safety × critical timestep, recomputed at every neighbour-list rebuild.
    Auto { safety: f64 },
    /// A fixed timestep [s]; refused if above the critical timestep, now or at any rebuild.
    Fixed(f64),
}

/// Engine settings (SI units).
#[derive(Debug, Clone, PartialEq)]
pub struct EngineConfig {
    pub contact: ContactModel,
    /// Local non-viscous damping coefficient α (PFC's; 0.7 by default, 0 allowed, below 1).
    pub damping: f64,
    pub timestep: Timestep,
    /// Verlet skin [m]: pairs with a gap below it are kept in the neighbour list.
    pub skin: f64,
    /// Keep the full energy books, summed every step (measured: 10–17 % of a step; `demae bench
    /// --energy-books` against `demae bench`). Without them the guard is the one-sided one.
    pub track_energy: bool,
    /// Stop when energy is not accounted for, beyond this fraction of the energy that has passed
    /// through the system ([`EnergyGuard`]). With the books kept: [`EngineError::EnergyBalance`]
    /// when the whole balance drifts from its value after the first step. Without them, a
    /// one-sided check that costs almost nothing: every [`STATE_CHECK_EVERY`] steps the kinetic
    /// and strain energy (state functions, summed then) must not exceed their value after the
    /// first step plus the work put in since (summed every step), [`EngineError::EnergyExcess`];
    /// dissipation only lowers the left side, so it is a bound, not a balance. None: no check.
    pub energy_guard: Option<f64>,
    /// The guard's smallest energy scale [J] ([`EnergyGuard`]): a drift is measured against at
    /// least this, so that the transient of the first steps (a pressure applied at once, whose
    /// work the books' mid-step velocities under-count) is judged against the energy the test
    /// will put in, not the little passed through so far. A scene sets [`crate::scene::Scene::energy_scale`].
    pub energy_guard_floor: f64,
    /// Worker threads; None = rayon's default (the number of cores).
    pub threads: Option<usize>,
}

impl EngineConfig {
    pub fn new(contact: ContactModel) -> Self {
        EngineConfig {
            contact,
            damping: 0.7,
            timestep: Timestep::Auto { safety: 0.8 },
            skin: 1e-4,
            track_energy: true,
            energy_guard: None,
            energy_guard_floor: 1e-9,
            threads: None,
        }
    }
}

/// The energy books [J]. With no damping, friction or breakage, kinetic + strain − work stays
/// constant; in general [`Energy::balance`] does.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Energy {
    pub kinetic: f64,
    /// Strain energy in linear contacts (sphere–sphere and sphere–wall).
    pub strain_contacts: f64,
    /// Strain energy in intact parallel bonds.
    pub strain_bonds: f64,
    /// Work done on the particles by walls, external forces and velocity-controlled particles.
    pub work_external: f64,
    pub dissipated_damping: f64,
    pub dissipated_friction: f64,
    /// Strain energy the bonds held when they broke.
    pub released_breakage: f64,
}

impl Energy {
    /// kinetic + strain + dissipated + released − work: constant up to the integration error.
    pub fn balance(&self) -> f64 {
        self.kinetic
            + self.strain_contacts
            + self.strain_bonds
            + self.dissipated_damping
            + self.dissipated_friction
            + self.released_breakage
            - self.work_external
    }
}

/// The energy balance's watch ([`EngineConfig::energy_guard`]): the balance after the first
/// step is the reference (the pack's contacts hold strain energy no work put there); the drift
/// is measured against the energy that has passed through the system, the larger of |work| and
/// kinetic + strain + dissipated + released, and of a floor ([`EngineConfig::energy_guard_floor`];
/// at least 1 nJ, so that float noise in an empty system is not a drift).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnergyGuard {
    pub reference: Option<f64>,
    /// The largest relative drift seen so far.
    pub drift_max: f64,
}

impl EnergyGuard {
    /// Watch the books after a step: (drift [J], scale [J], drift / scale); the scale at least
    /// `floor` [J] ([`EnergyGuard`]).
    pub fn watch(&mut self, e: &Energy, floor: f64) -> (f64, f64, f64) {
        let b = e.balance();
        let r = *self.reference.get_or_insert(b);
        let held = e.kinetic
            + e.strain_contacts
            + e.strain_bonds
            + e.dissipated_damping
            + e.dissipated_friction
            + e.released_breakage;
        let scale = e.work_external.abs().max(held).max(floor).max(1e-9);
        let drift = (b - r).abs();
        let rel = drift / scale;
        self.drift_max = self.drift_max.max(rel);
        (drift, scale, rel)
    }

    /// The one-sided watch without the books: `state` the kinetic + strain energy [J] and `work`
    /// the work put in so far [J]. The reference is state − work at the first call; returns
    /// (excess [J], scale [J], excess / scale), the excess the growth of state − work beyond it
    /// (never negative: dissipation lowers it), the scale as in [`EnergyGuard::watch`].
    pub fn watch_state(&mut self, state: f64, work: f64, floor: f64) -> (f64, f64, f64) {
        let b = state - work;
        let r = *self.reference.get_or_insert(b);
        let scale = work.abs().max(state).max(floor).max(1e-9);
        let excess = (b - r).max(0.0);
        let rel = excess / scale;
        self.drift_max = self.drift_max.max(rel);
        (excess, scale, rel)
    }
}

/// Steps between two checks of the one-sided energy guard (no books: [`EngineConfig::energy_guard`]).
/// An instability multiplies the kinetic energy every step; a hundred steps is far below the
/// steps it takes to reach a percent of the energy the test puts in, and the check then costs
/// one pass over the particles, bonds and contacts per hundred steps.
pub const STATE_CHECK_EVERY: u64 = 100;

/// Wall time spent in each pass of the step since the engine was built [s]: where the time goes.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PhaseTimes {
    pub rebuild: f64,
    pub bonds: f64,
    pub contacts: f64,
    pub particles: f64,
    pub cracks_and_walls: f64,
    pub energy: f64,
    /// The boundaries' steps (the membrane).
    pub boundaries: f64,
}

impl PhaseTimes {
    /// The time of all the passes [s].
    pub fn total(&self) -> f64 {
        self.rebuild
            + self.bonds
            + self.contacts
            + self.particles
            + self.cracks_and_walls
            + self.energy
            + self.boundaries
    }
    /// The time spent in each pass since `earlier` was read.
    pub fn since(&self, earlier: &PhaseTimes) -> PhaseTimes {
        PhaseTimes {
            rebuild: self.rebuild - earlier.rebuild,
            bonds: self.bonds - earlier.bonds,
            contacts: self.contacts - earlier.contacts,
            particles: self.particles - earlier.particles,
            cracks_and_walls: self.cracks_and_walls - earlier.cracks_and_walls,
            energy: self.energy - earlier.energy,
            boundaries: self.boundaries - earlier.boundaries,
        }
    }
}

/// Contact buffers kept between rebuilds so that a rebuild allocates (and faults in) no new
/// memory for them.
#[derive(Default)]
struct SpareContacts {
    state: Vec<ContactState>,
    out: Vec<PairOut>,
    out_prev: Vec<PairOut>,
}

/// The buffer kept in `spare`, emptied, with room for `n` items.
fn reuse<T>(spare: &mut Vec<T>, n: usize) -> Vec<T> {
    let mut v = std::mem::take(spare);
    v.clear();
    v.reserve(n);
    v
}

/// What the particle pass writes per particle.
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
struct PStep {
    force: Vec3,
    torque: Vec3,
    e_damp: f64,
    ke: f64,
    w_ext: f64,
    /// displacement since the last rebuild plus radius growth
    disp: f64,
}

/// Chunk size of the deterministic reductions.
const CHUNK: usize = 2048;
/// Smallest piece of a parallel pass handed to one thread (fewer, larger tasks: less scheduling).
const MIN_LEN: usize = 1024;

/// The DEM engine. Build it with [`Engine::new`], step it with [`Engine::step`].
pub struct Engine {
    pub particles: Particles,
    bonds: Vec<Bond>,
    bond_out: Vec<PairOut>,
    bond_out_prev: Vec<PairOut>,
    bond_flag: Vec<u8>,
    bond_energy: Vec<f64>,
    bond_csr: Csr,
    // Verlet list of candidate contacts, sorted by (i, j)
    con_pair: Vec<(u32, u32)>,
    con_state: Vec<ContactState>,
    con_out: Vec<PairOut>,
    con_out_prev: Vec<PairOut>,
    con_energy: Vec<ContactEnergy>,
    con_csr: Csr,
    walls: Vec<Wall>,
    wall_state: Vec<ContactState>,
    wall_force: Vec<Vec3>,
    /// `wall_force` of the step before (for the AE probe: swapped, not copied).
    wall_force_prev: Vec<Vec3>,
    wall_energy: Vec<ContactEnergy>,
    boundaries: Vec<Box<dyn Boundary>>,
    /// the boundaries' forces on the particles for the next step (zero without boundaries)
    boundary_force: Vec<Vec3>,
    /// `boundary_force` of the step before (swapped, not copied).
    boundary_force_prev: Vec<Vec3>,
    pstep: Vec<PStep>,
    ref_pos: Vec<Vec3>,
    ref_rad: Vec<f64>,
    config: EngineConfig,
    dt: f64,
    dt_crit: f64,
    time: f64,
    steps: u64,
    cracks: Vec<Crack>,
    energy: Energy,
    energy_guard: EnergyGuard,
    needs_rebuild: bool,
    rebuilds: u64,
    scratch: Vec<f64>,
    /// The contact buffers of the list before the last rebuild, reused by the next one.
    spare: SpareContacts,
    times: PhaseTimes,
    pool: Arc<rayon::ThreadPool>,
}

impl Engine {
    /// Build an engine over the given particles, bonds and walls. Validates every input and
    /// computes the critical timestep; a fixed timestep above it is refused.
    pub fn new(
        particles: Particles,
        bonds: Vec<Bond>,
        walls: Vec<Wall>,
        config: EngineConfig,
    ) -> Result<Self, EngineError> {
        particles.validate()?;
        validate_config(&config)?;
        let n = particles.len();
        for (k, b) in bonds.iter().enumerate() {
            let bad = |what: String| {
                Err(EngineError::InvalidBond {
                    index: k,
                    i: b.i,
                    j: b.j,
                    what,
                })
            };
            if b.i as usize >= n || b.j as usize >= n || b.i == b.j {
                return bad(format!(
                    "particle index out of range or repeated ({n} particles)"
                ));
            }
            if !(b.kn > 0.0 && b.ks > 0.0 && b.radius > 0.0) {
                return bad(format!(
                    "stiffnesses and radius must be positive (kn {}, ks {}, radius {})",
                    b.kn, b.ks, b.radius
                ));
            }
            if !(b.sigma_c > 0.0 && b.cohesion > 0.0) {
                return bad(format!(
                    "strengths must be positive (sigma_c {}, cohesion {})",
                    b.sigma_c, b.cohesion
                ));
            }
        }
        let threads = config.threads.unwrap_or(0);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| EngineError::ThreadPool(e.to_string()))?;
        let nb = bonds.len();
        let nw = walls.len();
        let mut bond_csr = Csr::default();
        bond_csr.rebuild(n, bonds.iter().map(|b| (b.i, b.j)));
        let mut e = Engine {
            particles,
            bonds,
            bond_out: vec![PairOut::default(); nb],
            bond_out_prev: vec![PairOut::default(); nb],
            bond_flag: vec![0; nb],
            bond_energy: vec![0.0; nb],
            bond_csr,
            con_pair: Vec::new(),
            con_state: Vec::new(),
            con_out: Vec::new(),
            con_out_prev: Vec::new(),
            con_energy: Vec::new(),
            con_csr: Csr::default(),
            walls,
            // one slot per particle and wall, and at least one per particle so that the particle
            // pass can zip over them even with no walls
            wall_state: vec![ContactState::default(); n * nw.max(1)],
            wall_force: vec![Vec3::zeros(); n * nw.max(1)],
            wall_force_prev: vec![Vec3::zeros(); n * nw.max(1)],
            wall_energy: vec![ContactEnergy::default(); n * nw.max(1)],
            boundaries: Vec::new(),
            boundary_force: vec![Vec3::zeros(); n],
            boundary_force_prev: vec![Vec3::zeros(); n],
            pstep: vec![PStep::default(); n],
            ref_pos: Vec::new(),
            ref_rad: Vec::new(),
            config,
            dt: 0.0,
            dt_crit: 0.0,
            time: 0.0,
            steps: 0,
            cracks: Vec::new(),
            energy: Energy::default(),
            energy_guard: EnergyGuard::default(),
            needs_rebuild: true,
            rebuilds: 0,
            scratch: Vec::new(),
            spare: SpareContacts::default(),
            times: PhaseTimes::default(),
            pool: Arc::new(pool),
        };
        e.rebuild()?;
        // initial strain energy of pre-loaded bonds counts in the books from the start
        Ok(e)
    }

    /// Add a boundary (the membrane) that the engine steps from now on, after every step
    /// ([`boundary`]). It is stepped once now, with the current timestep, for the forces of the
    /// next step; then the timestep is recomputed with its stiffness bound. A fixed timestep above
    /// the new critical one is refused, and the boundary is not added.
    pub fn add_boundary(&mut self, b: Box<dyn Boundary>) -> Result<BoundaryId, EngineError> {
        let id = BoundaryId(self.boundaries.len());
        let saved = self.boundary_force.clone();
        self.boundaries.push(b);
        let pool = self.pool.clone();
        pool.install(|| {
            let b = self.boundaries.last_mut().expect("just pushed");
            b.step(
                &self.particles,
                &self.walls,
                self.dt,
                &mut self.boundary_force,
            );
        });
        if let Err(err) = self.apply_timestep() {
            self.boundaries.pop();
            self.boundary_force = saved;
            self.apply_timestep()?;
            return Err(err);
        }
        Ok(id)
    }

    /// The boundary `id` as its concrete type (None for another type or an unknown id).
    pub fn boundary<T: Boundary>(&self, id: BoundaryId) -> Option<&T> {
        self.boundaries.get(id.0)?.as_any().downcast_ref::<T>()
    }

    /// The boundary `id`, to change between steps (e.g. the membrane's pressure).
    pub fn boundary_mut<T: Boundary>(&mut self, id: BoundaryId) -> Option<&mut T> {
        self.boundaries
            .get_mut(id.0)?
            .as_any_mut()
            .downcast_mut::<T>()
    }

    /// The boundaries' forces on the particles that the next step applies [N].
    pub fn boundary_forces(&self) -> &[Vec3] {
        &self.boundary_force
    }

    /// Wall time per pass of the step so far.
    pub fn phase_times(&self) -> PhaseTimes {
        self.times
    }

    /// Current timestep [s].
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Critical timestep [s] of the current configuration (see [`Engine::critical_timestep`]).
    pub fn dt_critical(&self) -> f64 {
        self.dt_crit
    }
    /// Simulated time [s].
    pub fn time(&self) -> f64 {
        self.time
    }
    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// Neighbour-list rebuilds so far.
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }
    pub fn config(&self) -> &EngineConfig {
        &self.config
    }
    pub fn bonds(&self) -> &[Bond] {
        &self.bonds
    }
    /// Number of bonds not yet broken.
    pub fn intact_bonds(&self) -> usize {
        self.bonds.iter().filter(|b| !b.broken).count()
    }
    pub fn walls(&self) -> &[Wall] {
        &self.walls
    }
    /// Walls, for the procedure to move (set velocities) between steps.
    pub fn walls_mut(&mut self) -> &mut [Wall] {
        &mut self.walls
    }
    /// The cracks formed in the last step.
    pub fn cracks(&self) -> &[Crack] {
        &self.cracks
    }
    /// The energy books after the last step (zero terms when energy is not tracked).
    pub fn energy(&self) -> Energy {
        self.energy
    }
    /// Forces of the last step: resultant force and torque on particle p (damping excluded).
    pub fn resultant(&self, p: usize) -> (Vec3, Vec3) {
        (self.pstep[p].force, self.pstep[p].torque)
    }

    /// Change the timestep mode; a fixed timestep above the critical one is refused.
    pub fn set_timestep(&mut self, ts: Timestep) -> Result<(), EngineError> {
        let old = self.config.timestep;
        self.config.timestep = ts;
        if let Err(e) = validate_config(&self.config).and_then(|_| self.apply_timestep()) {
            self.config.timestep = old;
            return Err(e);
        }
        Ok(())
    }

    /// Set the damping coefficient α (0 ≤ α < 1).
    pub fn set_damping(&mut self, alpha: f64) -> Result<(), EngineError> {
        if !(0.0..1.0).contains(&alpha) {
            return Err(EngineError::InvalidSetting {
                field: "damping",
                value: alpha.to_string(),
                why: "must be in [0, 1)",
            });
        }
        self.config.damping = alpha;
        Ok(())
    }

    /// Scale every radius by `k` (masses by k³, inertias by k⁵, density unchanged): radius
    /// expansion when packing. The neighbour list follows through the rebuild criterion, which
    /// counts radius growth as displacement.
    pub fn scale_radii(&mut self, k: f64) {
        let p = &mut self.particles;
        let (k3, k5) = (k * k * k, k.powi(5));
        p.radius.par_iter_mut().for_each(|r| *r *= k);
        p.mass.par_iter_mut().for_each(|m| *m *= k3);
        p.inertia.par_iter_mut().for_each(|i| *i *= k5);
        if k < 1.0 {
            // shrinking can only open gaps; growth is watched by the rebuild criterion
            return;
        }
        let skin = self.config.skin;
        let worst = self
            .particles
            .radius
            .iter()
            .zip(&self.ref_rad)
            .map(|(r, r0)| r - r0)
            .fold(0.0, f64::max);
        if worst > 0.5 * skin {
            self.needs_rebuild = true;
        }
    }

    /// Tell the engine that positions or radii were changed from outside (e.g. radius expansion):
    /// the neighbour list is rebuilt before the next step.
    pub fn invalidate_neighbors(&mut self) {
        self.needs_rebuild = true;
    }

    /// Forces on particle `p` from each of its interactions (intact bonds and touching contacts;
    /// walls are not included) in the last step (`previous = false`) or the step before.
    /// Calls `f(other, is_bond, index, contact_point, force_on_p)`.
    pub fn for_each_interaction(
        &self,
        p: usize,
        previous: bool,
        mut f: impl FnMut(u32, bool, u32, Vec3, Vec3),
    ) {
        let (bo, co) = if previous {
            (&self.bond_out_prev, &self.con_out_prev)
        } else {
            (&self.bond_out, &self.con_out)
        };
        for &e in self.bond_csr.of(p) {
            let k = (e >> 1) as usize;
            let o = &bo[k];
            if o.f == Vec3::zeros() && o.m == Vec3::zeros() {
                continue;
            }
            let b = &self.bonds[k];
            let (other, sign) = if e & 1 == 1 { (b.i, 1.0) } else { (b.j, -1.0) };
            f(other, true, k as u32, o.point, o.f * sign);
        }
        for &e in self.con_csr.of(p) {
            let k = (e >> 1) as usize;
            let o = &co[k];
            if o.f == Vec3::zeros() {
                continue;
            }
            let (i, j) = self.con_pair[k];
            let (other, sign) = if e & 1 == 1 { (i, 1.0) } else { (j, -1.0) };
            f(other, false, k as u32, o.point, o.f * sign);
        }
    }

    /// Forces on particle `p` from the walls (`Some(index)`) and from the boundaries (`None`,
    /// their forces summed) in the last step (`previous = false`) or the step before, with a
    /// contact point on the sphere's surface where the force points in from: `x − r f/|f|`
    /// (exact for a frictionless contact; a frictional one tilts the force by at most its friction
    /// angle, moving the point by ≤ r sin φ on the sphere). Zero forces are skipped.
    /// Calls `f(wall, contact_point, force_on_p)`.
    pub fn for_each_external(
        &self,
        p: usize,
        previous: bool,
        mut f: impl FnMut(Option<u32>, Vec3, Vec3),
    ) {
        let (wf, bf) = if previous {
            (&self.wall_force_prev, &self.boundary_force_prev)
        } else {
            (&self.wall_force, &self.boundary_force)
        };
        let x = self.particles.pos[p];
        let r = self.particles.radius[p];
        let point = |force: &Vec3| x - force * (r / force.norm());
        let nw = self.walls.len();
        for k in 0..nw {
            let force = wf[p * nw + k];
            if force != Vec3::zeros() {
                f(Some(k as u32), point(&force), force);
            }
        }
        if !self.boundaries.is_empty() {
            let force = bf[p];
            if force != Vec3::zeros() {
                f(None, point(&force), force);
            }
        }
    }

    /// Calls `f(i, j)` for every sphere–sphere pair touching in the last step.
    pub fn for_each_contact_pair(&self, mut f: impl FnMut(u32, u32)) {
        for (k, s) in self.con_state.iter().enumerate() {
            if s.fn_ > 0.0 {
                let (i, j) = self.con_pair[k];
                f(i, j);
            }
        }
    }

    /// Touching contacts (sphere–sphere) in the last step.
    pub fn contact_count(&self) -> usize {
        self.con_state.iter().filter(|s| s.fn_ > 0.0).count()
    }

    /// Critical timestep [s] of the current configuration: a rigorous lower bound on the
    /// stability limit 2/√λmax of central differences for the linearised system.
    ///
    /// With q = (u, θ) the displacements and rotations, every spring's energy is bounded by
    /// terms of the two particles it joins: a normal spring k(Δu·n)² ≤ 2k(|ui|² + |uj|²), a
    /// shear spring k|Δus|² with Δus = P(uj − ui) + θj × aj − θi × ai bounded by
    /// 4k(|ui|² + |uj|² + ai²|θi|² + aj²|θj|²), a twisting or bending spring k|Δθ|² ≤ 2k(|θi|² + |θj|²);
    /// a wall (infinite mass) loses the partner's terms; a boundary adds its own bound
    /// ([`Boundary::stiffness_bound`]). Summing gives qᵀKq ≤ Σ kt_i|ui|² + kr_i|θi|²,
    /// so λmax ≤ max_i max(kt_i/m_i, kr_i/I_i) and dt_crit = 2/√(that bound). Every pair of the
    /// neighbour list counts, touching or not, and every wall within the skin, so the bound holds
    /// until the next rebuild. It is below the true limit (for an axially vibrating pair of equal
    /// spheres by the factor √(2kn/(2kn + 4ks))), never above it.
    pub fn critical_timestep(&self) -> f64 {
        let p = &self.particles;
        let cm = &self.config.contact;
        let skin = self.config.skin;
        let lam = (0..p.len())
            .into_par_iter()
            .map(|i| {
                if p.fixed[i] {
                    return 0.0;
                }
                let ri = p.radius[i];
                let mut kt = 0.0;
                let mut kr = 0.0;
                for &e in self.bond_csr.of(i) {
                    let b = &self.bonds[(e >> 1) as usize];
                    if b.broken {
                        continue;
                    }
                    let other = if e & 1 == 1 { b.i } else { b.j } as usize;
                    let a = b.area();
                    let arm = 0.5 * ((p.pos[other] - p.pos[i]).norm() + ri - p.radius[other]);
                    kt += 2.0 * b.kn * a + 4.0 * b.ks * a;
                    kr += 4.0 * b.ks * a * arm * arm
                        + 2.0 * b.ks * b.polar()
                        + 2.0 * b.kn * b.inertia();
                }
                for &e in self.con_csr.of(i) {
                    let (a, bb) = self.con_pair[(e >> 1) as usize];
                    let other = if a as usize == i { bb } else { a } as usize;
                    let kn = cm.kn(ri, p.radius[other]);
                    let ks = kn / cm.stiffness_ratio;
                    kt += 2.0 * kn + 4.0 * ks;
                    kr += 4.0 * ks * ri * ri;
                }
                for w in &self.walls {
                    let (gap, _, _) = w.probe(&p.pos[i], ri);
                    if gap < skin {
                        let kn = cm.kn_wall(ri);
                        let ks = kn / cm.stiffness_ratio;
                        kt += kn + 2.0 * ks;
                        kr += 2.0 * ks * ri * ri;
                    }
                }
                for b in &self.boundaries {
                    let (bt, br) = b.stiffness_bound(i, p, skin);
                    kt += bt;
                    kr += br;
                }
                (kt / p.mass[i]).max(kr / p.inertia[i])
            })
            .reduce(|| 0.0, f64::max);
        if lam > 0.0 {
            2.0 / lam.sqrt()
        } else {
            f64::INFINITY
        }
    }

    fn apply_timestep(&mut self) -> Result<(), EngineError> {
        let pool = self.pool.clone();
        self.dt_crit = pool.install(|| self.critical_timestep());
        match self.config.timestep {
            Timestep::Auto { safety } => {
                self.dt = if self.dt_crit.is_finite() {
                    safety * self.dt_crit
                } else {
                    // nothing interacts: any step is stable; keep the last one or a tiny default
                    if self.dt > 0.0 {
                        self.dt
                    } else {
                        1e-7
                    }
                };
            }
            Timestep::Fixed(dt) => {
                if dt > self.dt_crit {
                    return Err(EngineError::TimestepAboveCritical {
                        requested: dt,
                        critical: self.dt_crit,
                    });
                }
                self.dt = dt;
            }
        }
        Ok(())
    }

    /// Rebuild the neighbour list, carrying each surviving contact's history over.
    fn rebuild(&mut self) -> Result<(), EngineError> {
        let pool = self.pool.clone();
        let n = self.particles.len();
        let pairs = pool.install(|| {
            neighbors::candidate_pairs(
                &self.particles.pos,
                &self.particles.radius,
                self.config.skin,
            )
        });
        // merge old (sorted) into new (sorted), into the buffers the last rebuild gave up
        let mut state = reuse(&mut self.spare.state, pairs.len());
        let mut out = reuse(&mut self.spare.out, pairs.len());
        let mut out_prev = reuse(&mut self.spare.out_prev, pairs.len());
        let mut k = 0;
        for pr in &pairs {
            while k < self.con_pair.len() && self.con_pair[k] < *pr {
                k += 1;
            }
            if k < self.con_pair.len() && self.con_pair[k] == *pr {
                state.push(self.con_state[k]);
                out.push(self.con_out[k]);
                out_prev.push(self.con_out_prev[k]);
            } else {
                state.push(ContactState::default());
                out.push(PairOut::default());
                out_prev.push(PairOut::default());
            }
        }
        self.con_csr.rebuild(n, pairs.iter().copied());
        // broken bonds leave the per-particle lists: they exert nothing (their outputs in both
        // buffers are zero from the step after the break, when this rebuild can first run) and
        // the force gather then skips them
        let intact = self.bonds.iter().enumerate().filter(|(_, b)| !b.broken);
        self.bond_csr
            .rebuild_indexed(n, intact.map(|(k, b)| (k as u32, b.i, b.j)));
        self.con_energy.clear();
        self.con_energy
            .resize(pairs.len(), ContactEnergy::default());
        self.con_pair = pairs;
        self.spare.state = std::mem::replace(&mut self.con_state, state);
        self.spare.out = std::mem::replace(&mut self.con_out, out);
        self.spare.out_prev = std::mem::replace(&mut self.con_out_prev, out_prev);
        self.ref_pos.clone_from(&self.particles.pos);
        self.ref_rad.clone_from(&self.particles.radius);
        self.needs_rebuild = false;
        self.rebuilds += 1;
        self.apply_timestep()
    }

    /// Advance one step. New cracks are in [`Engine::cracks`] afterwards.
    pub fn step(&mut self) -> Result<(), EngineError> {
        self.run_with(1, |_| true).map(|_| ())
    }

    /// Advance `n` steps; stops at the first error.
    pub fn run(&mut self, n: u64) -> Result<(), EngineError> {
        self.run_with(n, |_| true).map(|_| ())
    }

    /// Advance up to `n` steps, calling `after_step` after each (observers read cracks and
    /// forces; a procedure may set wall velocities and external forces for the next step); stops
    /// early when it returns false. Returns the number of steps taken. All the steps run inside
    /// one entry into the thread pool: nothing is allocated per step, not even rayon's job
    /// injection (which allocates a block every 63 entries).
    pub fn run_with(
        &mut self,
        n: u64,
        mut after_step: impl FnMut(&mut Engine) -> bool + Send,
    ) -> Result<u64, EngineError> {
        let pool = self.pool.clone();
        pool.install(|| {
            for k in 0..n {
                if self.needs_rebuild {
                    let t = std::time::Instant::now();
                    self.rebuild()?;
                    self.times.rebuild += t.elapsed().as_secs_f64();
                }
                self.step_inner()?;
                if !after_step(self) {
                    return Ok(k + 1);
                }
            }
            Ok(n)
        })
    }

    fn step_inner(&mut self) -> Result<(), EngineError> {
        std::mem::swap(&mut self.bond_out, &mut self.bond_out_prev);
        std::mem::swap(&mut self.con_out, &mut self.con_out_prev);
        // every slot of wall_force is written by the particle stage
        std::mem::swap(&mut self.wall_force, &mut self.wall_force_prev);
        let mut times = self.times;
        let mut lap = Lap::start();
        let breaks = self.stage_bonds();
        lap.to(&mut times.bonds);
        self.stage_contacts();
        lap.to(&mut times.contacts);
        self.stage_particles();
        lap.to(&mut times.particles);
        self.stage_cracks(breaks);
        self.stage_walls();
        lap.to(&mut times.cracks_and_walls);
        if self.config.track_energy {
            self.stage_energy();
        } else if self.config.energy_guard.is_some() {
            let [work] = det_sums(&mut self.scratch, &self.pstep, |_, q| [q.w_ext]);
            self.energy.work_external += work;
        }
        lap.to(&mut times.energy);
        self.time += self.dt;
        self.steps += 1;
        let checked = self
            .stage_stability()
            .and_then(|_| self.stage_energy_guard());
        if checked.is_ok() {
            self.stage_boundaries();
            lap.to(&mut times.boundaries);
        }
        self.times = times;
        checked
    }

    /// Stage 1: parallel bonds (with breakage); returns how many broke.
    fn stage_bonds(&mut self) -> usize {
        let dt = self.dt;
        let track = self.config.track_energy;
        let p = &self.particles;
        self.bonds
            .par_iter_mut()
            .zip(self.bond_out.par_iter_mut())
            .zip(self.bond_flag.par_iter_mut())
            .zip(self.bond_energy.par_iter_mut())
            .with_min_len(MIN_LEN)
            .map(|(((b, out), flag), en)| {
                if b.broken {
                    // its slots hold what the step of the break left (and stay as they are
                    // once cleared): written only to clear them, not in every step
                    if *out != PairOut::default() {
                        *out = PairOut::default();
                    }
                    if *flag != 0 || *en != 0.0 {
                        *flag = 0;
                        *en = 0.0;
                    }
                    return 0;
                }
                let (i, j) = (b.i as usize, b.j as usize);
                let (o, ev) = update_bond(
                    b,
                    &p.pos[i],
                    &p.pos[j],
                    p.radius[i],
                    p.radius[j],
                    &p.vel[i],
                    &p.vel[j],
                    &p.angvel[i],
                    &p.angvel[j],
                    dt,
                );
                *out = o;
                *flag = match ev {
                    BondEvent::None => 0,
                    BondEvent::Tensile => 1,
                    BondEvent::Shear => 2,
                };
                // a bond that broke now is booked as released (stage_cracks), not as strain
                *en = if track && *flag == 0 {
                    b.stored_energy()
                } else {
                    0.0
                };
                (*flag != 0) as usize
            })
            .sum()
    }

    /// Stage 2: linear sphere–sphere contacts of the neighbour list.
    fn stage_contacts(&mut self) {
        let dt = self.dt;
        let track = self.config.track_energy;
        let cm = self.config.contact;
        let p = &self.particles;
        self.con_pair
            .par_iter()
            .zip(self.con_state.par_iter_mut())
            .zip(self.con_out.par_iter_mut())
            .zip(self.con_energy.par_iter_mut())
            .with_min_len(MIN_LEN)
            .for_each(|(((&(i, j), st), out), en)| {
                let (i, j) = (i as usize, j as usize);
                *out = update_pair(
                    st,
                    &cm,
                    &p.pos[i],
                    &p.pos[j],
                    p.radius[i],
                    p.radius[j],
                    &p.vel[i],
                    &p.vel[j],
                    &p.angvel[i],
                    &p.angvel[j],
                    dt,
                    if track { Some(en) } else { None },
                );
            });
    }

    /// Stage 3: per particle, gather the forces (external and boundary forces, bonds, contacts, in
    /// that order), the sphere–wall contacts, damping and central-difference integration.
    fn stage_particles(&mut self) {
        let dt = self.dt;
        let track = self.config.track_energy;
        // the work put in is summed for the books and for the guard without them
        let work = track || self.config.energy_guard.is_some();
        let cm = self.config.contact;
        let alpha = self.config.damping;
        let nw = self.walls.len();
        let walls = &self.walls;
        let bond_out = &self.bond_out;
        let con_out = &self.con_out;
        let bond_csr = &self.bond_csr;
        let con_csr = &self.con_csr;
        let ref_pos = &self.ref_pos;
        let ref_rad = &self.ref_rad;
        let bnd_f = &self.boundary_force;
        let pp = &mut self.particles;
        let (radius, mass, inertia, fixed, ext_f, ext_t) = (
            &pp.radius,
            &pp.mass,
            &pp.inertia,
            &pp.fixed,
            &pp.ext_force,
            &pp.ext_torque,
        );
        let chunk = nw.max(1);
        pp.pos
            .par_iter_mut()
            .zip(pp.vel.par_iter_mut())
            .zip(pp.angvel.par_iter_mut())
            .zip(self.pstep.par_iter_mut())
            .zip(self.wall_state.par_chunks_mut(chunk))
            .zip(self.wall_force.par_chunks_mut(chunk))
            .zip(self.wall_energy.par_chunks_mut(chunk))
            .enumerate()
            .with_min_len(MIN_LEN / 4)
            .for_each(|(i, ((((((x, v), w), ps), wst), wf), wen))| {
                let xi = *x;
                // the boundaries' forces count as external forces (work and all)
                let ext = ext_f[i] + bnd_f[i];
                let mut f = ext;
                let mut t = ext_t[i];
                for &e in bond_csr.of(i) {
                    let o = &bond_out[(e >> 1) as usize];
                    let (fo, mo) = if e & 1 == 1 { (o.f, o.m) } else { (-o.f, -o.m) };
                    f += fo;
                    t += (o.point - xi).cross(&fo) + mo;
                }
                for &e in con_csr.of(i) {
                    let o = &con_out[(e >> 1) as usize];
                    let fo = if e & 1 == 1 { o.f } else { -o.f };
                    f += fo;
                    t += (o.point - xi).cross(&fo);
                }
                let r = radius[i];
                let mut w_ext = 0.0;
                for (k, wall) in walls.iter().enumerate() {
                    let wen = if track { Some(&mut wen[k]) } else { None };
                    if let Some((fw, point, vw)) =
                        wall_contact(wall, &mut wst[k], wen, &cm, &xi, r, v, w, dt)
                    {
                        wf[k] = fw;
                        f += fw;
                        t += (point - xi).cross(&fw);
                        w_ext += fw.dot(&vw) * dt;
                    } else {
                        wf[k] = Vec3::zeros();
                    }
                }
                ps.force = f;
                ps.torque = t;
                if fixed[i] {
                    // the agent holding the particle does the work that keeps it on course
                    w_ext -= ((f - ext).dot(v) + (t - ext_t[i]).dot(w)) * dt;
                    ps.e_damp = 0.0;
                    ps.ke = 0.5 * (mass[i] * v.norm_squared() + inertia[i] * w.norm_squared());
                } else {
                    let fd = damping_force(&f, v, alpha);
                    let td = damping_force(&t, w, alpha);
                    let v_new = *v + (f + fd) * (dt / mass[i]);
                    let w_new = *w + (t + td) * (dt / inertia[i]);
                    if work {
                        let vm = (*v + v_new) * 0.5;
                        let wm = (*w + w_new) * 0.5;
                        if track {
                            ps.e_damp = -(fd.dot(&vm) + td.dot(&wm)) * dt;
                            ps.ke = 0.5
                                * (mass[i] * vm.norm_squared() + inertia[i] * wm.norm_squared());
                        }
                        w_ext += (ext.dot(&vm) + ext_t[i].dot(&wm)) * dt;
                    }
                    *v = v_new;
                    *w = w_new;
                }
                *x += *v * dt;
                ps.w_ext = w_ext;
                ps.disp = (*x - ref_pos[i]).norm() + (r - ref_rad[i]).max(0.0);
            });
    }

    /// Stage 4: the cracks of this step, in bond order.
    fn stage_cracks(&mut self, breaks: usize) {
        self.cracks.clear();
        if breaks == 0 {
            return;
        }
        let track = self.config.track_energy;
        let time = self.time + self.dt;
        for (k, &flag) in self.bond_flag.iter().enumerate() {
            if flag == 0 {
                continue;
            }
            let b = &self.bonds[k];
            let o = &self.bond_out[k];
            let n = b.normal;
            let kind = if flag == 1 {
                CrackKind::Tensile
            } else {
                CrackKind::Shear
            };
            if track {
                self.energy.released_breakage += b.stored_energy();
            }
            self.cracks.push(Crack {
                time,
                step: self.steps,
                position: o.point,
                normal: n,
                bond_radius: b.radius,
                kind,
                particles: [b.i, b.j],
                bond: k as u32,
                force: n * (-b.fn_) + b.fs,
                moment: n * b.mt + b.mb,
            });
        }
    }

    /// Stage 5: the walls' reactions (deterministic sums) and motion.
    fn stage_walls(&mut self) {
        let nw = self.walls.len();
        for k in 0..nw {
            let shape = self.walls[k].shape;
            let pos = &self.particles.pos;
            let wf = &self.wall_force;
            let [fx, fy, fz, radial, count] = det_sums(&mut self.scratch, pos, |i, x| {
                let fw = wf[i * nw + k];
                if fw == Vec3::zeros() {
                    return [0.0; 5];
                }
                let mut radial = 0.0;
                if let WallShape::Cylinder { cx, cy, .. } = shape {
                    let d = Vec3::new(x.x - cx, x.y - cy, 0.0);
                    let rho = d.norm();
                    if rho > 0.0 {
                        radial = -fw.dot(&d) / rho;
                    }
                }
                [-fw.x, -fw.y, -fw.z, radial, 1.0]
            });
            let wall = &mut self.walls[k];
            wall.force = Vec3::new(fx, fy, fz);
            wall.radial_force = radial;
            wall.contacts = count as usize;
            wall.advance(self.dt);
        }
    }

    /// Stage 6: the energy books (deterministic sums).
    fn stage_energy(&mut self) {
        let s = &mut self.scratch;
        let [ke, damp, work] = det_sums(s, &self.pstep, |_, q| [q.ke, q.e_damp, q.w_ext]);
        let [bonds] = det_sums(s, &self.bond_energy, |_, &x| [x]);
        let [cs, cf] = det_sums(s, &self.con_energy, |_, c| [c.strain, c.friction]);
        let [ws, wfr] = det_sums(s, &self.wall_energy, |_, c| [c.strain, c.friction]);
        let e = &mut self.energy;
        e.kinetic = ke;
        e.dissipated_damping += damp;
        e.work_external += work;
        e.strain_bonds = bonds;
        e.strain_contacts = cs + ws;
        e.dissipated_friction += cf + wfr;
    }

    /// Stage 6b: the energy guard, when a limit is set: the books' two-sided balance every step,
    /// or without the books the one-sided bound every [`STATE_CHECK_EVERY`] steps (and at step 1,
    /// its reference).
    fn stage_energy_guard(&mut self) -> Result<(), EngineError> {
        let Some(limit) = self.config.energy_guard else {
            return Ok(());
        };
        let floor = self.config.energy_guard_floor;
        if !self.config.track_energy {
            if self.steps != 1 && !self.steps.is_multiple_of(STATE_CHECK_EVERY) {
                return Ok(());
            }
            let state = self.state_energy();
            let work = self.energy.work_external;
            let (excess, scale, rel) = self.energy_guard.watch_state(state, work, floor);
            if rel > limit {
                return Err(EngineError::EnergyExcess {
                    step: self.steps,
                    excess_j: excess,
                    scale_j: scale,
                    pct: rel * 100.0,
                    limit_pct: limit * 100.0,
                });
            }
            return Ok(());
        }
        let (drift, scale, rel) = self.energy_guard.watch(&self.energy, floor);
        if rel > limit {
            return Err(EngineError::EnergyBalance {
                step: self.steps,
                drift_j: drift,
                scale_j: scale,
                pct: rel * 100.0,
                limit_pct: limit * 100.0,
            });
        }
        Ok(())
    }

    /// Kinetic + strain energy now [J] (bonds, sphere–sphere and sphere–wall contacts), summed
    /// from the state alone, in a fixed order; the kinetic energy from the half-step velocities.
    /// The books keep the same terms ([`Engine::energy`]); this costs a pass, so the one-sided
    /// guard calls it every [`STATE_CHECK_EVERY`] steps. Also fills the books' kinetic and strain
    /// entries when they are not kept, so that [`Engine::energy`] reports them as of the last check.
    pub fn state_energy(&mut self) -> f64 {
        let s = &mut self.scratch;
        let p = &self.particles;
        let [ke] = det_sums(s, &p.vel, |i, v| {
            let w = &p.angvel[i];
            [0.5 * (p.mass[i] * v.norm_squared() + p.inertia[i] * w.norm_squared())]
        });
        let [bonds] = det_sums(s, &self.bonds, |_, b| [b.strain_energy()]);
        let cm = self.config.contact;
        let spring = |st: &ContactState, kn: f64| {
            let ks = kn / cm.stiffness_ratio;
            st.fn_ * st.fn_ / (2.0 * kn) + st.fs.norm_squared() / (2.0 * ks)
        };
        let pairs = &self.con_pair;
        let [cs] = det_sums(s, &self.con_state, |k, st| {
            if st.fn_ == 0.0 && st.fs == Vec3::zeros() {
                return [0.0];
            }
            let (i, j) = pairs[k];
            [spring(
                st,
                cm.kn(p.radius[i as usize], p.radius[j as usize]),
            )]
        });
        let nw = self.walls.len().max(1);
        let [ws] = det_sums(s, &self.wall_state, |k, st| {
            if st.fn_ == 0.0 && st.fs == Vec3::zeros() {
                return [0.0];
            }
            [spring(st, cm.kn_wall(p.radius[k / nw]))]
        });
        if !self.config.track_energy {
            self.energy.kinetic = ke;
            self.energy.strain_bonds = bonds;
            self.energy.strain_contacts = cs + ws;
        }
        ke + bonds + cs + ws
    }

    /// The energy balance's watch: its reference and the largest drift so far.
    pub fn energy_guard(&self) -> EnergyGuard {
        self.energy_guard
    }

    /// Stage 7: stability (a non-finite position is an error) and the rebuild criterion.
    fn stage_stability(&mut self) -> Result<(), EngineError> {
        let maxdisp = self
            .pstep
            .par_iter()
            .map(|q| q.disp)
            .reduce(|| 0.0, f64::max);
        if !maxdisp.is_finite() {
            let particle = self
                .particles
                .pos
                .iter()
                .position(|x| !x.iter().all(|c| c.is_finite()))
                .unwrap_or(0);
            return Err(EngineError::Unstable {
                step: self.steps,
                particle,
            });
        }
        if maxdisp > 0.5 * self.config.skin {
            self.needs_rebuild = true;
        }
        Ok(())
    }

    /// Stage 8: the boundaries' forces for the next step, from the positions and walls it starts
    /// from, and their own step (module [`boundary`]).
    fn stage_boundaries(&mut self) {
        if self.boundaries.is_empty() {
            return;
        }
        std::mem::swap(&mut self.boundary_force, &mut self.boundary_force_prev);
        self.boundary_force
            .par_iter_mut()
            .with_min_len(MIN_LEN)
            .for_each(|f| *f = Vec3::zeros());
        for b in self.boundaries.iter_mut() {
            b.step(
                &self.particles,
                &self.walls,
                self.dt,
                &mut self.boundary_force,
            );
        }
    }
}

/// Wall-time laps of the step's stages.
struct Lap(std::time::Instant);
impl Lap {
    fn start() -> Self {
        Lap(std::time::Instant::now())
    }
    /// Add the time since the last lap to `slot`.
    fn to(&mut self, slot: &mut f64) {
        let now = std::time::Instant::now();
        *slot += (now - self.0).as_secs_f64();
        self.0 = now;
    }
}

/// A sphere (centre x, radius r, velocity v, spin w) against a wall: updates the contact state
/// (and its energy) and returns the force on the sphere, the contact point and the wall's velocity
/// there, or None (state reset) if they do not touch.
#[allow(clippy::too_many_arguments)]
#[inline]
fn wall_contact(
    wall: &Wall,
    st: &mut ContactState,
    en: Option<&mut ContactEnergy>,
    cm: &ContactModel,
    x: &Vec3,
    r: f64,
    v: &Vec3,
    w: &Vec3,
    dt: f64,
) -> Option<(Vec3, Vec3, Vec3)> {
    let (gap, n, vw) = wall.probe(x, r);
    if gap >= 0.0 {
        *st = ContactState::default();
        if let Some(en) = en {
            *en = ContactEnergy::default();
        }
        return None;
    }
    let overlap = -gap;
    let point = x - n * (r - 0.5 * overlap);
    let vrel = (v + w.cross(&(point - x))) - vw;
    let spin = 0.5 * w.dot(&n) * dt;
    let kn = cm.kn_wall(r);
    let ks = kn / cm.stiffness_ratio;
    let fw = update_linear(st, &n, overlap, &vrel, spin, kn, ks, wall.friction, dt, en);
    Some((fw, point, vw))
}

/// PFC's local non-viscous damping: Fd_k = −α·|F_k|·sign(v_k) per component.
#[inline]
fn damping_force(f: &Vec3, v: &Vec3, alpha: f64) -> Vec3 {
    if alpha == 0.0 {
        return Vec3::zeros();
    }
    Vec3::new(
        -alpha * f.x.abs() * sign(v.x),
        -alpha * f.y.abs() * sign(v.y),
        -alpha * f.z.abs() * sign(v.z),
    )
}

/// The sign of x as PFC's local damping uses it: +1, −1, or 0 at 0.
#[inline]
pub(crate) fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Sum K quantities over `items` in fixed-size chunks combined in a fixed order: the same bits for
/// any thread count.
fn det_sums<T: Sync, const K: usize>(
    scratch: &mut Vec<f64>,
    items: &[T],
    f: impl Fn(usize, &T) -> [f64; K] + Sync,
) -> [f64; K] {
    let nchunks = items.len().div_ceil(CHUNK);
    scratch.clear();
    scratch.resize(nchunks * K, 0.0);
    scratch
        .par_chunks_mut(K)
        .zip(items.par_chunks(CHUNK))
        .enumerate()
        .for_each(|(c, (s, chunk))| {
            let mut acc = [0.0; K];
            for (k, it) in chunk.iter().enumerate() {
                let v = f(c * CHUNK + k, it);
                for q in 0..K {
                    acc[q] += v[q];
                }
            }
            s.copy_from_slice(&acc);
        });
    let mut out = [0.0; K];
    for s in scratch.chunks(K) {
        for q in 0..K {
            out[q] += s[q];
        }
    }
    out
}

fn validate_config(c: &EngineConfig) -> Result<(), EngineError> {
    let bad = |field, value: f64, why| {
        Err(EngineError::InvalidSetting {
            field,
            value: value.to_string(),
            why,
        })
    };
    if !(c.contact.modulus > 0.0 && c.contact.modulus.is_finite()) {
        return bad("contact.modulus", c.contact.modulus, "must be positive");
    }
    if !(c.contact.stiffness_ratio > 0.0 && c.contact.stiffness_ratio.is_finite()) {
        return bad(
            "contact.stiffness_ratio",
            c.contact.stiffness_ratio,
            "must be positive",
        );
    }
    if !(c.contact.friction >= 0.0 && c.contact.friction.is_finite()) {
        return bad(
            "contact.friction",
            c.contact.friction,
            "must be zero or positive",
        );
    }
    if !(0.0..1.0).contains(&c.damping) {
        return bad("damping", c.damping, "must be in [0, 1)");
    }
    if !(c.skin > 0.0 && c.skin.is_finite()) {
        return bad("skin", c.skin, "must be positive");
    }
    match c.timestep {
        Timestep::Auto { safety } if !(safety > 0.0 && safety <= 1.0) => {
            return bad("timestep.safety", safety, "must be in (0, 1]");
        }
        Timestep::Fixed(dt) if !(dt > 0.0 && dt.is_finite()) => {
            return bad("timestep", dt, "must be positive");
        }
        _ => {}
    }
    if c.threads == Some(0) {
        return bad("threads", 0.0, "must be at least 1");
    }
    Ok(())
}
