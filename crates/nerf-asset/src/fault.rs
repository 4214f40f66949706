//! Which errors are the device's: what the `auto` fallback answers by moving to the CPU.

use nerf_asset_core::BackendError;

/// An error that may carry a device fault (device lost, out of device memory, a device
/// limit, no adapter). Implemented by every error type the engine's callers run work with,
/// so [`crate::Engine::run`] can fall back without flattening errors to strings.
pub trait DeviceFault {
    /// The device fault this error is (or wraps), if any.
    fn device_fault(&self) -> Option<&BackendError>;
}

impl DeviceFault for BackendError {
    fn device_fault(&self) -> Option<&BackendError> {
        self.is_device_fault().then_some(self)
    }
}

impl DeviceFault for crate::Error {
    fn device_fault(&self) -> Option<&BackendError> {
        match self {
            crate::Error::Backend(b) => b.device_fault(),
            _ => None,
        }
    }
}
