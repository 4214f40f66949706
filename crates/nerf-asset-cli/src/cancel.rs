//! Ctrl-C: the first SIGINT sets a flag that long work polls (per band of tiles in the CPU
//! renderer, between frames and launches otherwise); the command then stops, its temporary
//! files are removed as the errors unwind (see `output`; on the second SIGINT,
//! `nerf_asset_format::publish::remove_pending`), and `main` exits 130 with one line.
//! A second SIGINT exits at once.

use std::sync::atomic::{AtomicBool, Ordering};

/// Exit code of an interrupted command (128 + SIGINT, as shells report it).
pub const EXIT_INTERRUPTED: u8 = 130;

static CANCEL: AtomicBool = AtomicBool::new(false);

/// The error a cancelled command returns; `main` turns it into exit code 130.
#[derive(Debug)]
pub struct Interrupted;

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("interrupted")
    }
}

impl std::error::Error for Interrupted {}

/// Installs the SIGINT handler (once, before any command runs).
pub fn install() {
    // Failing to install (another handler already set) only loses the clean exit.
    let _ = ctrlc::set_handler(|| {
        if CANCEL.swap(true, Ordering::SeqCst) {
            nerf_asset_format::publish::remove_pending();
            std::process::exit(EXIT_INTERRUPTED as i32);
        }
    });
}

/// The flag the backends poll.
pub fn flag() -> &'static AtomicBool {
    &CANCEL
}

/// Whether Ctrl-C was pressed.
pub fn requested() -> bool {
    CANCEL.load(Ordering::Relaxed)
}

/// Fails with [`Interrupted`] once Ctrl-C was pressed: call it between units of work.
pub fn check() -> anyhow::Result<()> {
    if requested() {
        return Err(Interrupted.into());
    }
    Ok(())
}

/// Whether `e` is (or was caused by) a cancellation.
pub fn is_interrupted(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.is::<Interrupted>()
            || matches!(
                c.downcast_ref::<nerf_asset_core::BackendError>(),
                Some(nerf_asset_core::BackendError::Cancelled)
            )
            || matches!(
                c.downcast_ref::<nerf_asset_tools::ToolsError>(),
                Some(
                    nerf_asset_tools::ToolsError::Cancelled
                        | nerf_asset_tools::ToolsError::Backend(
                            nerf_asset_core::BackendError::Cancelled
                        )
                )
            )
    })
}
