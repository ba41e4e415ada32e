//! One struct per kernel entry point: its pipeline, its bind group (built once) and its
//! workgroup arithmetic. All bindings are storage buffers, listed in shader binding order.

use super::buffers::Buffers;
use super::shaders;
use super::Precision;
use crate::engine::Ensemble;

pub const WG: u32 = 64;

pub struct Kernel {
    pub pipeline: wgpu::ComputePipeline,
    /// One bind group, or two for kernels that read and write the ping-pong slots.
    pub groups: Vec<wgpu::BindGroup>,
    /// Workgroups per dispatch.
    pub workgroups: u32,
    /// Whether the kernel's module reads the step it completes as an immediate.
    pub takes_step: bool,
}

/// Bytes of immediate data the step-reading modules declare (`var<immediate> now: Now`, 4
/// bytes; scene_loop.wgsl's `chunk: Chunk`, 8).
pub const IMMEDIATE_BYTES: u32 = 8;

/// Threads per workgroup of the scene-loop design, and so the most particles a scene may have.
pub const SCENE_LOOP_WG: u32 = 1024;

impl Kernel {
    /// Record one dispatch; `parity` picks the bind group for ping-pong kernels and `step` is the
    /// step the dispatch completes (for fault reports).
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, parity: usize, step: u64) {
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.groups[parity % self.groups.len()], &[]);
        if self.takes_step {
            pass.set_immediates(0, &(step as u32).to_le_bytes());
        }
        pass.dispatch_workgroups(self.workgroups, 1, 1);
    }

    /// Record the scene-loop kernel's one dispatch for steps `first .. first + steps` (1-based:
    /// `first` is the first step it completes).
    pub fn dispatch_chunk(&self, pass: &mut wgpu::ComputePass<'_>, first: u64, steps: u64) {
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.groups[0], &[]);
        let words = [first as u32, steps as u32];
        pass.set_immediates(0, bytemuck::cast_slice(&words));
        pass.dispatch_workgroups(self.workgroups, 1, 1);
    }
}

pub struct Kernels {
    pub kick_drift: Kernel,
    pub initial_accelerations: Kernel,
    pub kick: Kernel,
    /// kick of one step fused with the kick-drift of the next; `_impulses`: with the closing and
    /// opening gravity half-impulses between them (at the end of a gravity block).
    pub kick_kick_drift: Kernel,
    pub kick_kick_drift_impulses: Kernel,
    /// r-RESPA gravity half-impulse (only dispatched when the ensemble uses impulses).
    pub gravity_impulse: Kernel,
    pub cell_ids: Kernel,
    pub prefix_sum: Kernel,
    pub scatter: Kernel,
    /// With Verlet lists: a scene's whole binning in one workgroup, at rebuild steps only.
    pub build_grid: Kernel,
    /// Gravity: one thread per body, or with gravity.split > 1 the chunk sums, which
    /// `gravity_combine` then adds up.
    pub gravity: Kernel,
    pub gravity_combine: Option<Kernel>,
    /// With a gravity tolerance: each evaluated scene's displacement limit (one thread a scene).
    pub gravity_budget: Option<Kernel>,
    /// After a shake: each scene's displacement limit back to its rigorous floor.
    pub gravity_budget_reset: Option<Kernel>,
    pub contacts: Kernel,
    /// Per-scene diagnostics; bind group `s % 2` reads the slots current after step s.
    pub reduce: Kernel,
    /// One workgroup per scene looping whole steps (the scene-loop design), where built.
    pub scene_loop: Option<Kernel>,
}

struct Module<'a> {
    device: &'a wgpu::Device,
    module: wgpu::ShaderModule,
    layout: wgpu::BindGroupLayout,
    pipeline_layout: wgpu::PipelineLayout,
    name: &'static str,
    takes_step: bool,
}

impl<'a> Module<'a> {
    /// `read_only[b]` says whether binding b is read-only storage; `takes_step`: the module
    /// declares the step immediate.
    fn new(
        device: &'a wgpu::Device,
        name: &'static str,
        src: &[&str],
        p: Precision,
        read_only: &[bool],
        takes_step: bool,
    ) -> Module<'a> {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(name),
            source: wgpu::ShaderSource::Wgsl(shaders::compose(src, p).into()),
        });
        let entries: Vec<wgpu::BindGroupLayoutEntry> = read_only
            .iter()
            .enumerate()
            .map(|(b, ro)| wgpu::BindGroupLayoutEntry {
                binding: b as u32,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Storage { read_only: *ro },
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
            name,
            takes_step,
        }
    }

    fn group(&self, buffers: &[&wgpu::Buffer]) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(b, buf)| wgpu::BindGroupEntry {
                binding: b as u32,
                resource: buf.as_entire_binding(),
            })
            .collect();
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(self.name),
            layout: &self.layout,
            entries: &entries,
        })
    }

    fn kernel(
        &self,
        entry: &str,
        constants: &[(&str, f64)],
        groups: Vec<wgpu::BindGroup>,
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
            groups,
            workgroups,
            takes_step: self.takes_step,
        }
    }
}

