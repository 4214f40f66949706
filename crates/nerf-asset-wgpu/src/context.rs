//! Adapter discovery and the device: instance creation, the adapter's own limits, device-lost
//! tracking and error scopes that turn wgpu errors into [`BackendError`]s instead of panics.
//!
//! Fault injection (for the reliability tests, available in every build): the environment
//! variable `NERF_ASSET_TEST_LOSE_DEVICE=after-N-ops` (read when the device is created) or
//! [`crate::Wgpu::lose_device_after_ops`] destroys the device with `wgpu::Device::destroy`
//! just before GPU operation N + 1, an operation being one [`Gpu::scoped`] piece of work
//! (shader compile, model upload, pipeline, buffer allocation, kernel submission; preparing a
//! model takes 2, so `after-2-ops` loses the device inside the first render). That is wgpu's
//! own device-loss path (later submissions fail, the device-lost callback fires), not a mock,
//! so the error handling it exercises is the one a driver reset or an unplugged GPU reaches.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use nerf_asset_core::BackendError;

/// What wgpu reports about one adapter (`nerf-asset adapters`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AdapterSummary {
    pub name: String,
    /// Graphics API: Vulkan, Metal, Dx12, Gl, ...
    pub backend: String,
    pub driver: String,
    pub driver_info: String,
    /// DiscreteGpu, IntegratedGpu, VirtualGpu, Cpu, Other.
    pub device_type: String,
}

impl AdapterSummary {
    pub fn from_info(info: &wgpu::AdapterInfo) -> AdapterSummary {
        AdapterSummary {
            name: info.name.clone(),
            backend: format!("{:?}", info.backend),
            driver: info.driver.clone(),
            driver_info: info.driver_info.clone(),
            device_type: format!("{:?}", info.device_type),
        }
    }

    /// One line: `name (backend, driver driver_info, device type)`.
    pub fn describe(&self) -> String {
        let driver = [self.driver.as_str(), self.driver_info.as_str()]
            .iter()
            .filter(|s| !s.is_empty())
            .copied()
            .collect::<Vec<_>>()
            .join(" ");
        format!(
            "{} ({}, {}, {})",
            self.name,
            self.backend,
            if driver.is_empty() {
                "unknown driver"
            } else {
                &driver
            },
            self.device_type
        )
    }
}

/// How to pick an adapter.
#[derive(Debug, Clone, Default)]
pub struct WgpuOptions {
    /// Substring (case-insensitive) the adapter name must contain; `NERF_ASSET_ADAPTER` when unset.
    pub adapter_name: Option<String>,
    /// Restrict to these graphics APIs (default: `WGPU_BACKEND` from the environment, else all).
    pub backends: Option<wgpu::Backends>,
}

impl WgpuOptions {
    /// The primary APIs (Vulkan, Metal, DX12) unless `WGPU_BACKEND` says otherwise: probing
    /// OpenGL through EGL prints driver noise on headless machines. What the facade opens.
    pub fn primary() -> WgpuOptions {
        WgpuOptions {
            adapter_name: None,
            backends: Some(wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY)),
        }
    }
}

fn instance(backends: Option<wgpu::Backends>) -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    if let Some(b) = backends {
        desc.backends = b;
    }
    wgpu::Instance::new(desc)
}

/// Every adapter wgpu can see, in enumeration order.
pub fn adapters() -> Vec<AdapterSummary> {
    let inst = instance(None);
    pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()))
        .iter()
        .map(|a| AdapterSummary::from_info(&a.get_info()))
        .collect()
}

/// The device and what the backend needs to know about it.
pub struct Gpu {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter: AdapterSummary,
    pub limits: wgpu::Limits,
    pub timestamps: bool,
    /// Set by the device-lost callback; checked before and after each submission.
    lost: Arc<Mutex<Option<String>>>,
    /// Errors nobody captured in a scope (kept instead of wgpu's default panic).
    uncaptured: Arc<Mutex<Vec<String>>>,
    /// Fault injection: operations left before the device is destroyed (`u64::MAX`: never).
    lose_after: AtomicU64,
}

/// The environment variable of the device-loss fault injection (see the module docs).
pub const LOSE_DEVICE_ENV: &str = "NERF_ASSET_TEST_LOSE_DEVICE";

/// Parses `after-N-ops` (N >= 0); anything else is an error naming the variable.
pub fn parse_lose_device(value: &str) -> Result<u64, BackendError> {
    value
        .strip_prefix("after-")
        .and_then(|r| r.strip_suffix("-ops"))
        .and_then(|n| n.parse::<u64>().ok())
        .ok_or_else(|| {
            BackendError::InvalidInput(format!(
                "{LOSE_DEVICE_ENV}={value:?}: expected after-N-ops, e.g. after-2-ops"
            ))
        })
}

impl std::fmt::Debug for Gpu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Gpu")
            .field("adapter", &self.adapter)
            .finish()
    }
}

