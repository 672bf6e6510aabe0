//! Background work of the review workspace: loading a whole session (`review::load_with`) and
//! writing an export, each a [`Job`]. Progress arrives on the job's bounded channel (a point
//! may be dropped when it is full; the result never is) and every arrival asks for a repaint,
//! so the window stays responsive however long the session.

use std::path::PathBuf;
use std::time::Duration;

use super::job::{Job, Repaint};
use crate::review::{LoadError, LoadOptions, Progress, Review};

/// A session loading off the UI thread.
pub struct LoadJob {
    pub dir: PathBuf,
    job: Job<Result<Review, LoadError>, Progress>,
    pub progress: Option<Progress>,
}

impl LoadJob {
    /// Starts loading `dir`.
    pub fn start(dir: PathBuf, options: LoadOptions, repaint: &Repaint) -> LoadJob {
        let d = dir.clone();
        let job = Job::spawn("review-load", repaint, move |w| {
            crate::review::load_with(&d, &options, |p| w.progress(p))
        });
        LoadJob {
            dir,
            job,
            progress: None,
        }
    }

    /// Drains what arrived; the result once the load has finished.
    pub fn poll(&mut self) -> Option<Result<Review, LoadError>> {
        if let Some(p) = self.job.drain_progress().pop() {
            self.progress = Some(p);
        }
        let dir = self.dir.clone();
        self.job
            .poll()
            .map(|r| r.unwrap_or_else(|why| Err(LoadError::Unreadable { dir, why })))
    }

    /// Time since the start.
    pub fn elapsed(&self) -> Duration {
        self.job.elapsed()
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
    job: Job<Result<String, String>>,
}

impl WriteJob {
    /// Runs `work` in the background.
    pub fn start(
        work: impl FnOnce() -> Result<String, String> + Send + 'static,
        repaint: &Repaint,
    ) -> WriteJob {
        WriteJob {
            job: Job::spawn("review-export", repaint, move |_| work()),
        }
    }

    /// The result once done.
    pub fn poll(&mut self) -> Option<Result<String, String>> {
        self.job.poll().map(|r| r.and_then(|r| r))
    }
}
