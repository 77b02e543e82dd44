//! The same-event rule (paper section 2.2.2, Figs. 4 and 5) and the state of an open event.
//!
//! # The rule
//!
//! * Each crack `k` has two source particles (the broken bond's), a zone `Z_k`, the ball centred on
//!   the crack with radius `R_k` = the diameter of the larger source particle, and a duration
//!   `T_k = R_k / v_c`: the time a crack running at `v_c` (a fraction of the shear-wave speed)
//!   needs to go from the centre of its zone to its edge.
//! * A new crack `k` (time `t_k`, position `x_k`, particles `a, b`) joins an open event `E` when
//!   all three hold:
//!   1. time: `t_k ≤ end(E)` (within the event's duration);
//!   2. space: `x_k ∈ ⋃_{j ∈ E} Z_j` (inside the event's zone, the union of its cracks' zones);
//!   3. mechanics, by the scene's [`SameEventRule`]:
//!      * `contacts` (the paper's, default): `a` or `b` is a source particle of `E`, i.e. the
//!        crack occurs at another contact point of the event's source particles ("Only when new
//!        cracks occur at other contact points of the source particles (Particles A and B) are
//!        they likely to be the same AE event");
//!      * `neighbours` (wider): or `a` or `b` is a neighbour of one (a particle that has an
//!        interaction with a source particle now or at the end of the step before).
//! * On joining, `E` takes the new crack's source particles, its zone becomes `Z_E ∪ Z_k`, its
//!   centre the geometric centre (mean position) of all its cracks, and
//!   `end(E) ← max(end(E), t_k + T_k)`.
//! * A crack that fits no open event starts a new one with `end = t_k + T_k`.
//!
//! # Force baselines: the change since the event began
//!
//! The moment tensor is the change of the forces since the event began, for every source
//! particle, also one that joins later. When an event starts, the forces just before its crack
//! are kept for its two source particles and for every particle they interact with (the
//! *candidates*: under the `contacts` rule the next source particle is one of them). A particle
//! that joins as a source takes its candidate baseline, so it is measured against the event's
//! start; the neighbours of a new source particle become candidates with the forces of that
//! moment (the state just before its crack; the engine keeps no older one), which is the event's
//! start for the first ring and a later time for the second. A source particle with no candidate
//! baseline (possible under the `neighbours` rule) takes the forces just before its own crack;
//! [`super::AeEvent::late_baselines`] counts both kinds of later baseline, so a run says how often
//! a source was measured from later than the event's start. The interactions include the
//! platens (walls) and the membrane.
//!
//! When a crack joins, the centre moves, and the arms of later steps are measured from the new
//! centre. The tensor changes little by it: `M_ij` shifts by `−c_j Σ ΔF_i`, and the net force
//! change on the source particles is small in a quasi-static test (each particle is near
//! equilibrium before and after).
//!
//! # A crack that fits two open events
//!
//! It joins the **earliest** of them (the one that started first, i.e. the lowest event id). The
//! paper's rule is sequential: a later crack is superposed on the event that already contains the
//! cracks before it, so the event that began first is the one the rupture grew from. Merging the
//! two events instead would have to rewrite the moment-tensor history of both (their peaks were
//! found over different source sets and centres), and would make an event's content depend on a
//! crack that came after its peak. The case is rare (two open zones overlap and both
//! neighbourhoods contain the crack); the catalogue counts it in
//! [`super::AeCatalogue::ambiguous_cracks`] so a run can say how often it happened.

use super::config::SameEventRule;
use super::moment::MomentTensor;
use super::probe::{ForceProbe, Interaction, InteractionKey};
use crate::engine::{CrackKind, Vec3};

/// Force of one interaction on a source particle just before the event began (or, see the module
/// doc, the earliest time the monitor could see it).
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub(crate) struct Baseline {
    pub key: InteractionKey,
    pub other: u32,
    pub point: Vec3,
    pub force: Vec3,
}

/// A source particle of an event and its baseline (sorted by key).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub(crate) struct Source {
    pub particle: u32,
    pub baseline: Vec<Baseline>,
    /// Whether the baseline is the forces just before the event's first crack.
    pub at_start: bool,
}

/// An event whose duration has not ended yet.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub(crate) struct OpenEvent {
    pub id: u64,
    pub start_time: f64,
    pub end_time: f64,
    pub axial_strain_start: f64,
    pub crack_ids: Vec<u32>,
    /// (crack position, zone radius) of each crack: the zone is their union.
    pub zones: Vec<(Vec3, f64)>,
    pub position_sum: Vec3,
    pub n_tensile: u32,
    pub n_shear: u32,
    pub sources: Vec<Source>,
    /// Baselines of the particles the source particles interact with, kept in case one joins.
    pub candidates: Vec<Source>,
    /// Σ of the source particles' diameters \[m\].
    pub source_diameter_sum: f64,
    pub peak: MomentTensor,
    pub peak_m0: f64,
    pub peak_time: f64,
    pub steps_evaluated: u32,
}

