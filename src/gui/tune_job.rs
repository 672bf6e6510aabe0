//! One tuning running off the UI thread: `tune::run::tune` as a [`Job`], its progress (one
//! message a generation) on the job's bounded channel and its result, each arrival asking for
//! a repaint; the app drains them in `logic`, so a hidden window keeps up. Cancel raises the
//! run's [`CancelFlag`] (the job's cancel hook): the tuner returns its best so far, checked,
//! with `cancelled` set. Dropping the job raises it too, so an abandoned run does not keep a
//! core busy.

use std::sync::{Arc, OnceLock};
use std::time::Duration;

use super::job::{Job, Repaint, Worker};
use crate::tune::Problem;
use crate::tune::optim::{CancelFlag, Progress};
use crate::tune::run::{TuneOptions, TuneResult, tune};

/// A tuning in flight.
#[derive(Debug)]
pub struct TuneJob {
    job: Job<Result<TuneResult, String>, Progress>,
}

impl TuneJob {
    /// Starts tuning `problem` with `options` in the background.
    pub fn start(problem: Problem, options: TuneOptions, repaint: &Repaint) -> Self {
        // The tuner's progress hook forwards to the job's worker, known once it runs.
        let worker: Arc<OnceLock<Worker<Progress>>> = Arc::new(OnceLock::new());
        let hook = worker.clone();
        let flag = Arc::new(CancelFlag::with_progress(move |p: &Progress| {
            if let Some(w) = hook.get() {
                w.progress(p.clone());
            }
        }));
        let monitor = flag.clone();
        let job = Job::spawn("tune", repaint, move |w: &Worker<Progress>| {
            let _ = worker.set(w.clone());
            tune(&problem, &options, &*monitor).map_err(|e| e.to_string())
        })
        .on_cancel(move || flag.cancel());
        TuneJob { job }
    }

    /// Asks the run to stop; its best so far still arrives as the result.
    pub fn cancel(&self) {
        self.job.cancel();
    }

    /// True once cancel was asked.
    pub fn is_cancelled(&self) -> bool {
        self.job.is_cancelled()
    }

    /// How long it has run.
    pub fn elapsed(&self) -> Duration {
        self.job.elapsed()
    }

    /// The progress reported since the last call.
    pub fn drain_progress(&self) -> Vec<Progress> {
        self.job.drain_progress()
    }

    /// The result, once there is one.
    pub fn poll(&mut self) -> Option<Result<TuneResult, String>> {
        self.job.poll().map(|r| r.and_then(|r| r))
    }
}
