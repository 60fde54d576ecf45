//! The evaluation engine: the one place where an analysis has instances integrated. Every
//! analysis (`crate::analysis`) plans its instances (the samples of a study, the points of a
//! Saltelli design or of a search), hands them to an [`Engine`] batch by batch with the
//! controller's [`Setup`], and gets their outcomes back (and the traces it asked for). No analysis
//! talks to a backend directly.
//!
//! The engine owns what a long evaluation needs besides the integration itself:
//! - **recovery**: a batch that does not fit the device is split in halves and retried; any other
//!   device failure moves this batch and every later one to the CPU reference path (f64). Each
//!   such event is said once on stderr (unless quiet) and kept ([`Engine::events`]) for run.json;
//! - **interrupt**: the flag a Ctrl-C handler sets; analyses ask [`Engine::interrupted`] between
//!   batches, so a batch in flight always completes and is saved;
//! - **progress**: an optional bar on a terminal, advanced by every batch evaluated.
//!
//! The engine does not change what is computed: the same instances give the same outcomes as the
//! backend alone (the CPU fallback is the reference path the GPU is verified against).

use crate::backend::cpu::{CpuBackend, Precision};
use crate::backend::{Backend, BackendError, BatchResult, Group, TraceRequest};
use crate::sim::{Instance, Setup};
use anyhow::Result;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Integrates batches of instances on a backend, with the recovery, interrupt and progress rules
/// above.
pub struct Engine<'a> {
    primary: &'a dyn Backend,
    cpu: CpuBackend,
    on_cpu: bool,
    quiet: bool,
    interrupt: Arc<AtomicBool>,
    progress: indicatif::ProgressBar,
    /// What happened (a batch split, a fallback to the CPU), in words.
    pub events: Vec<String>,
}

impl<'a> Engine<'a> {
    /// An engine on `primary`; `quiet`: recovery events are kept but not printed. No interrupt
    /// flag (never interrupted) and no progress bar until [`Engine::with_interrupt`] and
    /// [`Engine::with_progress`].
    pub fn new(primary: &'a dyn Backend, quiet: bool) -> Self {
        Engine {
            primary,
            cpu: CpuBackend::new(Precision::F64),
            on_cpu: false,
            quiet,
            interrupt: Arc::new(AtomicBool::new(false)),
            progress: indicatif::ProgressBar::hidden(),
            events: Vec::new(),
        }
    }

    /// Watches `flag` (set by a Ctrl-C handler): [`Engine::interrupted`] reads it.
    pub fn with_interrupt(mut self, flag: Arc<AtomicBool>) -> Self {
        self.interrupt = flag;
        self
    }

    /// A progress bar of `total` runs, `done` of them already done (on a terminal, unless quiet),
    /// labelled with the backend and its device.
    pub fn with_progress(mut self, total: u64, done: u64) -> Self {
        use std::io::IsTerminal;
        if self.quiet || !std::io::stderr().is_terminal() {
            return self;
        }
        let pb = indicatif::ProgressBar::new(total);
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} runs  {per_sec}  ETA {eta}  {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        pb.set_position(done);
        pb.set_message(format!(
            "{} on {}",
            self.primary.name(),
            self.primary.device()
        ));
        self.progress = pb;
        self
    }

    /// Whether the interrupt flag is set: the analysis stops before its next batch.
    pub fn interrupted(&self) -> bool {
        self.interrupt.load(Ordering::SeqCst)
    }

    /// The progress bar's message (e.g. the best result so far).
    pub fn message(&self, msg: &str) {
        self.progress.set_message(msg.to_string());
    }

    /// A line on stderr that does not garble the progress bar.
    pub fn println(&self, line: &str) {
        if self.progress.is_hidden() {
            eprintln!("{line}");
        } else {
            self.progress.println(line);
        }
    }

    /// Clears the progress bar (the evaluation is over).
    pub fn finish(&self) {
        self.progress.finish_and_clear();
    }

    fn say(&mut self, msg: String) {
        if !self.quiet {
            eprintln!("{msg}");
        }
        self.events.push(msg);
    }