impl OpenEvent {
    /// Geometric centre of the event's cracks \[m\].
    #[inline]
    pub fn centre(&self) -> Vec3 {
        self.position_sum / self.crack_ids.len() as f64
    }

    #[inline]
    pub fn is_source(&self, p: u32) -> bool {
        self.sources.iter().any(|s| s.particle == p)
    }

    /// Rule 1 and 2: within the duration and inside the zone (cheap, no probe query).
    pub fn fits_in_time_and_space(&self, t: f64, x: &Vec3) -> bool {
        t <= self.end_time
            && self
                .zones
                .iter()
                .any(|(c, r)| (x - c).norm_squared() <= r * r)
    }

    /// Rule 3: one of `particles` is a source particle (`contacts`) or a neighbour of one
    /// (`neighbours`).
    pub fn involves<P: ForceProbe + ?Sized>(
        &self,
        probe: &P,
        particles: [u32; 2],
        rule: SameEventRule,
        scratch: &mut Vec<Interaction>,
    ) -> bool {
        if particles.iter().any(|&p| self.is_source(p)) {
            return true;
        }
        if rule == SameEventRule::Contacts {
            return false;
        }
        let hit = |list: &[Interaction]| list.iter().any(|i| particles.contains(&i.other));
        for s in &self.sources {
            probe.interactions_prev(s.particle, scratch);
            if hit(scratch) {
                return true;
            }
            probe.interactions(s.particle, scratch);
            if hit(scratch) {
                return true;
            }
        }
        false
    }

    /// Adds a crack to the event (its source particles' baselines are added by the caller).
    pub fn add_crack(
        &mut self,
        id: u32,
        t: f64,
        x: Vec3,
        zone_radius: f64,
        duration: f64,
        kind: CrackKind,
    ) {
        self.crack_ids.push(id);
        self.zones.push((x, zone_radius));
        self.position_sum += x;
        self.end_time = self.end_time.max(t + duration);
        match kind {
            CrackKind::Tensile => self.n_tensile += 1,
            CrackKind::Shear => self.n_shear += 1,
        }
    }

    /// The moment tensor now (the paper's eq. 9), see [`super::moment`] for the sign:
    /// `M_ij = −Σ_p Σ_c (F_now − F_before)_i (x_c − x_centre)_j`, symmetrised.
    ///
    /// Interactions between two source particles of the event are skipped: they are internal to
    /// the source volume, and summed from both sides they cancel exactly by Newton's third law
    /// (equal and opposite forces at the same point), which is what the equivalent-body-force view
    /// of Hazzard & Young implies. Skipping them gives that result without relying on the engine
    /// reporting bit-identical opposite forces and points. An interaction missing on either side
    /// (a bond that broke, a contact that opened or formed) counts as zero force on that side; its
    /// arm is taken from the side where it exists (now if present, else before).
    pub fn moment_now<P: ForceProbe + ?Sized>(
        &self,
        probe: &P,
        scratch: &mut Vec<Interaction>,
    ) -> MomentTensor {
        let c = self.centre();
        let mut m = MomentTensor::zero();
        for s in &self.sources {
            probe.interactions(s.particle, scratch);
            scratch.sort_unstable_by_key(|i| i.key);
            let (now, before) = (&scratch[..], &s.baseline[..]);
            let (mut i, mut j) = (0, 0);
            while i < now.len() || j < before.len() {
                // (other, point, ΔF on p)
                let (other, point, df) = match (now.get(i), before.get(j)) {
                    (Some(a), Some(b)) if a.key == b.key => {
                        i += 1;
                        j += 1;
                        (a.other, a.point, a.force_on_particle - b.force)
                    }
                    (Some(a), Some(b)) if a.key < b.key => {
                        i += 1;
                        (a.other, a.point, a.force_on_particle)
                    }
                    (Some(a), None) => {
                        i += 1;
                        (a.other, a.point, a.force_on_particle)
                    }
                    (_, Some(b)) => {
                        j += 1;
                        (b.other, b.point, -b.force)
                    }
                    (None, None) => unreachable!(),
                };
                if self.is_source(other) {
                    continue;
                }
                m.add_force(&(-df), &(point - c));
            }
        }
        m.symmetrised()
    }
}