/// Which optional parts of the contact law any scene of the ensemble needs.
pub struct ModelNeeds {
    pub contacts: bool,
    pub tangential: bool,
    pub rolling: bool,
    pub spring_rolling: bool,
    /// Verlet lists replace the per-step grid (some scene with contacts has a skin).
    pub lists: bool,
}

impl ModelNeeds {
    pub fn of(e: &Ensemble) -> ModelNeeds {
        let flags: u32 = (0..e.scenes.len())
            .map(|k| super::layout::scene_flags(e, k))
            .fold(0, |a, f| a | f);
        ModelNeeds {
            contacts: flags & super::layout::FLAG_CONTACTS != 0,
            tangential: flags & super::layout::FLAG_TANGENTIAL != 0,
            rolling: flags & super::layout::FLAG_ROLLING != 0,
            spring_rolling: flags & super::layout::FLAG_ROLLING_SPRING != 0,
            lists: e.uses_skin(),
        }
    }
}

impl Kernels {
    /// Record gravity at the current positions (and the split sums' combination).
    pub fn record_gravity(&self, pass: &mut wgpu::ComputePass<'_>, step: u64) {
        self.gravity.dispatch(pass, 0, step);
        if let Some(c) = &self.gravity_combine {
            c.dispatch(pass, 0, step);
        }
        if let Some(b) = &self.gravity_budget {
            b.dispatch(pass, 0, step);
        }
    }

