//! Ctrl-C: the first SIGINT cancels the process's [`CancelToken`], which the engine polls
//! (per tile in the CPU renderer, at every wavefront sync on wgpu, between chunks of
//! a bake); the command then stops, its temporary files are removed as the errors unwind
//! (see `output`), and `main` exits 130 with one line. A second SIGINT exits at once.

use std::sync::LazyLock;

use nerf_asset::CancelToken;

/// Exit code of an interrupted command (128 + SIGINT, as shells report it).
pub const EXIT_INTERRUPTED: u8 = 130;

static CANCEL: LazyLock<CancelToken> = LazyLock::new(CancelToken::new);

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
        if CANCEL.is_cancelled() {
            crate::output::remove_live_temps();
            std::process::exit(EXIT_INTERRUPTED as i32);
        }
        CANCEL.cancel();
    });
}

/// The token the engine polls.
pub fn token() -> &'static CancelToken {
    &CANCEL
}

/// Whether Ctrl-C was pressed.
pub fn requested() -> bool {
    CANCEL.is_cancelled()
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
    use nerf_asset::BackendError;
    e.chain().any(|c| {
        c.is::<Interrupted>()
            || matches!(
                c.downcast_ref::<BackendError>(),
                Some(BackendError::Cancelled)
            )
            || c.downcast_ref::<nerf_asset::Error>()
                .is_some_and(nerf_asset::Error::is_cancelled)
            || c.downcast_ref::<nerf_asset_tools::ToolsError>()
                .is_some_and(nerf_asset_tools::ToolsError::is_cancelled)
            || matches!(
                c.downcast_ref::<nerf_asset_tools::mesh::MeshError>(),
                Some(nerf_asset_tools::mesh::MeshError::Backend(
                    BackendError::Cancelled
                ))
            )
    })
}