    /// Integrates one batch: the outcome of every instance (in order) and the traces requested
    /// (`traces[k].index` into `instances`), recovering as described in the module's
    /// documentation; advances the progress bar by the batch.
    pub fn evaluate(
        &mut self,
        setup: &Setup<f64>,
        instances: &[Instance<f64>],
        traces: &[TraceRequest],
    ) -> Result<BatchResult> {
        let r = self.run(setup, instances, traces)?;
        self.progress.inc(instances.len() as u64);
        Ok(r)
    }

    /// Integrates the instances of several setups as one batch where the backend can (the GPU:
    /// one dispatch sequence for the candidates of a tune generation): each group's outcomes, in
    /// order, as [`Engine::evaluate`] gives them. A batch that does not fit runs group by group,
    /// each as `evaluate` runs a batch (split in halves while it does not fit); any other failure
    /// moves it to the CPU reference path as `evaluate` does.
    pub fn evaluate_groups(&mut self, groups: &[Group<'_>]) -> Result<Vec<BatchResult>> {
        let total: usize = groups.iter().map(|g| g.instances.len()).sum();
        let r = if self.primary.name() == "cpu" {
            self.primary.run_groups(groups)?
        } else if self.on_cpu {
            self.cpu.run_groups(groups)?
        } else {
            match self.primary.run_groups(groups) {
                Ok(r) => r,
                Err(BackendError::Interrupted) => return Err(BackendError::Interrupted.into()),
                Err(BackendError::OutOfMemory(m)) => {
                    self.say(format!(
                        "{}: a batch of {} setups does not fit ({m}); running them one by one",
                        self.primary.name(),
                        groups.len()
                    ));
                    let mut out = Vec::with_capacity(groups.len());
                    for g in groups {
                        out.push(self.run(g.setup, g.instances, &[])?);
                    }
                    out
                }
                Err(e) => {
                    self.say(format!(
                        "{} failed ({e}); this batch and the rest run on the CPU reference path",
                        self.primary.name()
                    ));
                    self.on_cpu = true;
                    self.cpu.run_groups(groups)?
                }
            }
        };
        self.progress.inc(total as u64);
        Ok(r)
    }

    fn run(
        &mut self,
        setup: &Setup<f64>,
        instances: &[Instance<f64>],
        traces: &[TraceRequest],
    ) -> Result<BatchResult> {
        if self.primary.name() == "cpu" {
            // The CPU path is its own fallback (with its own threads and precision).
            return Ok(self.primary.run(setup, instances, traces)?);
        }
        if self.on_cpu {
            return Ok(self.cpu.run(setup, instances, traces)?);
        }
        match self.primary.run(setup, instances, traces) {
            Ok(r) => Ok(r),
            Err(BackendError::OutOfMemory(m)) if instances.len() > 1 => {
                let half = instances.len() / 2;
                self.say(format!(
                    "{}: a batch of {} instances does not fit ({m}); retrying as two of {} and {}",
                    self.primary.name(),
                    instances.len(),
                    half,
                    instances.len() - half
                ));
                let (ta, tb): (Vec<TraceRequest>, Vec<TraceRequest>) =
                    traces.iter().partition(|t| t.index < half);
                let tb: Vec<_> = tb
                    .into_iter()
                    .map(|t: TraceRequest| TraceRequest {
                        index: t.index - half,
                        ..t
                    })
                    .collect();
                let mut a = self.run(setup, &instances[..half], &ta)?;
                let b = self.run(setup, &instances[half..], &tb)?;
                a.outcomes.extend(b.outcomes);
                a.traces
                    .extend(b.traces.into_iter().map(|(i, r)| (i + half, r)));
                Ok(a)
            }
            Err(BackendError::Interrupted) => Err(BackendError::Interrupted.into()),
            Err(e) => {
                self.say(format!(
                    "{} failed ({e}); this batch and the rest run on the CPU reference path",
                    self.primary.name()
                ));
                self.on_cpu = true;
                Ok(self.cpu.run(setup, instances, traces)?)
            }
        }
    }
}