impl Gpu {
    pub fn new(opts: &WgpuOptions) -> Result<Gpu, BackendError> {
        let inst = instance(opts.backends);
        let wanted = opts
            .adapter_name
            .clone()
            .or_else(|| std::env::var("NERF_ASSET_ADAPTER").ok())
            .filter(|s| !s.is_empty());
        let adapter = match &wanted {
            Some(name) => {
                let all = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()));
                let seen: Vec<String> = all.iter().map(|a| a.get_info().name).collect();
                all.into_iter()
                    .find(|a| a.get_info().name.to_lowercase().contains(&name.to_lowercase()))
                    .ok_or_else(|| {
                        BackendError::NoAdapter(format!(
                            "no adapter name contains {name:?}; adapters seen: {seen:?}"
                        ))
                    })?
            }
            None => pollster::block_on(inst.request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter: false,
                compatible_surface: None,
                apply_limit_buckets: false,
            }))
            .map_err(|e| {
                BackendError::NoAdapter(format!(
                    "{e} (on Linux without a GPU, install Mesa's lavapipe: apt-get install mesa-vulkan-drivers)"
                ))
            })?,
        };
        let info = adapter.get_info();
        let limits = adapter.limits();
        let timestamps = adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        let mut required_features = wgpu::Features::empty();
        if timestamps {
            required_features |= wgpu::Features::TIMESTAMP_QUERY;
        }
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("nerf-asset"),
            required_features,
            // The adapter's own limits: the default 128 MiB binding limit is exactly one 512^3
            // density grid, and larger tables need more.
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| {
            BackendError::NoAdapter(format!("{}: request_device failed: {e}", info.name))
        })?;
        Gpu::wrap(&info, limits, timestamps, device, queue)
    }

    /// A device someone else opened (a window's, so frames can stay on it): its own limits
    /// and features are what the backend may use.
    pub fn from_device(
        info: &wgpu::AdapterInfo,
        device: wgpu::Device,
        queue: wgpu::Queue,
    ) -> Result<Gpu, BackendError> {
        let limits = device.limits();
        let timestamps = device.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        Gpu::wrap(info, limits, timestamps, device, queue)
    }

    fn wrap(
        info: &wgpu::AdapterInfo,
        limits: wgpu::Limits,
        timestamps: bool,
        device: wgpu::Device,
        queue: wgpu::Queue,
    ) -> Result<Gpu, BackendError> {
        let lost = Arc::new(Mutex::new(None));
        let lost_cb = lost.clone();
        device.set_device_lost_callback(move |reason, msg| {
            if let Ok(mut l) = lost_cb.lock() {
                *l = Some(format!("{reason:?}: {msg}"));
            }
        });
        let lose_after = match std::env::var(LOSE_DEVICE_ENV) {
            Ok(v) if !v.is_empty() => parse_lose_device(&v)?,
            _ => u64::MAX,
        };
        let uncaptured = Arc::new(Mutex::new(Vec::new()));
        let unc = uncaptured.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut u) = unc.lock() {
                u.push(e.to_string());
            }
        }));
        Ok(Gpu {
            device,
            queue,
            adapter: AdapterSummary::from_info(info),
            limits,
            timestamps,
            lost,
            uncaptured,
            lose_after: AtomicU64::new(lose_after),
        })
    }

    /// Fault injection: destroy the device just before operation `n + 1` (see the module docs).
    pub fn lose_device_after_ops(&self, n: u64) {
        self.lose_after.store(n, Ordering::SeqCst);
    }

    /// Counts down the fault injection at the start of every [`Gpu::scoped`] operation and
    /// destroys the device when it reaches zero.
    fn inject_fault(&self, what: &str) {
        let left = self.lose_after.load(Ordering::SeqCst);
        if left == u64::MAX {
            return;
        }
        if left == 0 {
            if self.check_lost().is_ok() {
                self.device.destroy();
                // wgpu runs the device-lost callback later (on a poll, if at all on some
                // backends); record the loss now so the very next check reports it.
                if let Ok(mut l) = self.lost.lock() {
                    l.get_or_insert_with(|| {
                        format!("destroyed by the {LOSE_DEVICE_ENV} fault injection before {what}")
                    });
                }
            }
            return;
        }
        self.lose_after.store(left - 1, Ordering::SeqCst);
    }

    /// Fails with [`BackendError::DeviceLost`] once the device is gone.
    pub fn check_lost(&self) -> Result<(), BackendError> {
        match self.lost.lock().ok().and_then(|l| l.clone()) {
            Some(msg) => Err(BackendError::DeviceLost(format!(
                "{}: {msg}",
                self.adapter.name
            ))),
            None => Ok(()),
        }
    }

    /// Runs `f` inside out-of-memory and validation error scopes; an error becomes a
    /// [`BackendError`] naming `what`.
    pub fn scoped<T>(&self, what: &str, f: impl FnOnce() -> T) -> Result<T, BackendError> {
        self.inject_fault(what);
        self.check_lost()?;
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let val = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let out = f();
        let val_err = pollster::block_on(val.pop());
        let oom_err = pollster::block_on(oom.pop());
        if let Some(e) = oom_err {
            return Err(BackendError::OutOfMemory(format!("{what}: {e}")));
        }
        if let Some(e) = val_err {
            self.check_lost()?;
            return Err(BackendError::Other(format!("{what}: {e}")));
        }
        Ok(out)
    }

    /// Waits for all submitted work; device loss and uncaptured errors become errors.
    pub fn wait(&self, what: &str) -> Result<(), BackendError> {
        let r = self.device.poll(wgpu::PollType::wait_indefinitely());
        self.check_lost()?;
        if let Err(e) = r {
            return Err(BackendError::DeviceLost(format!("{what}: {e}")));
        }
        let errs: Vec<String> = self
            .uncaptured
            .lock()
            .map(|mut u| std::mem::take(&mut *u))
            .unwrap_or_default();
        if !errs.is_empty() {
            return Err(BackendError::Other(format!("{what}: {}", errs.join("; "))));
        }
        Ok(())
    }
}
