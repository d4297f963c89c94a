//! Finding wgpu adapters and choosing one: `auto` takes only hardware GPUs (discrete,
//! integrated, virtual) and otherwise falls back to the native CPU backend, which beats a
//! software rasteriser at this work; `gpu` takes the best adapter of any type.
//!
//! `WGPU_BACKEND` (e.g. `vulkan`, `gl`) limits the backends searched and
//! `WGPU_ADAPTER_NAME` (a case-insensitive substring) limits the adapters considered.

use serde::Serialize;
use wgpu::{Backend, DeviceType};

/// One adapter as reported by `quadmppi adapters`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct AdapterReport {
    /// Adapter name, e.g. `llvmpipe (LLVM 15.0.6, 256 bits)`.
    pub name: String,
    /// Graphics API: Vulkan, Metal, Dx12, Gl.
    pub backend: String,
    /// DiscreteGpu, IntegratedGpu, VirtualGpu, Cpu or Other.
    pub device_type: String,
    /// Driver name.
    pub driver: String,
    /// Driver version or details.
    pub driver_info: String,
    /// Largest storage-buffer binding (bytes).
    pub max_storage_buffer_binding_size: u64,
    /// Largest buffer (bytes).
    pub max_buffer_size: u64,
    /// Most workgroups per dispatch dimension.
    pub max_compute_workgroups_per_dimension: u32,
    /// Most invocations per workgroup.
    pub max_compute_invocations_per_workgroup: u32,
    /// Whether timestamp queries are supported.
    pub timestamp_query: bool,
}

impl AdapterReport {
    /// The report of a live adapter.
    pub fn of(adapter: &wgpu::Adapter) -> Self {
        let info = adapter.get_info();
        let limits = adapter.limits();
        Self {
            name: info.name,
            backend: format!("{:?}", info.backend),
            device_type: format!("{:?}", info.device_type),
            driver: info.driver,
            driver_info: info.driver_info,
            max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size,
            max_buffer_size: limits.max_buffer_size,
            max_compute_workgroups_per_dimension: limits.max_compute_workgroups_per_dimension,
            max_compute_invocations_per_workgroup: limits.max_compute_invocations_per_workgroup,
            timestamp_query: adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY),
        }
    }
}

/// True for the device types `auto` treats as real GPUs.
pub fn is_hardware(t: DeviceType) -> bool {
    matches!(
        t,
        DeviceType::DiscreteGpu | DeviceType::IntegratedGpu | DeviceType::VirtualGpu
    )
}

/// Preference among device types, higher is better.
fn type_rank(t: DeviceType) -> u32 {
    match t {
        DeviceType::DiscreteGpu => 4,
        DeviceType::IntegratedGpu => 3,
        DeviceType::VirtualGpu => 2,
        DeviceType::Cpu => 1,
        DeviceType::Other => 0,
    }
}

/// Preference among graphics APIs for compute, higher is better.
fn backend_rank(b: Backend) -> u32 {
    match b {
        Backend::Vulkan | Backend::Metal | Backend::Dx12 => 2,
        Backend::Gl => 1,
        _ => 0,
    }
}

/// The index of the best adapter in `infos` (by type, then API), `hardware_only` limiting
/// the choice to real GPUs; `None` when nothing qualifies.
pub fn best_adapter(infos: &[(DeviceType, Backend)], hardware_only: bool) -> Option<usize> {
    infos
        .iter()
        .enumerate()
        .filter(|(_, (t, _))| !hardware_only || is_hardware(*t))
        .max_by_key(|(i, (t, b))| (type_rank(*t), backend_rank(*b), usize::MAX - i))
        .map(|(i, _)| i)
}

