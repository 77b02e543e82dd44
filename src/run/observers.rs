//! The observers a run composes: each is built only when the scene names it.

use crate::ae::AeMonitor;
use crate::engine::membrane::Membrane;
use crate::engine::Engine;
use crate::output::stream::StreamFiles;
use crate::output::{McapObserver, VtkObserver};
use crate::procedure::triaxial::{Observer, Record, TestState};
use crate::run::{checkpoint, EventSink, RunError, RunEvent};
use std::path::PathBuf;
use std::time::{Duration, Instant};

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
/// writer (which draws the events the AE model has closed), then the ParaView writer (which
/// writes each crack's AE event).
pub struct RunObservers {
    pub ae: Option<AeObserver>,
    pub mcap: Option<McapObserver>,
    /// The ParaView files; a failure to write one stops the test (the run reports it).
    pub vtk: Option<VtkObserver>,
    /// Set (to the signal's number) to stop the test at the next step.
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicUsize>>,
    /// The streamed CSV files (a run with an output folder).
    pub stream: Option<StreamFiles>,
    /// Where and how often the test's checkpoints go (a run with an output folder).
    pub checkpoints: Option<Checkpoints>,
}

/// The checkpoints of one test ([`checkpoint`]).
pub struct Checkpoints {
    pub dir: PathBuf,
    pub scene_hash: String,
    pub confining_pa: f64,
    /// None: only at a graceful stop.
    pub every: Option<Duration>,
    pub last: Instant,
    pub on_event: Option<EventSink>,
    /// The first failure to write one: the test stops, and the run reports it.
    pub error: Option<RunError>,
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
        if let Some(v) = self.vtk.as_mut() {
            v.on_step(e, strain);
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
        if let Some(v) = self.vtk.as_mut() {
            let events = self
                .ae
                .as_ref()
                .map_or(&[][..], |a| a.monitor.crack_events());
            v.on_record(e, membrane, r, events);
        }
    }
    fn stop_requested(&self) -> bool {
        self.checkpoints.as_ref().is_some_and(|c| c.error.is_some())
            || self.vtk.as_ref().is_some_and(|v| v.failed())
            || self
                .stop
                .as_ref()
                .is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed) != 0)
    }
    fn checkpoint_due(&mut self) -> bool {
        self.checkpoints
            .as_ref()
            .is_some_and(|c| c.every.is_some_and(|d| c.last.elapsed() >= d))
    }
    fn checkpoint(&mut self, e: &Engine, state: &TestState) {
        let Some(c) = self.checkpoints.as_mut() else {
            return;
        };
        if c.error.is_some() {
            return;
        }
        let t = Instant::now();
        if let Some(Err(err)) = self.stream.as_mut().map(|s| s.flush_now()) {
            c.error = Some(RunError::Checkpoint(format!(
                "not written: the streamed files: {err}"
            )));
            return;
        }
        let snapshot = e.snapshot();
        let membrane = e
            .boundaries()
            .first()
            .and_then(|b| b.as_any().downcast_ref::<Membrane>());
        let ae = self.ae.as_ref().map(|a| a.monitor.state());
        let body = checkpoint::BodyRef {
            engine: &snapshot,
            membrane,
            test: state,
            ae: ae.as_ref(),
            ae_wall_time_s: self.ae.as_ref().map_or(0.0, |a| a.wall_time_s),
        };
        match checkpoint::write(&c.dir, &c.scene_hash, c.confining_pa, &body) {
            Ok(bytes) => {
                if let Some(f) = &c.on_event {
                    f(&RunEvent::Checkpointed {
                        stage: state.stage_name(),
                        step: e.steps(),
                        bytes,
                        seconds: t.elapsed().as_secs_f64(),
                    });
                }
            }
            Err(err) => c.error = Some(err),
        }
        c.last = Instant::now();
    }
}
