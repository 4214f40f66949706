//! Cancellation and progress for long operations (renders, bakes, batched queries).
//!
//! Both backends take a [`Control`]: the CPU renderer polls it once per tile and
//! reports the pixels of each finished tile; the wgpu renderer polls it at every host sync of
//! its wavefront (a bounded batch of march dispatches) and reports each finished launch. A cancelled
//! operation drops its partial result and fails with [`BackendError::Cancelled`].

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::error::BackendError;

/// A cancellation flag shared between the caller (a Ctrl-C handler, a UI thread) and the
/// work it stops. Cheap to clone: clones share the flag.
#[derive(Clone, Debug, Default)]
pub struct CancelToken(Arc<AtomicBool>);

impl CancelToken {
    pub fn new() -> CancelToken {
        CancelToken::default()
    }

    /// Asks every operation holding this token (or a clone) to stop.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// Fails with [`BackendError::Cancelled`] once cancelled: call it between units of work.
    pub fn check(&self) -> Result<(), BackendError> {
        if self.is_cancelled() {
            return Err(BackendError::Cancelled);
        }
        Ok(())
    }
}

/// A progress callback: `(done, total)` in the operation's units (renders: pixels, on every
/// backend; bakes: grid nodes). Called from worker threads, so it must be `Sync`.
pub type ProgressFn<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// What a long operation is given by its caller: an optional cancellation token and an
/// optional progress callback. `Control::default()` is neither.
#[derive(Clone, Copy, Default)]
pub struct Control<'a> {
    cancel: Option<&'a CancelToken>,
    progress: Option<ProgressFn<'a>>,
}

impl std::fmt::Debug for Control<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Control")
            .field("cancel", &self.cancel)
            .field("progress", &self.progress.is_some())
            .finish()
    }
}

impl<'a> Control<'a> {
    /// No cancellation, no progress.
    pub const NONE: Control<'static> = Control {
        cancel: None,
        progress: None,
    };

    pub fn new() -> Control<'a> {
        Control::default()
    }

    /// Stops the operation once `token` is cancelled.
    pub fn cancel(mut self, token: &'a CancelToken) -> Control<'a> {
        self.cancel = Some(token);
        self
    }

    /// Reports `(done, total)` to `progress`.
    pub fn progress(mut self, progress: ProgressFn<'a>) -> Control<'a> {
        self.progress = Some(progress);
        self
    }

    /// The token, for work that hands it on.
    pub fn token(&self) -> Option<&'a CancelToken> {
        self.cancel
    }

    pub fn is_cancelled(&self) -> bool {
        self.cancel.is_some_and(CancelToken::is_cancelled)
    }

    /// Fails with [`BackendError::Cancelled`] once cancelled.
    pub fn check(&self) -> Result<(), BackendError> {
        match self.cancel {
            Some(t) => t.check(),
            None => Ok(()),
        }
    }

    /// Reports progress (a no-op without a callback).
    pub fn report(&self, done: usize, total: usize) {
        if let Some(p) = self.progress {
            p(done, total);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicUsize;

    #[test]
    fn clones_share_the_flag_and_check_fails_once_cancelled() {
        let token = CancelToken::new();
        let control = Control::new().cancel(&token);
        assert!(control.check().is_ok());
        token.clone().cancel();
        assert!(matches!(control.check(), Err(BackendError::Cancelled)));
        assert!(Control::NONE.check().is_ok());
    }

    #[test]
    fn report_reaches_the_callback() {
        let seen = AtomicUsize::new(0);
        let cb = |done: usize, _total: usize| {
            seen.fetch_add(done, Ordering::Relaxed);
        };
        let control = Control::new().progress(&cb);
        control.report(2, 4);
        control.report(4, 4);
        Control::NONE.report(9, 9);
        assert_eq!(seen.load(Ordering::Relaxed), 6);
    }
}
