//! Finding an adapter and opening a device. Without a usable adapter this is a clear error,
//! never a panic, so that callers (tests, `fewha bench --executor gpu`, `cargo xtask equiv`)
//! can say SKIP with the reason.

use crate::GpuError;

/// An open device and its queue.
pub struct Gpu {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// What the adapter is (name, backend, driver).
    pub info: wgpu::AdapterInfo,
}

impl Gpu {
    /// The first high-performance adapter of the enabled backends (Vulkan), with the
    /// adapter's own limits (large storage buffers for the MAORY sizes).
    pub fn new() -> Result<Gpu, GpuError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle());
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            ..Default::default()
        }))
        .map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("fewha"),
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| GpuError::Device(format!("{} ({:?}): {e}", info.name, info.backend)))?;
        Ok(Gpu { device, queue, info })
    }

    /// Whether the adapter is lavapipe (Mesa's software Vulkan), where the results must equal
    /// the core's bit for bit.
    pub fn is_lavapipe(&self) -> bool {
        self.info.name.to_ascii_lowercase().contains("llvmpipe")
            || self.info.driver.to_ascii_lowercase().contains("llvmpipe")
    }
}