/// The instance, honouring `WGPU_BACKEND` and the other wgpu environment variables.
pub fn instance() -> wgpu::Instance {
    quiet_headless_display_probe();
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

/// On a headless Linux machine the GL backend's display probe prints "XDG_RUNTIME_DIR is
/// invalid" to stderr on every start; a private runtime directory keeps stderr for our own
/// messages. Only when the variable is unset, and only once per process.
fn quiet_headless_display_probe() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if cfg!(target_os = "linux") && std::env::var_os("XDG_RUNTIME_DIR").is_none() {
            let dir = std::env::temp_dir().join("quadmppi-runtime");
            if std::fs::create_dir_all(&dir).is_ok() {
                #[cfg(unix)]
                {
                    use std::os::unix::fs::PermissionsExt;
                    let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
                }
                // Before any wgpu thread exists; edition 2021 keeps `set_var` safe.
                std::env::set_var("XDG_RUNTIME_DIR", &dir);
            }
        }
    });
}

/// Every adapter wgpu finds, filtered by `WGPU_ADAPTER_NAME` when it is set.
pub fn enumerate(instance: &wgpu::Instance) -> Vec<wgpu::Adapter> {
    pollster::block_on(enumerate_async(instance))
}

/// [`enumerate`] as a future: in a browser the adapter is a promise the page settles.
pub async fn enumerate_async(instance: &wgpu::Instance) -> Vec<wgpu::Adapter> {
    let backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::all());
    let mut adapters = instance.enumerate_adapters(backends).await;
    if let Ok(wanted) = std::env::var("WGPU_ADAPTER_NAME") {
        let wanted = wanted.to_lowercase();
        adapters.retain(|a| a.get_info().name.to_lowercase().contains(&wanted));
    }
    adapters
}

/// What `auto` or `gpu` picks among `adapters`, and why, in one sentence.
pub fn explain_choice(adapters: &[wgpu::Adapter], hardware_only: bool) -> (Option<usize>, String) {
    let infos: Vec<(DeviceType, Backend)> = adapters
        .iter()
        .map(|a| {
            let i = a.get_info();
            (i.device_type, i.backend)
        })
        .collect();
    match best_adapter(&infos, hardware_only) {
        Some(i) => {
            let info = adapters[i].get_info();
            (
                Some(i),
                format!("{} on {:?} ({:?}) is the best {}adapter found", info.name, info.backend, info.device_type, if hardware_only { "hardware " } else { "" }),
            )
        }
        None if adapters.is_empty() => (None, "wgpu found no adapter".to_string()),
        None => (
            None,
            format!(
                "only software adapters were found ({}); the native CPU backend is faster than running WGSL on them",
                adapters
                    .iter()
                    .map(|a| format!("{} on {:?}", a.get_info().name, a.get_info().backend))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_takes_only_hardware_and_gpu_takes_the_best_of_any() {
        let soft = [
            (DeviceType::Cpu, Backend::Gl),
            (DeviceType::Cpu, Backend::Vulkan),
        ];
        assert_eq!(best_adapter(&soft, true), None);
        assert_eq!(best_adapter(&soft, false), Some(1), "Vulkan over GL");
        let mixed = [
            (DeviceType::Cpu, Backend::Vulkan),
            (DeviceType::IntegratedGpu, Backend::Vulkan),
            (DeviceType::DiscreteGpu, Backend::Gl),
            (DeviceType::DiscreteGpu, Backend::Vulkan),
        ];
        assert_eq!(best_adapter(&mixed, true), Some(3));
        assert_eq!(best_adapter(&mixed, false), Some(3));
        let virt = [
            (DeviceType::VirtualGpu, Backend::Vulkan),
            (DeviceType::Cpu, Backend::Vulkan),
        ];
        assert_eq!(best_adapter(&virt, true), Some(0));
        assert_eq!(best_adapter(&[], false), None);
        // Ties keep the first adapter.
        let twins = [
            (DeviceType::DiscreteGpu, Backend::Vulkan),
            (DeviceType::DiscreteGpu, Backend::Vulkan),
        ];
        assert_eq!(best_adapter(&twins, true), Some(0));
    }
}
