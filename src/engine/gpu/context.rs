//! Adapter discovery and choice. The instance honours wgpu's environment variables
//! (WGPU_BACKEND, WGPU_ADAPTER_NAME, ...).

/// Which adapters the engine may run on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AdapterPolicy {
    /// Any adapter, software ones (Mesa lavapipe) included: `--engine gpu`, CI.
    Any,
    /// Only real GPUs: `--engine auto` falls back to the CPU engine otherwise.
    HardwareOnly,
}

/// Storage buffers the widest kernel binds (integrate.wgsl binds 21).
pub const REQUIRED_STORAGE_BUFFERS: u32 = 21;

/// What the engine cannot run without: f64 for positions, immediates for the step number.
pub const REQUIRED_FEATURES: wgpu::Features =
    wgpu::Features::SHADER_F64.union(wgpu::Features::IMMEDIATES);

pub fn instance() -> wgpu::Instance {
    ensure_runtime_dir();
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

pub fn is_software(info: &wgpu::AdapterInfo) -> bool {
    info.device_type == wgpu::DeviceType::Cpu
}

/// One line per adapter for `rubblepile info`.
pub fn describe(info: &wgpu::AdapterInfo) -> String {
    format!(
        "{} ({:?}, {:?}, driver {} {})",
        info.name, info.backend, info.device_type, info.driver, info.driver_info
    )
}

/// All adapters wgpu can see.
/// Mesa prints "error: XDG_RUNTIME_DIR is invalid or not set" on every adapter query where that
/// variable does not name a private directory, as on servers and in batch jobs: a user reads
/// "error" where nothing is wrong. Point it at a private 0700 directory then (once per process,
/// before the first instance), so that only real errors say "error".
#[cfg(unix)]
fn ensure_runtime_dir() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        use std::os::unix::fs::PermissionsExt;
        let usable = std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| {
            std::fs::metadata(&d).is_ok_and(|m| m.is_dir() && m.permissions().mode() & 0o077 == 0)
        });
        if usable {
            return;
        }
        let user = std::env::var("USER").unwrap_or_default();
        let dir = std::env::temp_dir().join(format!("rubblepile-runtime-{user}"));
        if std::fs::create_dir_all(&dir).is_ok()
            && std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).is_ok()
        {
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    });
}

#[cfg(not(unix))]
fn ensure_runtime_dir() {}

pub fn adapters() -> Vec<wgpu::Adapter> {
    pollster::block_on(instance().enumerate_adapters(wgpu::Backends::all()))
}

/// Why no adapter serves the engine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum AdapterError {
    #[error("no GPU adapter found (on Debian, `apt-get install mesa-vulkan-drivers libvulkan1` gives a software one)")]
    None,
    #[error("no hardware GPU adapter with SHADER_F64 and IMMEDIATES found")]
    NoHardware,
    #[error("no adapter has both SHADER_F64 (the engine keeps positions in f64) and IMMEDIATES (each dispatch gets its step number as an immediate)")]
    NoFeatures,
}

/// The adapter the engine would use and why, or why there is none.
pub fn choose_adapter(policy: AdapterPolicy) -> Result<wgpu::Adapter, AdapterError> {
    let all = adapters();
    if all.is_empty() {
        return Err(AdapterError::None);
    }
    let f64_ok = |a: &wgpu::Adapter| a.features().contains(REQUIRED_FEATURES);
    let pick = all
        .iter()
        .filter(|a| f64_ok(a))
        .filter(|a| policy == AdapterPolicy::Any || !is_software(&a.get_info()))
        .min_by_key(|a| match a.get_info().device_type {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Other => 3,
            wgpu::DeviceType::Cpu => 4,
        });
    match pick {
        Some(a) => Ok(a.clone()),
        None if policy == AdapterPolicy::HardwareOnly => Err(AdapterError::NoHardware),
        None => Err(AdapterError::NoFeatures),
    }
}

/// `rubblepile info`: every adapter, its features that matter here, and what each engine choice picks.
pub fn info_report() -> String {
    use std::fmt::Write as _;
    let mut o = String::new();
    let all = adapters();
    let _ = writeln!(o, "adapters found: {}", all.len());
    for a in &all {
        let f = a.features();
        let l = a.limits();
        let _ = writeln!(
            o,
            "  {}\n    SHADER_F64 {}, IMMEDIATES {}, TIMESTAMP_QUERY {}, max storage buffers per stage {}, max workgroup invocations {}",
            describe(&a.get_info()),
            f.contains(wgpu::Features::SHADER_F64),
            f.contains(wgpu::Features::IMMEDIATES),
            f.contains(wgpu::Features::TIMESTAMP_QUERY),
            l.max_storage_buffers_per_shader_stage,
            l.max_compute_invocations_per_workgroup
        );
    }
    let _ = writeln!(
        o,
        "the GPU engine requests: features SHADER_F64 and IMMEDIATES ({} bytes); max_storage_buffers_per_shader_stage = {REQUIRED_STORAGE_BUFFERS}, the adapter's max_storage_buffer_binding_size and max_buffer_size; wgpu defaults otherwise",
        super::kernels::IMMEDIATE_BYTES
    );
    let _ = writeln!(o, "choice order: discrete, integrated, virtual, other, software (CPU) adapters; only those with SHADER_F64 and IMMEDIATES");
    for (label, policy) in [
        ("--engine gpu", AdapterPolicy::Any),
        ("--engine auto", AdapterPolicy::HardwareOnly),
    ] {
        let _ = match choose_adapter(policy) {
            Ok(a) => writeln!(o, "{label}: {}", describe(&a.get_info())),
            Err(why) => writeln!(
                o,
                "{label}: {why}{}",
                if policy == AdapterPolicy::HardwareOnly {
                    "; runs the CPU engine"
                } else {
                    ""
                }
            ),
        };
    }
    o
}
