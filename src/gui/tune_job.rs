//! One tuning running off the UI thread: `tune::run::tune` on a worker thread, its progress
//! (one message a generation) on a bounded channel and its result on another, both drained by
//! the app each frame (in `logic`, so a hidden window keeps up). Cancel raises the run's
//! [`CancelFlag`]: the tuner returns its best so far, checked, with `cancelled` set. Dropping
//! the job raises it too, so an abandoned run does not keep a core busy.

use std::sync::Arc;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, TryRecvError};

use crate::tune::Problem;
use crate::tune::optim::{CancelFlag, Progress};
use crate::tune::run::{TuneOptions, TuneResult, tune};

/// Progress messages buffered at most: a frame drains them all, and a slow frame only loses
/// intermediate points of the curve (the last one sent after it is kept).
const PROGRESS_CAPACITY: usize = 256;

/// A tuning in flight.
#[derive(Debug)]
pub struct TuneJob {
    progress: Receiver<Progress>,
    result: Receiver<Result<TuneResult, String>>,
    flag: Arc<CancelFlag>,
    started: Instant,
}

impl TuneJob {
    /// Starts tuning `problem` with `options` on a worker thread.
    pub fn start(problem: Problem, options: TuneOptions) -> Self {
        let (ptx, prx) = crossbeam_channel::bounded(PROGRESS_CAPACITY);
        let (rtx, rrx) = crossbeam_channel::bounded(1);
        // A full channel drops the point rather than slow the search down.
        let flag = Arc::new(CancelFlag::with_progress(move |p: &Progress| {
            let _ = ptx.try_send(p.clone());
        }));
        let monitor = flag.clone();
        let spawned = std::thread::Builder::new()
            .name("tune".into())
            .spawn(move || {
                let r = tune(&problem, &options, &*monitor).map_err(|e| e.to_string());
                let _ = rtx.send(r);
            });
        if let Err(e) = spawned {
            let (tx, rx) = crossbeam_channel::bounded(1);
            let _ = tx.send(Err(format!("cannot start the tuning thread: {e}")));
            return TuneJob {
                progress: prx,
                result: rx,
                flag,
                started: Instant::now(),
            };
        }
        TuneJob {
            progress: prx,
            result: rrx,
            flag,
            started: Instant::now(),
        }
    }

    /// Asks the run to stop; its best so far still arrives as the result.
    pub fn cancel(&self) {
        self.flag.cancel();
    }

    /// True once cancel was asked.
    pub fn is_cancelled(&self) -> bool {
        self.flag.is_cancelled()
    }

    /// How long it has run.
    pub fn elapsed(&self) -> Duration {
        self.started.elapsed()
    }

    /// The progress reported since the last call.
    pub fn drain_progress(&self) -> Vec<Progress> {
        self.progress.try_iter().collect()
    }

    /// The result, once there is one.
    pub fn poll(&self) -> Option<Result<TuneResult, String>> {
        match self.result.try_recv() {
            Ok(r) => Some(r),
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => {
                Some(Err("the tuning thread ended without a result".into()))
            }
        }
    }
}

impl Drop for TuneJob {
    fn drop(&mut self) {
        self.flag.cancel();
    }
}
