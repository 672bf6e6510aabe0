//! The console's one kind of background work: a [`Job`] runs a closure on its own thread,
//! passes progress back on a bounded channel (a full channel drops a point, never slows the
//! worker), can be asked to cancel, and delivers one result. The worker asks the window for a
//! repaint whenever progress or the result arrives ([`Repaint`]), so no list of "busy" states
//! decides when the console redraws: the frame after the news polls it.
//!
//! Dropping a job raises its cancel flag (an abandoned run does not keep a core busy) and
//! forgets its result; the thread ends on its own.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender, TryRecvError};
use eframe::egui;

/// Progress messages buffered at most: a frame drains them all, and a slow frame only loses
/// intermediate points (the ones sent after it are kept).
const PROGRESS_CAPACITY: usize = 256;

/// Where a worker's repaint request goes: the window's context once the console has drawn a
/// frame (attached by the app each frame; before that the first frame polls anyway).
#[derive(Clone, Default)]
pub struct Repaint(Arc<Mutex<Option<egui::Context>>>);

impl std::fmt::Debug for Repaint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Repaint")
    }
}

impl Repaint {
    /// A handle that repaints `ctx`.
    pub fn of(ctx: &egui::Context) -> Self {
        Repaint(Arc::new(Mutex::new(Some(ctx.clone()))))
    }

    /// Points this handle (and every clone of it) at `ctx`.
    pub fn attach(&self, ctx: &egui::Context) {
        if let Ok(mut slot) = self.0.lock()
            && slot.as_ref() != Some(ctx)
        {
            *slot = Some(ctx.clone());
        }
    }

    /// Asks the attached window for a repaint (nothing before one is attached).
    pub fn request(&self) {
        if let Ok(slot) = self.0.lock()
            && let Some(ctx) = slot.as_ref()
        {
            ctx.request_repaint();
        }
    }
}

/// What the worker closure is given: a way to report progress and to see a cancel (cloned
/// into callbacks of the work, e.g. a tuner's progress hook).
pub struct Worker<P> {
    progress: Sender<P>,
    cancel: Arc<AtomicBool>,
    repaint: Repaint,
}

impl<P> Clone for Worker<P> {
    fn clone(&self) -> Self {
        Worker {
            progress: self.progress.clone(),
            cancel: self.cancel.clone(),
            repaint: self.repaint.clone(),
        }
    }
}

impl<P> Worker<P> {
    /// Reports `p` (dropped when the UI has not drained the last ones yet) and asks for a
    /// repaint.
    pub fn progress(&self, p: P) {
        if self.progress.try_send(p).is_ok() {
            self.repaint.request();
        }
    }

    /// True once the job was cancelled (or dropped): the worker should stop soon.
    pub fn is_cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }
}

/// A piece of background work with result `T` and progress `P`.
pub struct Job<T, P = ()> {
    name: &'static str,
    result: Receiver<T>,
    progress: Receiver<P>,
    cancel: Arc<AtomicBool>,
    started: Instant,
    /// Set when the thread could not be started or ended without a result.
    failed: Option<String>,
    /// Also run on cancel (and drop): for work that watches a flag of its own kind.
    on_cancel: Option<Box<dyn Fn() + Send + Sync>>,
}

impl<T, P> std::fmt::Debug for Job<T, P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Job")
            .field("name", &self.name)
            .field("elapsed", &self.started.elapsed())
            .finish()
    }
}

impl<T: Send + 'static, P: Send + 'static> Job<T, P> {
    /// Runs `work` on a thread named `name`; `repaint` is asked for a frame when it reports
    /// progress and when it returns.
    pub fn spawn(
        name: &'static str,
        repaint: &Repaint,
        work: impl FnOnce(&Worker<P>) -> T + Send + 'static,
    ) -> Self {
        let (ptx, prx) = crossbeam_channel::bounded(PROGRESS_CAPACITY);
        let (rtx, rrx) = crossbeam_channel::bounded(1);
        let cancel = Arc::new(AtomicBool::new(false));
        let worker = Worker {
            progress: ptx,
            cancel: cancel.clone(),
            repaint: repaint.clone(),
        };
        let spawned = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || {
                let r = work(&worker);
                let _ = rtx.send(r);
                worker.repaint.request();
            });
        Job {
            name,
            result: rrx,
            progress: prx,
            cancel,
            started: Instant::now(),
            failed: spawned
                .err()
                .map(|e| format!("cannot start the {name} thread: {e}")),
            on_cancel: None,
        }
    }
}

impl<T, P> Job<T, P> {
    /// The result once there is one; `Err` names the thread when it could not start or ended
    /// without a result. Returns `Some` once: the job is done after it.
    pub fn poll(&mut self) -> Option<Result<T, String>> {
        if let Some(e) = self.failed.take() {
            return Some(Err(e));
        }
        match self.result.try_recv() {
            Ok(r) => Some(Ok(r)),
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => Some(Err(format!(
                "the {} thread ended without a result",
                self.name
            ))),
        }
    }

    /// The progress reported since the last call, oldest first.
    pub fn drain_progress(&self) -> Vec<P> {
        self.progress.try_iter().collect()
    }

    /// Also runs `hook` when the job is cancelled or dropped (e.g. raising the tuner's own
    /// cancel flag, which it checks between evaluations).
    pub fn on_cancel(mut self, hook: impl Fn() + Send + Sync + 'static) -> Self {
        self.on_cancel = Some(Box::new(hook));
        self
    }

    /// Asks the worker to stop (it sees [`Worker::is_cancelled`]); its result still arrives.
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
        if let Some(hook) = &self.on_cancel {
            hook();
        }
    }

    /// True once cancel was asked.
    pub fn is_cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    /// How long it has run.
    pub fn elapsed(&self) -> Duration {
        self.started.elapsed()
    }
}

