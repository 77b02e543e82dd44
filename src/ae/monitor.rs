//! The AE observer: call [`AeMonitor::on_step`] after every engine step, [`AeMonitor::finish`] at
//! the end.

use super::catalogue::{AeCatalogue, AeEvent};
use super::cluster::{Baseline, OpenEvent, Source};
use super::config::{AeConfig, AeError};
use super::decompose::decompose;
use super::moment::{moment_magnitude, moment_magnitude_2d, MomentTensor, TensorComponents};
use super::probe::{ForceProbe, Interaction};
use crate::engine::Crack;

/// Turns microcracks into AE events while the engine runs.
///
/// Cost: with no open event and no new crack, `on_step` does two comparisons and returns (no
/// probe query, no allocation). An open event costs, per step, one `interactions` query and a
/// sort of ~10 interactions per source particle. Allocation happens only when cracks arrive
/// (new event, new source particle); buffers of closed events are recycled.
#[derive(Debug)]
pub struct AeMonitor {
    config: AeConfig,
    vs: f64,
    crack_speed: f64,
    open: Vec<OpenEvent>,
    closed: Vec<AeEvent>,
    crack_event: Vec<u64>,
    next_event: u64,
    ambiguous: u32,
    scratch: Vec<Interaction>,
    pool: Vec<Vec<Baseline>>,
    matches: Vec<usize>,
    others: Vec<u32>,
}

/// The state of an [`AeMonitor`] (its configuration aside), for checkpoints.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct AeMonitorState {
    open: Vec<OpenEvent>,
    closed: Vec<AeEvent>,
    crack_event: Vec<u64>,
    next_event: u64,
    ambiguous: u32,
}

impl AeMonitor {
    /// Checks the configuration and builds an idle monitor.
    pub fn new(config: AeConfig) -> Result<Self, AeError> {
        let crack_speed = config.validate()?;
        let vs = config.shear_wave.value()?;
        Ok(AeMonitor {
            config,
            vs,
            crack_speed,
            open: Vec::new(),
            closed: Vec::new(),
            crack_event: Vec::new(),
            next_event: 0,
            ambiguous: 0,
            scratch: Vec::with_capacity(32),
            pool: Vec::new(),
            matches: Vec::new(),
            others: Vec::with_capacity(32),
        })
    }

    /// What the monitor has seen so far (open and closed events, the crack → event map), for a
    /// checkpoint: [`AeMonitor::with_state`] with the same configuration goes on from there as
    /// this one would.
    pub fn state(&self) -> AeMonitorState {
        AeMonitorState {
            open: self.open.clone(),
            closed: self.closed.clone(),
            crack_event: self.crack_event.clone(),
            next_event: self.next_event,
            ambiguous: self.ambiguous,
        }
    }

    /// A monitor with `config` (the one the state was taken with) in the state `s`.
    pub fn with_state(config: AeConfig, s: AeMonitorState) -> Result<Self, AeError> {
        let mut m = AeMonitor::new(config)?;
        m.open = s.open;
        m.closed = s.closed;
        m.crack_event = s.crack_event;
        m.next_event = s.next_event;
        m.ambiguous = s.ambiguous;
        Ok(m)
    }

    /// Shear-wave speed in use \[m/s\].
    pub fn shear_wave_speed(&self) -> f64 {
        self.vs
    }

    /// Crack speed in use \[m/s\].
    pub fn crack_speed(&self) -> f64 {
        self.crack_speed
    }

    /// Number of events whose duration has not ended.
    pub fn open_events(&self) -> usize {
        self.open.len()
    }

    /// Events closed so far (in order of closing).
    pub fn closed_events(&self) -> &[AeEvent] {
        &self.closed
    }

    /// The event of each crack so far, by crack id (a crack's event is known when it forms).
    pub fn crack_events(&self) -> &[u64] {
        &self.crack_event
    }

    /// Call after every engine step.
    ///
    /// * `probe`: the engine after the step (`time()` is the end of the step; `interactions_prev`
    ///   is the state at the end of the step before).
    /// * `new_cracks`: the cracks that formed in this step, in the engine's order (crack ids are
    ///   assigned in order of arrival, so they match the engine's crack list if it keeps all cracks
    ///   in that order).
    /// * `axial_strain`: the specimen's axial strain now; recorded for events that start now.
    ///
    /// Order of work: events whose duration ended before now are closed; each new crack joins an
    /// open event or starts one (see [`super::cluster`]); every open event's moment tensor is
    /// evaluated and its peak kept.
    pub fn on_step<P: ForceProbe + ?Sized>(
        &mut self,
        probe: &P,
        new_cracks: &[Crack],
        axial_strain: f64,
    ) {
        if self.open.is_empty() && new_cracks.is_empty() {
            return;
        }
        let now = probe.time();
        self.close_ended(now);
        for c in new_cracks {
            self.add_crack(probe, c, axial_strain);
        }
        for e in &mut self.open {
            let m = e.moment_now(probe, &mut self.scratch);
            let m0 = m.scalar_moment();
            if e.steps_evaluated == 0 || m0 > e.peak_m0 {
                e.peak = m;
                e.peak_m0 = m0;
                e.peak_time = now;
            }
            e.steps_evaluated += 1;
        }
    }

