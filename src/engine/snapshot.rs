//! The engine's whole state between two steps, for checkpoints: every array the next step reads,
//! the Verlet lists and the previous step's forces among them, so that an engine rebuilt from a
//! snapshot steps on bit for bit as the one it was taken from. Not in it: the configuration (the
//! scene gives it again), the thread pool, the phase timers, and the boundaries (their owner
//! saves them as their concrete type and hands them back to [`Engine::from_snapshot`]).

use super::*;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EngineSnapshot {
    particles: Particles,
    bonds: Vec<Bond>,
    bond_out: Vec<PairOut>,
    bond_out_prev: Vec<PairOut>,
    bond_flag: Vec<u8>,
    bond_energy: Vec<f64>,
    bond_csr: Csr,
    con_pair: Vec<(u32, u32)>,
    con_state: Vec<ContactState>,
    con_out: Vec<PairOut>,
    con_out_prev: Vec<PairOut>,
    con_energy: Vec<ContactEnergy>,
    con_csr: Csr,
    walls: Vec<Wall>,
    wall_state: Vec<ContactState>,
    wall_force: Vec<Vec3>,
    wall_force_prev: Vec<Vec3>,
    wall_energy: Vec<ContactEnergy>,
    boundary_force: Vec<Vec3>,
    boundary_force_prev: Vec<Vec3>,
    pstep: Vec<PStep>,
    ref_pos: Vec<Vec3>,
    ref_rad: Vec<f64>,
    dt: f64,
    dt_crit: f64,
    time: f64,
    steps: u64,
    cracks: Vec<Crack>,
    energy: Energy,
    energy_guard: EnergyGuard,
    needs_rebuild: bool,
    rebuilds: u64,
    /// How many boundaries the engine had (the ones handed back must be as many).
    n_boundaries: usize,
}

impl EngineSnapshot {
    /// The steps the engine had taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }
}

impl Engine {
    /// The state between steps (a copy; the engine goes on unchanged).
    pub fn snapshot(&self) -> EngineSnapshot {
        EngineSnapshot {
            particles: self.particles.clone(),
            bonds: self.bonds.clone(),
            bond_out: self.bond_out.clone(),
            bond_out_prev: self.bond_out_prev.clone(),
            bond_flag: self.bond_flag.clone(),
            bond_energy: self.bond_energy.clone(),
            bond_csr: self.bond_csr.clone(),
            con_pair: self.con_pair.clone(),
            con_state: self.con_state.clone(),
            con_out: self.con_out.clone(),
            con_out_prev: self.con_out_prev.clone(),
            con_energy: self.con_energy.clone(),
            con_csr: self.con_csr.clone(),
            walls: self.walls.clone(),
            wall_state: self.wall_state.clone(),
            wall_force: self.wall_force.clone(),
            wall_force_prev: self.wall_force_prev.clone(),
            wall_energy: self.wall_energy.clone(),
            boundary_force: self.boundary_force.clone(),
            boundary_force_prev: self.boundary_force_prev.clone(),
            pstep: self.pstep.clone(),
            ref_pos: self.ref_pos.clone(),
            ref_rad: self.ref_rad.clone(),
            dt: self.dt,
            dt_crit: self.dt_crit,
            time: self.time,
            steps: self.steps,
            cracks: self.cracks.clone(),
            energy: self.energy,
            energy_guard: self.energy_guard,
            needs_rebuild: self.needs_rebuild,
            rebuilds: self.rebuilds,
            n_boundaries: self.boundaries.len(),
        }
    }

    /// The engine of `snapshot`, with `config` (the one it was built with: the thread count may
    /// differ, the results do not) and its boundaries in the order they were added, in the state
    /// of the snapshot (not stepped again: the forces they computed for the next step are in the
    /// snapshot). The array lengths are checked against the particle, bond, wall and boundary
    /// counts; a snapshot that does not fit is refused.
    pub fn from_snapshot(
        s: EngineSnapshot,
        config: EngineConfig,
        boundaries: Vec<Box<dyn Boundary>>,
    ) -> Result<Engine, EngineError> {
        validate_config(&config)?;
        s.particles.validate()?;
        let (n, nb, nc) = (s.particles.len(), s.bonds.len(), s.con_pair.len());
        let slots = n * s.walls.len().max(1);
        let fits = [
            s.bond_out.len() == nb,
            s.bond_out_prev.len() == nb,
            s.bond_flag.len() == nb,
            s.bond_energy.len() == nb,
            s.con_state.len() == nc,
            s.con_out.len() == nc,
            s.con_out_prev.len() == nc,
            s.con_energy.len() == nc,
            s.wall_state.len() == slots,
            s.wall_force.len() == slots,
            s.wall_force_prev.len() == slots,
            s.wall_energy.len() == slots,
            s.boundary_force.len() == n,
            s.boundary_force_prev.len() == n,
            s.pstep.len() == n,
            boundaries.len() == s.n_boundaries,
        ];
        if let Some(k) = fits.iter().position(|ok| !ok) {
            return Err(EngineError::InvalidSetting {
                field: "snapshot",
                value: format!("array {k} of {}", fits.len()),
                why: "its length does not fit the particle, bond, contact, wall or boundary counts",
            });
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(config.threads.unwrap_or(0))
            .build()
            .map_err(|e| EngineError::ThreadPool(e.to_string()))?;
        Ok(Engine {
            particles: s.particles,
            bonds: s.bonds,
            bond_out: s.bond_out,
            bond_out_prev: s.bond_out_prev,
            bond_flag: s.bond_flag,
            bond_energy: s.bond_energy,
            bond_csr: s.bond_csr,
            con_pair: s.con_pair,
            con_state: s.con_state,
            con_out: s.con_out,
            con_out_prev: s.con_out_prev,
            con_energy: s.con_energy,
            con_csr: s.con_csr,
            walls: s.walls,
            wall_state: s.wall_state,
            wall_force: s.wall_force,
            wall_force_prev: s.wall_force_prev,
            wall_energy: s.wall_energy,
            boundaries,
            boundary_force: s.boundary_force,
            boundary_force_prev: s.boundary_force_prev,
            pstep: s.pstep,
            ref_pos: s.ref_pos,
            ref_rad: s.ref_rad,
            config,
            dt: s.dt,
            dt_crit: s.dt_crit,
            time: s.time,
            steps: s.steps,
            cracks: s.cracks,
            energy: s.energy,
            energy_guard: s.energy_guard,
            needs_rebuild: s.needs_rebuild,
            rebuilds: s.rebuilds,
            scratch: Vec::new(),
            spare: Default::default(),
            times: PhaseTimes::default(),
            pool: Arc::new(pool),
        })
    }

    /// The boundaries, to save them (their owner knows their concrete types).
    pub fn boundaries(&self) -> &[Box<dyn Boundary>] {
        &self.boundaries
    }
}
