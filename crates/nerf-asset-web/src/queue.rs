//! The render queue: renders (`/render`, uncached thumbnails) wait here, bounded, for the one
//! render worker (the CPU backend already uses every core), so they never hold the threads
//! that answer files, the index and the API. A full queue is refused at once (503); each job
//! carries a deadline and a [`CancelToken`] the waiting connection cancels when its client
//! goes away or the deadline passes.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, SyncSender};
use std::sync::{Condvar, Mutex};
use std::time::Instant;

use nerf_asset::{CancelToken, FrameRequest};

/// What to render.
#[derive(Debug)]
pub enum Work {
    Frame {
        path: PathBuf,
        shown: String,
        request: Box<FrameRequest>,
    },
    /// The index thumbnail, stored at `cache` when given.
    Thumbnail {
        path: PathBuf,
        shown: String,
        cache: Option<PathBuf>,
    },
}

/// Why a render gave no image.
#[derive(Debug)]
pub enum RenderError {
    /// The request does not fit the asset (camera out of range, bad option): 400.
    BadRequest(String),
    /// The asset cannot be opened or prepared: 422.
    BadAsset(String),
    /// Cancelled (client gone) or past its deadline: 503.
    Stopped,
    Internal(String),
}

pub type Outcome = Result<Vec<u8>, RenderError>;

/// A queued render.
#[derive(Debug)]
pub struct Job {
    pub work: Work,
    pub token: CancelToken,
    pub deadline: Instant,
    pub reply: SyncSender<Outcome>,
}

impl Job {
    /// A job and the receiver of its outcome.
    pub fn new(work: Work, deadline: Instant) -> (Job, Receiver<Outcome>) {
        let (reply, rx) = std::sync::mpsc::sync_channel(1);
        (
            Job {
                work,
                token: CancelToken::new(),
                deadline,
                reply,
            },
            rx,
        )
    }
}

#[derive(Debug, Default)]
struct State {
    jobs: VecDeque<Job>,
    closed: bool,
}

/// A bounded FIFO of jobs.
#[derive(Debug)]
pub struct Queue {
    state: Mutex<State>,
    ready: Condvar,
    capacity: usize,
}

impl Queue {
    pub fn new(capacity: usize) -> Queue {
        Queue {
            state: Mutex::default(),
            ready: Condvar::new(),
            capacity: capacity.max(1),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Queues `job`, or gives it back when the queue is full or closed.
    pub fn try_push(&self, job: Job) -> Result<(), Job> {
        let mut s = self.lock();
        // Jobs whose clients left no longer count against the bound.
        s.jobs.retain(|j| !j.token.is_cancelled());
        if s.closed || s.jobs.len() >= self.capacity {
            return Err(job);
        }
        s.jobs.push_back(job);
        self.ready.notify_one();
        Ok(())
    }

    /// The next job, waiting for one; `None` once closed.
    pub fn pop(&self) -> Option<Job> {
        let mut s = self.lock();
        loop {
            if s.closed {
                return None;
            }
            if let Some(j) = s.jobs.pop_front() {
                return Some(j);
            }
            s = self.ready.wait(s).unwrap_or_else(|p| p.into_inner());
        }
    }

    /// Ends [`Queue::pop`]; queued jobs are dropped (their connections see a closed channel).
    pub fn close(&self) {
        let mut s = self.lock();
        s.closed = true;
        for j in s.jobs.drain(..) {
            j.token.cancel();
        }
        self.ready.notify_all();
    }
}
