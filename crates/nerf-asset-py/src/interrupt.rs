//! Ctrl-C during long work. Python runs signal handlers only on its main thread, and only
//! when that thread asks (`check_signals`); the engine's progress callbacks run on worker
//! threads, where asking sees nothing. So the work runs on a scoped thread with the GIL
//! released while the calling thread waits for it, asking every [`POLL`] (and not at all
//! when the work finishes sooner): a handler that raises (SIGINT's `KeyboardInterrupt`)
//! cancels the work's token, the work stops within a tile, a chunk or a combination,
//! its result is dropped, so nothing is published, and the handler's exception is raised.

use std::sync::mpsc::{channel, RecvTimeoutError};
use std::time::Duration;

use nerf_asset::CancelToken;
use pyo3::prelude::*;

/// How often the waiting thread looks for a pending signal.
const POLL: Duration = Duration::from_millis(20);

/// Runs `work` with a token it must poll, interruptible by Python signals (see the module).
pub fn interruptible<T: Send>(
    py: Python<'_>,
    work: impl FnOnce(&CancelToken) -> T + Send,
) -> PyResult<T> {
    let token = CancelToken::new();
    let (result, interrupted) = py.detach(|| {
        std::thread::scope(|s| {
            let (done, finished) = channel();
            let token = &token;
            let worker = s.spawn(move || {
                let r = work(token);
                let _ = done.send(());
                r
            });
            let mut interrupted = None;
            while let Err(RecvTimeoutError::Timeout) = finished.recv_timeout(POLL) {
                if interrupted.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        token.cancel();
                        interrupted = Some(e);
                    }
                }
            }
            let r = worker
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
            (r, interrupted)
        })
    });
    match interrupted {
        Some(e) => Err(e),
        None => Ok(result),
    }
}
