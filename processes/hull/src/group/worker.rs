//! The cache's second thread: a persistent worker that computes some of an update's hulls
//! (see [`super::HullCache::set_parallel`]).

use std::sync::{mpsc, Arc};

use glam::DVec3;

use crate::error::HullError;
use crate::quickhull::{try_convex_hull, Hull};

/// Hull jobs for the worker: `(job index, points)`.
type Batch = Vec<(usize, Vec<DVec3>)>;
/// The worker's results: `(job index, hull)`.
type Reply = Vec<(usize, Result<Arc<Hull>, HullError>)>;

/// A persistent thread that computes hull jobs (instead of a thread spawned per update: on a
/// VM, spawning and first-touching a new thread's memory cost about as much as the hulls it
/// would take over). It parks between updates and ends when its cache is dropped.
struct HullWorker {
    jobs: mpsc::Sender<Batch>,
    results: mpsc::Receiver<Reply>,
}

impl HullWorker {
    fn try_spawn() -> Option<Self> {
        let (jobs, job_rx) = mpsc::channel::<Batch>();
        let (reply_tx, results) = mpsc::channel::<Reply>();
        std::thread::Builder::new()
            .name("tandem-hull-worker".into())
            .spawn(move || {
                while let Ok(batch) = job_rx.recv() {
                    let indices: Vec<usize> = batch.iter().map(|(i, _)| *i).collect();
                    let reply = std::panic::catch_unwind(|| {
                        batch
                            .iter()
                            .map(|(i, points)| (*i, try_convex_hull(points).map(Arc::new)))
                            .collect::<Reply>()
                    })
                    .unwrap_or_else(|_| {
                        indices
                            .iter()
                            .map(|&i| (i, Err(HullError::Internal("hull worker thread panicked"))))
                            .collect()
                    });
                    if reply_tx.send(reply).is_err() {
                        break;
                    }
                }
            })
            .ok()?;
        Some(Self { jobs, results })
    }
}

/// The worker of one cache: a clone of the cache starts its own when it needs one.
#[derive(Default)]
pub(super) struct WorkerSlot(Option<HullWorker>);

impl Clone for WorkerSlot {
    fn clone(&self) -> Self {
        Self(None)
    }
}

impl std::fmt::Debug for WorkerSlot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.is_some() {
            "WorkerSlot(started)"
        } else {
            "WorkerSlot(none)"
        })
    }
}


/// The exact hulls of the point sets of `jobs`, in order. With `parallel`, two or more jobs
/// and two or more cores they are split over this thread and the cache's worker thread (each
/// hull is a pure function of its points, so the split cannot change a result); the first
/// error in job order is returned.
pub(super) fn hulls_of(
    jobs: Vec<Vec<DVec3>>,
    parallel: bool,
    worker: &mut WorkerSlot,
) -> Result<Vec<Arc<Hull>>, HullError> {
    let one = |p: &Vec<DVec3>| try_convex_hull(p).map(Arc::new);
    // `available_parallelism` reads cgroup files on Linux: asked only when it matters.
    if !parallel
        || jobs.len() < 2
        || (worker.0.is_none()
            && std::thread::available_parallelism().map_or(1, |n| n.get()) < 2)
    {
        return jobs.iter().map(one).collect();
    }
    if worker.0.is_none() {
        worker.0 = HullWorker::try_spawn();
    }
    let Some(w) = &worker.0 else {
        return jobs.iter().map(one).collect();
    };
    // Balance by point count: largest first, each to the lighter side, ties to this thread
    // (the worker starts late: it has to be woken, and is often first queued on this core).
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(jobs[i].len()));
    let mut theirs = vec![false; jobs.len()];
    let (mut load_mine, mut load_theirs) = (0usize, 0usize);
    for i in order {
        if load_mine <= load_theirs {
            load_mine += jobs[i].len();
        } else {
            load_theirs += jobs[i].len();
            theirs[i] = true;
        }
    }
    let mut results: Vec<Option<Result<Arc<Hull>, HullError>>> =
        (0..jobs.len()).map(|_| None).collect();
    let mut batch: Batch = Vec::new();
    let mut mine: Vec<(usize, Vec<DVec3>)> = Vec::new();
    for (i, points) in jobs.into_iter().enumerate() {
        if theirs[i] {
            batch.push((i, points));
        } else {
            mine.push((i, points));
        }
    }
    let sent = w.jobs.send(batch);
    if let Err(mpsc::SendError(batch)) = sent {
        // The worker is gone (it ended after a panic): this thread does its jobs too, and the
        // next parallel update starts a new worker.
        worker.0 = None;
        mine.extend(batch);
    }
    for (i, points) in &mine {
        results[*i] = Some(one(points));
    }
    if let Some(w) = &worker.0 {
        // Wait without parking first (yielding, in case the worker shares this core): the
        // worker's jobs usually finish within the time a wake-up from a futex takes on a VM.
        let deadline = std::time::Instant::now() + std::time::Duration::from_millis(2);
        let reply = loop {
            match w.results.try_recv() {
                Ok(r) => break Ok(r),
                Err(mpsc::TryRecvError::Disconnected) => {
                    break Err(HullError::Internal("hull worker thread ended"))
                }
                Err(mpsc::TryRecvError::Empty) => {
                    if std::time::Instant::now() >= deadline {
                        break w
                            .results
                            .recv()
                            .map_err(|_| HullError::Internal("hull worker thread ended"));
                    }
                    std::thread::yield_now();
                }
            }
        };
        match reply {
            Ok(done) => {
                for (i, r) in done {
                    if let Some(slot) = results.get_mut(i) {
                        *slot = Some(r);
                    }
                }
            }
            Err(e) => {
                worker.0 = None;
                return Err(e);
            }
        }
    }
    results
        .into_iter()
        .map(|r| r.unwrap_or(Err(HullError::Internal("hull job not run"))))
        .collect()
}