impl<T, P> Drop for Job<T, P> {
    fn drop(&mut self) {
        self.cancel();
    }
}

/// A value computed in the background from a key: the last value is kept (and shown) while a
/// newer key's computation runs; when the key changes again meanwhile, the newest key is
/// computed next (intermediate ones are skipped, so typing never queues work).
pub struct Latest<K, V> {
    /// The key of `value`, and the value.
    done: Option<(K, V)>,
    running: Option<(K, Job<V>)>,
}

impl<K, V> Default for Latest<K, V> {
    fn default() -> Self {
        Latest {
            done: None,
            running: None,
        }
    }
}

impl<K, V> std::fmt::Debug for Latest<K, V> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Latest")
            .field("done", &self.done.is_some())
            .field("running", &self.running.is_some())
            .finish()
    }
}

impl<K: PartialEq + Clone, V: Send + 'static> Latest<K, V> {
    /// Takes in a finished computation, and starts `compute` for `key` unless its value is
    /// current or being computed (or another key's is: then after it). `on_error` turns a
    /// thread that ended without a value into one.
    pub fn update(
        &mut self,
        key: &K,
        repaint: &Repaint,
        on_error: impl FnOnce(String) -> V,
        compute: impl FnOnce() -> V + Send + 'static,
    ) {
        if let Some((k, job)) = &mut self.running
            && let Some(r) = job.poll()
        {
            let v = r.unwrap_or_else(on_error);
            self.done = Some((k.clone(), v));
            self.running = None;
        }
        let current = self.done.as_ref().is_some_and(|(k, _)| k == key);
        if current || self.running.is_some() {
            return;
        }
        self.running = Some((
            key.clone(),
            Job::spawn("figures", repaint, move |_: &Worker<()>| compute()),
        ));
    }

    /// The last value computed (of whatever key), if any.
    pub fn value(&self) -> Option<&V> {
        self.done.as_ref().map(|(_, v)| v)
    }

    /// True when the last value is not of `key` (a newer one is being computed).
    pub fn is_stale(&self, key: &K) -> bool {
        self.done.as_ref().is_none_or(|(k, _)| k != key)
    }

    /// True while a computation runs.
    pub fn is_computing(&self) -> bool {
        self.running.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wait<T, P>(job: &mut Job<T, P>) -> Result<T, String> {
        let t0 = Instant::now();
        loop {
            if let Some(r) = job.poll() {
                return r;
            }
            assert!(t0.elapsed() < Duration::from_secs(10), "no result in 10 s");
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    #[test]
    fn a_result_and_its_progress_arrive_and_repaint() {
        let ctx = egui::Context::default();
        let repaint = Repaint::of(&ctx);
        let mut job = Job::spawn("test", &repaint, |w: &Worker<u32>| {
            for k in 0..3 {
                w.progress(k);
            }
            7
        });
        assert_eq!(wait(&mut job), Ok(7));
        assert_eq!(job.drain_progress(), vec![0, 1, 2]);
        assert!(ctx.has_requested_repaint(), "the worker asked for a frame");
    }

    #[test]
    fn cancel_reaches_the_worker() {
        let (go_tx, go_rx) = crossbeam_channel::bounded::<()>(1);
        let mut job = Job::spawn("test", &Repaint::default(), move |w: &Worker<()>| {
            let _ = go_rx.recv();
            w.is_cancelled()
        });
        assert!(job.poll().is_none());
        job.cancel();
        assert!(job.is_cancelled());
        go_tx.send(()).unwrap();
        assert_eq!(wait(&mut job), Ok(true));
    }

    #[test]
    fn a_panicking_worker_is_an_error_naming_the_thread() {
        let mut job: Job<u32> = Job::spawn("doomed", &Repaint::default(), |_| {
            panic!("on purpose, in a test")
        });
        let e = wait(&mut job).unwrap_err();
        assert!(e.contains("doomed thread ended without a result"), "{e}");
    }

    #[test]
    fn latest_keeps_the_last_value_and_computes_the_newest_key() {
        let repaint = Repaint::default();
        let mut l: Latest<u32, u32> = Latest::default();
        let (go_tx, go_rx) = crossbeam_channel::unbounded::<()>();
        let gate = move || {
            let _ = go_rx.recv();
        };
        let g = gate.clone();
        l.update(
            &1,
            &repaint,
            |_| 0,
            move || {
                g();
                10
            },
        );
        assert!(l.value().is_none() && l.is_computing());
        // Key 2 asked while 1 runs: nothing new starts yet.
        let g = gate.clone();
        l.update(
            &2,
            &repaint,
            |_| 0,
            move || {
                g();
                20
            },
        );
        go_tx.send(()).unwrap();
        let t0 = Instant::now();
        while l.value().is_none() {
            assert!(t0.elapsed() < Duration::from_secs(10));
            std::thread::sleep(Duration::from_millis(1));
            let g = gate.clone();
            l.update(
                &2,
                &repaint,
                |_| 0,
                move || {
                    g();
                    20
                },
            );
        }
        // 1's value is shown (stale for 2) while 2 computes.
        assert_eq!(l.value(), Some(&10));
        assert!(l.is_stale(&2) && l.is_computing());
        go_tx.send(()).unwrap();
        while l.is_stale(&2) {
            assert!(t0.elapsed() < Duration::from_secs(10));
            std::thread::sleep(Duration::from_millis(1));
            l.update(&2, &repaint, |_| 0, || 0);
        }
        assert_eq!(l.value(), Some(&20));
        assert!(!l.is_computing());
    }
}