    pub fn new(
        device: &wgpu::Device,
        e: &Ensemble,
        b: &Buffers,
        p: Precision,
        scene_loop: bool,
    ) -> Kernels {
        let per_particle = (e.len() as u32).div_ceil(WG);
        let wg = [("WG", WG as f64)];
        let flag = |b: bool| if b { 1.0 } else { 0.0 };
        let budget = ("BUDGET", flag(e.uses_gravity_budget()));
        let integ_constants = [
            ("WG", WG as f64),
            ("IMPULSES", flag(e.gravity_impulses())),
            ("INTERVAL", e.gravity_interval as f64),
            budget,
        ];

        let integ = Module::new(
            device,
            "integrate",
            shaders::INTEGRATE,
            p,
            &[
                false, false, false, false, false, false, true, true, true, true, true, false,
                false, false, false, true, false, true, true, false,
            ],
            true,
        );
        let ig = || {
            integ.group(&[
                &b.pos,
                &b.vel,
                &b.spin,
                &b.acc,
                &b.half_step,
                &b.pred,
                &b.body,
                &b.body_scene,
                &b.scene_f,
                &b.grav,
                &b.contact_out,
                &b.dissipated,
                &b.status,
                &b.cell_of,
                &b.counts,
                &b.built_at,
                &b.rebuild_at,
                &b.grav_origin,
                &b.grav_budget,
                &b.refresh_at,
            ])
        };

        let grid = Module::new(
            device,
            "grid",
            &[shaders::GRID],
            p,
            &[
                true, true, true, false, false, false, false, false, true, true, false,
            ],
            true,
        );
        let gg = || {
            grid.group(&[
                &b.pos,
                &b.body_scene,
                &b.scene_f,
                &b.cell_of,
                &b.counts,
                &b.starts,
                &b.cursor,
                &b.sorted,
                &b.scene_u,
                &b.rebuild_at,
                &b.rebuilds,
            ])
        };

        let grav = Module::new(
            device,
            "gravity",
            &[shaders::GRAVITY],
            p,
            &[
                true, true, true, true, true, false, false, false, true, false, false,
            ],
            true,
        );
        let gravity_group = || {
            grav.group(&[
                &b.pos,
                &b.body,
                &b.body_scene,
                &b.scene_u,
                &b.scene_f,
                &b.grav,
                &b.grav_partial,
                &b.grav_origin,
                &b.refresh_at,
                &b.grav_budget,
                &b.grav_change,
            ])
        };
        let split = e.gravity_split;
        let gravity_constants = [
            ("WG", WG as f64),
            ("RELATIVE", flag(p == Precision::F32)),
            ("SPLIT", split as f64),
            budget,
        ];

        let cont = Module::new(
            device,
            "contacts",
            shaders::CONTACTS,
            p,
            &[
                true, true, true, true, true, true, true, true, true, false, false, false, false,
                false, true, false, false, false,
            ],
            true,
        );
        let red = Module::new(
            device,
            "reduce",
            &[shaders::REDUCE],
            p,
            &[
                true, true, true, true, true, true, true, true, true, true, false,
            ],
            false,
        );
        let rg = |cur: usize| {
            red.group(&[
                &b.pos,
                &b.vel,
                &b.spin,
                &b.body,
                &b.scene_u,
                &b.scene_f,
                &b.slots[cur],
                &b.dissipated,
                &b.peak,
                &b.overflow,
                &b.diag,
            ])
        };
        // Step s+1 reads the slots of step s (slots[s % 2]) and writes slots[(s + 1) % 2].
        let cg = |from: usize| {
            cont.group(&[
                &b.pos,
                &b.pred,
                &b.body,
                &b.body_scene,
                &b.scene_u,
                &b.scene_f,
                &b.starts,
                &b.sorted,
                &b.slots[from],
                &b.slots[1 - from],
                &b.contact_out,
                &b.peak,
                &b.overflow,
                &b.status,
                &b.rebuild_at,
                &b.listed,
                &b.listed_len,
                &b.built_at,
            ])
        };
        let need = ModelNeeds::of(e);
        let contact_constants = [
            ("WG", WG as f64),
            ("MAX_SLOTS", e.max_slots as f64),
            ("HAS_TANGENTIAL", flag(need.tangential)),
            ("HAS_ROLLING", flag(need.rolling)),
            ("HAS_SPRING_ROLLING", flag(need.spring_rolling)),
        ];
        let lists = ("LISTS", flag(need.lists));

        // kick_drift bins the new positions, or with Verlet lists checks how far they moved.
        let bin = ("BIN", flag(need.contacts && !need.lists));
        let drift_constants = [("WG", WG as f64), bin, lists, budget];
        let fused_constants = [integ_constants.as_slice(), &[bin, lists]].concat();
        let scene_loop = scene_loop.then(|| {
            let m = Module::new(
                device,
                "scene_loop",
                shaders::SCENE_LOOP,
                p,
                &[
                    false, false, false, false, false, true, true, true, false, false, false,
                    false, false, false, false, false,
                ],
                true,
            );
            let group = m.group(&[
                &b.pos,
                &b.vel,
                &b.spin,
                &b.acc,
                &b.pred,
                &b.body,
                &b.scene_u,
                &b.scene_f,
                &b.grav,
                &b.slots[0],
                &b.slots[1],
                &b.contact_out,
                &b.dissipated,
                &b.peak,
                &b.overflow,
                &b.status,
            ]);
            let mut constants = contact_constants.to_vec();
            constants[0] = ("WG", SCENE_LOOP_WG as f64);
            constants.extend_from_slice(&integ_constants[1..3]);
            m.kernel("main", &constants, vec![group], e.scenes.len() as u32)
        });
        Kernels {
            scene_loop,
            kick_drift: integ.kernel("kick_drift", &drift_constants, vec![ig()], per_particle),
            initial_accelerations: integ.kernel(
                "initial_accelerations",
                &integ_constants,
                vec![ig()],
                per_particle,
            ),
            kick: integ.kernel("kick", &integ_constants, vec![ig()], per_particle),
            kick_kick_drift: integ.kernel(
                "kick_kick_drift",
                &[fused_constants.as_slice(), &[("IMPULSE_BETWEEN", 0.0)]].concat(),
                vec![ig()],
                per_particle,
            ),
            kick_kick_drift_impulses: integ.kernel(
                "kick_kick_drift",
                &[fused_constants.as_slice(), &[("IMPULSE_BETWEEN", 1.0)]].concat(),
                vec![ig()],
                per_particle,
            ),
            gravity_impulse: integ.kernel(
                "gravity_impulse",
                &integ_constants,
                vec![ig()],
                per_particle,
            ),
            cell_ids: grid.kernel("cell_ids", &wg, vec![gg()], per_particle),
            prefix_sum: grid.kernel("prefix_sum", &wg, vec![gg()], e.scenes.len() as u32),
            scatter: grid.kernel("scatter", &wg, vec![gg()], per_particle),
            build_grid: grid.kernel("build_grid", &wg, vec![gg()], e.scenes.len() as u32),
            gravity: if split > 1 {
                grav.kernel(
                    "partial_sums",
                    &gravity_constants,
                    vec![gravity_group()],
                    (e.len() as u32 * split).div_ceil(WG),
                )
            } else {
                grav.kernel(
                    "main",
                    &gravity_constants,
                    vec![gravity_group()],
                    per_particle,
                )
            },
            gravity_budget: e.uses_gravity_budget().then(|| {
                grav.kernel(
                    "budget",
                    &gravity_constants,
                    vec![gravity_group()],
                    (e.scenes.len() as u32).div_ceil(WG),
                )
            }),
            gravity_budget_reset: e.uses_gravity_budget().then(|| {
                grav.kernel(
                    "budget_reset",
                    &gravity_constants,
                    vec![gravity_group()],
                    (e.scenes.len() as u32).div_ceil(WG),
                )
            }),
            gravity_combine: (split > 1).then(|| {
                grav.kernel(
                    "combine",
                    &gravity_constants,
                    vec![gravity_group()],
                    per_particle,
                )
            }),
            contacts: cont.kernel(
                "main",
                &[contact_constants.as_slice(), &[lists]].concat(),
                vec![cg(0), cg(1)],
                per_particle,
            ),
            reduce: red.kernel(
                "main",
                &[("MAX_SLOTS", e.max_slots as f64)],
                vec![rg(0), rg(1)],
                e.scenes.len() as u32,
            ),
        }
    }
}
