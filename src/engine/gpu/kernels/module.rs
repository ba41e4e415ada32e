//! One compiled shader module: its storage bindings read from the WGSL itself (the shader's
//! declarations are the one binding table: name, access, index), its bind group layout, and the
//! pipelines of its entry points.

use super::super::buffers::Buffers;
use super::super::shaders;

use super::{Kernel, IMMEDIATE_BYTES};

/// One `@group(0) @binding(N) var<storage, ACCESS> NAME: ...;` declaration.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StorageBinding {
    pub name: String,
    pub read_only: bool,
}

/// The storage bindings of a composed shader, in binding order. Every binding of this project's
/// shaders is a group-0 storage buffer declared on one line; anything else is a programming
/// error the first GPU test reports.
pub fn storage_bindings(wgsl: &str) -> Vec<StorageBinding> {
    let mut out = Vec::new();
    for line in wgsl.lines() {
        let Some(rest) = line.trim_start().strip_prefix("@group(0) @binding(") else {
            continue;
        };
        let (index, rest) = rest.split_once(')').expect("@binding(N)");
        let index: usize = index.parse().expect("a binding index");
        assert_eq!(index, out.len(), "bindings are declared in order: {line}");
        let rest = rest
            .trim_start()
            .strip_prefix("var<storage, ")
            .expect("storage bindings only");
        let (access, rest) = rest.split_once('>').expect("var<storage, ACCESS>");
        let name = rest.split(':').next().expect("NAME:").trim().to_string();
        out.push(StorageBinding {
            name,
            read_only: match access.trim() {
                "read" => true,
                "read_write" => false,
                other => panic!("unknown storage access {other}: {line}"),
            },
        });
    }
    out
}

pub struct Module<'a> {
    device: &'a wgpu::Device,
    module: wgpu::ShaderModule,
    layout: wgpu::BindGroupLayout,
    pipeline_layout: wgpu::PipelineLayout,
    bindings: Vec<StorageBinding>,
    name: &'static str,
    takes_step: bool,
}

impl<'a> Module<'a> {
    /// `takes_step`: the module declares the step immediate.
    pub fn new(
        device: &'a wgpu::Device,
        name: &'static str,
        src: &[&str],
        p: shaders::Prelude,
        takes_step: bool,
    ) -> Module<'a> {
        let text = shaders::compose(src, p);
        let bindings = storage_bindings(&text);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(name),
            source: wgpu::ShaderSource::Wgsl(text.into()),
        });
        let entries: Vec<wgpu::BindGroupLayoutEntry> = bindings
            .iter()
            .enumerate()
            .map(|(b, binding)| wgpu::BindGroupLayoutEntry {
                binding: b as u32,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Storage {
                        read_only: binding.read_only,
                    },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            })
            .collect();
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(name),
            entries: &entries,
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(name),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: if takes_step { IMMEDIATE_BYTES } else { 0 },
        });
        Module {
            device,
            module,
            layout,
            pipeline_layout,
            bindings,
            name,
            takes_step,
        }
    }

    /// The bind group of this module's bindings, each the buffer of its name
    /// (`Buffers::bound`); `parity` picks the ping-pong slot buffers.
    pub fn group(&self, b: &Buffers, parity: usize) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = self
            .bindings
            .iter()
            .enumerate()
            .map(|(i, binding)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b
                    .bound(&binding.name, parity)
                    .unwrap_or_else(|| {
                        panic!(
                            "{}.wgsl binds `{}`, which names no buffer in Buffers::bound",
                            self.name, binding.name
                        )
                    })
                    .as_entire_binding(),
            })
            .collect();
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(self.name),
            layout: &self.layout,
            entries: &entries,
        })
    }

    /// The pipeline of `entry` with its override constants, its bind groups (one per parity
    /// in `parities`) and its workgroup count.
    pub fn kernel(
        &self,
        b: &Buffers,
        entry: &str,
        constants: &[(&str, f64)],
        parities: usize,
        workgroups: u32,
    ) -> Kernel {
        // Named module::entry: several modules' entry points are called `main`.
        let label = format!("{}::{entry}", self.name);
        let pipeline = self
            .device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(&label),
                layout: Some(&self.pipeline_layout),
                module: &self.module,
                entry_point: Some(entry),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants,
                    zero_initialize_workgroup_memory: true,
                },
                cache: None,
            });
        Kernel {
            pipeline,
            groups: (0..parities).map(|parity| self.group(b, parity)).collect(),
            workgroups,
            takes_step: self.takes_step,
            arg: None,
            indirect: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The line reader sees what naga sees: every global in group 0, its index, name and access.
    #[test]
    fn bindings_read_from_the_wgsl_match_naga() {
        for (name, src) in shaders::KERNELS {
            let text = shaders::compose(
                src,
                shaders::Prelude {
                    precision: super::super::super::Precision::F64,
                    grid_dim: 16,
                    grid_levels: 1,
                    max_slots: 24,
                },
            );
            let module = naga::front::wgsl::parse_str(&text).expect("parses");
            let mut from_naga: Vec<(u32, StorageBinding)> = module
                .global_variables
                .iter()
                .filter_map(|(_, g)| {
                    let rb = g.binding.as_ref()?;
                    assert_eq!(rb.group, 0, "{name}");
                    let naga::AddressSpace::Storage { access } = g.space else {
                        panic!("{name}: a non-storage binding");
                    };
                    let binding = StorageBinding {
                        name: g.name.clone().expect("named"),
                        read_only: !access.contains(naga::StorageAccess::STORE),
                    };
                    Some((rb.binding, binding))
                })
                .collect();
            from_naga.sort_by_key(|(i, _)| *i);
            let from_naga: Vec<StorageBinding> = from_naga.into_iter().map(|(_, b)| b).collect();
            assert!(!from_naga.is_empty(), "{name}");
            assert_eq!(storage_bindings(&text), from_naga, "{name}");
        }
    }
}
