//! Background work of the review workspace: loading a whole session (`review::load_with`) and
//! writing an export, each on its own thread. The UI drains a bounded channel once per frame
//! (progress may be dropped when the channel is full; the result never is) and asks for a
//! repaint while a job runs, so the window stays responsive however long the session.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, TryRecvError, bounded};

use crate::review::{LoadError, LoadOptions, Progress, Review};

/// Messages of a load.
enum LoadMsg {
    Progress(Progress),
    Done(Box<Result<Review, LoadError>>),
}

/// A session loading off the UI thread.
pub struct LoadJob {
    pub dir: PathBuf,
    rx: Receiver<LoadMsg>,
    pub progress: Option<Progress>,
    started: Instant,
}

impl LoadJob {
    /// Starts loading `dir`.
    pub fn start(dir: PathBuf, options: LoadOptions) -> LoadJob {
        let (tx, rx) = bounded(16);
        let d = dir.clone();
        let spawned = std::thread::Builder::new()
            .name("review-load".into())
            .spawn({
                let tx = tx.clone();
                move || {
                    let r = crate::review::load_with(&d, &options, |p| {
                        let _ = tx.try_send(LoadMsg::Progress(p));
                    });
                    let _ = tx.send(LoadMsg::Done(Box::new(r)));
                }
            });
        if let Err(e) = spawned {
            let _ = tx.try_send(LoadMsg::Done(Box::new(Err(LoadError::Unreadable {
                dir: dir.clone(),
                why: format!("cannot start the loading thread: {e}"),
            }))));
        }
        LoadJob {
            dir,
            rx,
            progress: None,
            started: Instant::now(),
        }
    }

    /// Drains what arrived; the result once the load has finished.
    pub fn poll(&mut self) -> Option<Result<Review, LoadError>> {
        loop {
            match self.rx.try_recv() {
                Ok(LoadMsg::Progress(p)) => self.progress = Some(p),
                Ok(LoadMsg::Done(r)) => return Some(*r),
                Err(TryRecvError::Empty) => return None,
                Err(TryRecvError::Disconnected) => {
                    return Some(Err(LoadError::Unreadable {
                        dir: self.dir.clone(),
                        why: "the loading thread ended without a result".into(),
                    }));
                }
            }
        }
    }

    /// Time since the start.
    pub fn elapsed(&self) -> Duration {
        self.started.elapsed()
    }

    /// Share of the file read, 0 … 1.
    pub fn fraction(&self) -> f32 {
        self.progress
            .filter(|p| p.total > 0)
            .map_or(0.0, |p| (p.bytes as f64 / p.total as f64) as f32)
    }
}

/// A file being written off the UI thread: the message for the log, or the error.
pub struct WriteJob {
    rx: Receiver<Result<String, String>>,
}

impl WriteJob {
    /// Runs `work` on its own thread.
    pub fn start(work: impl FnOnce() -> Result<String, String> + Send + 'static) -> WriteJob {
        let (tx, rx) = bounded(1);
        let t = tx.clone();
        if let Err(e) = std::thread::Builder::new()
            .name("review-export".into())
            .spawn(move || {
                let _ = t.send(work());
            })
        {
            let _ = tx.try_send(Err(format!("cannot start the export thread: {e}")));
        }
        WriteJob { rx }
    }

    /// The result once done.
    pub fn poll(&self) -> Option<Result<String, String>> {
        match self.rx.try_recv() {
            Ok(r) => Some(r),
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => {
                Some(Err("the export thread ended without a result".into()))
            }
        }
    }
}
