//! The observers a run composes: each is built only when the scene names it.

use crate::ae::AeMonitor;
use crate::engine::membrane::Membrane;
use crate::engine::Engine;
use crate::output::stream::StreamFiles;
use crate::output::McapObserver;
use crate::procedure::triaxial::{Observer, Record};

/// The AE model after every step, with the wall time it takes.
pub struct AeObserver {
    pub monitor: AeMonitor,
    pub wall_time_s: f64,
}

impl AeObserver {
    pub fn new(monitor: AeMonitor) -> Self {
        AeObserver {
            monitor,
            wall_time_s: 0.0,
        }
    }
}

impl Observer for AeObserver {
    fn on_step(&mut self, e: &Engine, strain: f64) {
        let t = std::time::Instant::now();
        self.monitor.on_step(e, e.cracks(), strain);
        self.wall_time_s += t.elapsed().as_secs_f64();
    }
}

/// The observers of one test, in the order they see each step: the AE model, then the MCAP
/// writer (which draws the events the AE model has closed).
pub struct RunObservers {
    pub ae: Option<AeObserver>,
    pub mcap: Option<McapObserver>,
    /// Set (to the signal's number) to stop the test at the next step.
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicUsize>>,
    /// The streamed CSV files (a run with an output folder).
    pub stream: Option<StreamFiles>,
}

impl Observer for RunObservers {
    fn on_step(&mut self, e: &Engine, strain: f64) {
        if let Some(a) = self.ae.as_mut() {
            a.on_step(e, strain);
        }
        if let Some(m) = self.mcap.as_mut() {
            m.on_step(e);
        }
        if let Some(s) = self.stream.as_mut() {
            s.on_step(e, strain);
        }
    }
    fn on_record(&mut self, e: &Engine, membrane: Option<&Membrane>, r: &Record) {
        if let Some(s) = self.stream.as_mut() {
            s.on_record(r);
        }
        if let Some(m) = self.mcap.as_mut() {
            let closed = self
                .ae
                .as_ref()
                .map_or(&[][..], |a| a.monitor.closed_events());
            m.on_record(e, membrane, r, closed);
        }
    }
    fn stop_requested(&self) -> bool {
        self.stop
            .as_ref()
            .is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed) != 0)
    }
}