    /// Closes every open event (marked `truncated` if its duration had not ended) and returns the
    /// catalogue.
    pub fn finish(mut self) -> AeCatalogue {
        let open = std::mem::take(&mut self.open);
        for e in open {
            self.close(e, true);
        }
        let mut events = std::mem::take(&mut self.closed);
        events.sort_by_key(|e| e.id);
        AeCatalogue {
            events,
            crack_event: self.crack_event,
            shear_wave_speed: self.vs,
            shear_wave_source: self.config.shear_wave.describe(),
            crack_speed: self.crack_speed,
            crack_speed_fraction: self.config.crack_speed_fraction,
            mw_constant: self.config.mw_constant,
            ambiguous_cracks: self.ambiguous,
            same_event_rule: self.config.same_event_rule,
        }
    }

    fn close_ended(&mut self, now: f64) {
        let mut i = 0;
        while i < self.open.len() {
            if self.open[i].end_time < now {
                let e = self.open.remove(i);
                self.close(e, false);
            } else {
                i += 1;
            }
        }
    }

    fn close(&mut self, mut e: OpenEvent, truncated: bool) {
        let m: MomentTensor = e.peak;
        let c = e.centre();
        let diameter = e.source_diameter_sum / e.sources.len().max(1) as f64;
        let ev = AeEvent {
            id: e.id,
            start_time: e.start_time,
            end_time: e.end_time,
            peak_time: e.peak_time,
            axial_strain_start: e.axial_strain_start,
            centre: [c.x, c.y, c.z],
            n_tensile: e.n_tensile,
            n_shear: e.n_shear,
            n_source_particles: e.sources.len() as u32,
            m0: e.peak_m0,
            mw: moment_magnitude(e.peak_m0, self.config.mw_constant),
            source_diameter_m: diameter,
            mw_2d: moment_magnitude_2d(e.peak_m0, diameter, self.config.mw_constant),
            late_baselines: e.sources.iter().filter(|s| !s.at_start).count() as u32,
            tensor: TensorComponents::from(&m),
            eigenvalues: m.eigenvalues(),
            decomposition: decompose(&m),
            steps_evaluated: e.steps_evaluated,
            truncated,
            crack_ids: std::mem::take(&mut e.crack_ids),
        };
        for s in e.sources.drain(..).chain(e.candidates.drain(..)) {
            let mut b = s.baseline;
            b.clear();
            self.pool.push(b);
        }
        self.closed.push(ev);
    }

    fn add_crack<P: ForceProbe + ?Sized>(&mut self, probe: &P, c: &Crack, axial_strain: f64) {
        let id = self.crack_event.len() as u32;
        let [a, b] = c.particles;
        let zone_radius = 2.0 * probe.radius(a).max(probe.radius(b));
        let duration = zone_radius / self.crack_speed;

        self.matches.clear();
        let rule = self.config.same_event_rule;
        for (k, e) in self.open.iter().enumerate() {
            if e.fits_in_time_and_space(c.time, &c.position)
                && e.involves(probe, c.particles, rule, &mut self.scratch)
            {
                self.matches.push(k);
            }
        }
        if self.matches.len() > 1 {
            self.ambiguous += 1;
        }
        let k = match self.matches.first() {
            // `open` is in order of creation, so the first match is the earliest event.
            Some(&k) => k,
            None => {
                self.open.push(OpenEvent {
                    id: self.next_event,
                    start_time: c.time,
                    end_time: c.time,
                    axial_strain_start: axial_strain,
                    crack_ids: Vec::new(),
                    zones: Vec::new(),
                    position_sum: Default::default(),
                    n_tensile: 0,
                    n_shear: 0,
                    sources: Vec::new(),
                    candidates: Vec::new(),
                    source_diameter_sum: 0.0,
                    peak: MomentTensor::zero(),
                    peak_m0: 0.0,
                    peak_time: c.time,
                    steps_evaluated: 0,
                });
                self.next_event += 1;
                self.open.len() - 1
            }
        };
        let e = &mut self.open[k];
        let starts = e.crack_ids.is_empty();
        e.add_crack(id, c.time, c.position, zone_radius, duration, c.kind);
        self.crack_event.push(e.id);
        for p in c.particles {
            if e.is_source(p) {
                continue;
            }
            e.source_diameter_sum += 2.0 * probe.radius(p);
            let src = match e.candidates.iter().position(|s| s.particle == p) {
                Some(i) => e.candidates.swap_remove(i),
                None => Source {
                    particle: p,
                    baseline: baseline_now(probe, p, &mut self.pool, &mut self.scratch),
                    at_start: starts,
                },
            };
            e.sources.push(src);
        }
        // the particles the new sources interact with: candidates, with the forces of now
        // (for an event that starts now: its start)
        for p in c.particles {
            probe.interactions_prev(p, &mut self.scratch);
            self.others.clear();
            self.others.extend(self.scratch.iter().map(|i| i.other));
            for &o in &self.others {
                if o == super::probe::NOT_A_PARTICLE
                    || e.is_source(o)
                    || e.candidates.iter().any(|s| s.particle == o)
                {
                    continue;
                }
                let baseline = baseline_now(probe, o, &mut self.pool, &mut self.scratch);
                e.candidates.push(Source {
                    particle: o,
                    baseline,
                    at_start: starts,
                });
            }
        }
    }
}

/// The forces on `p` just before the last step's cracks, sorted by key, in a pooled buffer.
fn baseline_now<P: ForceProbe + ?Sized>(
    probe: &P,
    p: u32,
    pool: &mut Vec<Vec<Baseline>>,
    scratch: &mut Vec<Interaction>,
) -> Vec<Baseline> {
    let mut baseline = pool.pop().unwrap_or_default();
    probe.interactions_prev(p, scratch);
    baseline.extend(scratch.iter().map(|i| Baseline {
        key: i.key,
        other: i.other,
        point: i.point,
        force: i.force_on_particle,
    }));
    baseline.sort_unstable_by_key(|b| b.key);
    baseline
}
