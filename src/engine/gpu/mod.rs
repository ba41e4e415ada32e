//! The GPU engine: the whole step in WGSL through wgpu. The host records many steps into one
//! compute pass, reads back only when asked (samples, snapshots, checkpoints), and checks the
//! fault words the kernels raise (slot overflow, coincident or deeply overlapping particles,
//! non-finite state) after every advance.

pub mod auto_precision;
pub mod buffers;
pub mod context;
mod faults;
pub mod kernels;
pub mod layout;
mod profile;
mod readback;
mod schedule;
pub mod shaders;

use super::{Engine, EngineError, EngineState, Ensemble};
use buffers::Buffers;
use glam::DVec3;
use kernels::Kernels;

pub use context::AdapterPolicy;

/// Precision of forces, torques and contact histories on the GPU. Positions, velocities, spins,
/// accelerations and accumulated dissipation are always f64: at 800 m an f32 position has a
/// 6e-5 m ulp, and `x += v dt` in f32 drifts by a contact overlap within one P16 run
/// (docs/PERFORMANCE.md, "Precision of positions"). f64 is exact for add/mul/div/sqrt on every adapter we target;
/// transcendentals (only the twist rotation's cos/sin) run in f32.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Precision {
    F32,
    F64,
}

/// How the GPU engine turns steps into work.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Design {
    /// Every phase of every step is a dispatch over all particles of the ensemble (4 a step
    /// with contacts, Verlet lists and gravity; 5 searching the grid every step); works for any
    /// ensemble.
    Dispatches,
    /// One workgroup per scene loops a whole chunk of steps inside one dispatch, with barriers
    /// between phases (shaders/scene_loop.wgsl): no per-step dispatch. Scenes of at most 1024
    /// particles.
    SceneLoop,
}

pub struct GpuEngine {
    ensemble: Ensemble,
    device: wgpu::Device,
    queue: wgpu::Queue,
    buffers: Buffers,
    kernels: Kernels,
    precision: Precision,
    design: Design,
    step: u64,
    label: String,
    uses_gravity: bool,
    uses_contacts: bool,
    /// Contacts search Verlet lists; the grid is rebuilt only at the steps that rebuild them.
    uses_lists: bool,
}

/// What the grid kernels produced, for the integer equality tests.
#[derive(Debug, Clone, PartialEq)]
pub struct GridReadback {
    pub cell_of: Vec<u32>,
    pub counts: Vec<u32>,
    pub starts: Vec<u32>,
    pub sorted: Vec<u32>,
}

fn gpu_err(e: impl std::fmt::Display) -> EngineError {
    EngineError::Gpu(e.to_string())
}

impl GpuEngine {
    /// Upload per-particle vectors (velocities, spins), zero for fixed particles.
    fn upload_free(&self, buffer: &wgpu::Buffer, v: &[DVec3]) {
        let free: Vec<DVec3> = v
            .iter()
            .zip(&self.ensemble.inv_mass)
            .map(|(v, &inv)| if inv > 0.0 { *v } else { DVec3::ZERO })
            .collect();
        self.queue.write_buffer(buffer, 0, &buffers::vec4s(&free));
    }

    /// The default precision: f64 forces, so the GPU is held to the same validation tolerances
    /// as the CPU reference; see docs/PERFORMANCE.md for what f32 costs and saves.
    pub fn new(e: Ensemble, policy: AdapterPolicy) -> Result<Self, EngineError> {
        Self::with_precision(e, policy, Precision::F64)
    }

    pub fn with_precision(
        e: Ensemble,
        policy: AdapterPolicy,
        precision: Precision,
    ) -> Result<Self, EngineError> {
        Self::with_design(e, policy, precision, Design::Dispatches)
    }

    /// Refuse at once an ensemble whose largest buffers exceed what the adapter allows (the
    /// contact histories, and the readback copy of the whole state), naming both and the fix.
    fn check_fits(
        e: &Ensemble,
        p: Precision,
        limits: &wgpu::Limits,
        adapter: &str,
    ) -> Result<(), EngineError> {
        let size = |b: u64| crate::scene::memory::readable(b as f64);
        let slots = Buffers::slot_bytes(e, p);
        let binding = limits.max_storage_buffer_binding_size;
        let staging = Buffers::staging_bytes(e, p);
        let (need, what, allows) = if slots > binding {
            (slots, "a contact-history buffer", binding)
        } else if staging > limits.max_buffer_size {
            (
                staging,
                "the state's readback buffer",
                limits.max_buffer_size,
            )
        } else {
            return Ok(());
        };
        Err(EngineError::Gpu(format!(
            "{} particles with {} need {} for {what}; {adapter} allows {} a buffer. Use fewer particles, fewer slots (max_contacts_per_particle, or a species' max_contacts) or f32 forces (--engine gpu-f32), or run the CPU engine",
            e.len(),
            e.slot_words(),
            size(need),
            size(allows)
        )))
    }

    /// Why the scene-loop design cannot run this ensemble, if it cannot.
    pub fn scene_loop_refusal(e: &Ensemble) -> Option<String> {
        let largest = (0..e.scenes.len())
            .map(|k| e.scene_range(k).len())
            .max()
            .unwrap_or(0);
        if largest > kernels::SCENE_LOOP_WG as usize {
            Some(format!(
                "the scene-loop GPU design holds a scene in one workgroup of {} threads; a scene has {largest} particles",
                kernels::SCENE_LOOP_WG
            ))
        } else if let Some(s) = e
            .scenes
            .iter()
            .find(|s| matches!(s.gravity_method, crate::scene::GravityMethod::Tree(_)))
        {
            Some(format!(
                "the scene-loop GPU design sums gravity directly; scene \"{}\" uses gravity.method \"tree\", which needs the dispatch design (--engine gpu)",
                s.name
            ))
        } else if !e.uniform_slots() {
            Some("the scene-loop GPU design gives every particle the same contact slots; a species with its own max_contacts, or scenes with and without contacts in one ensemble (one without keeps none), need the dispatch design (--engine gpu)".into())
        } else if e.uses_gravity_budget() {
            Some("the scene-loop GPU design evaluates gravity every step; gravity.tolerance needs the dispatch design (--engine gpu)".into())
        } else if e.gravity_split > 1 {
            Some(format!(
                "the scene-loop GPU design sums gravity in one pass per body; gravity.split is {} (set it to 1, or use the dispatch design)",
                e.gravity_split
            ))
        } else {
            None
        }
    }

    pub fn with_design(
        e: Ensemble,
        policy: AdapterPolicy,
        precision: Precision,
        design: Design,
    ) -> Result<Self, EngineError> {
        if design == Design::SceneLoop {
            if let Some(why) = Self::scene_loop_refusal(&e) {
                return Err(EngineError::Gpu(why));
            }
        }
        if let Some(k) = (0..e.scenes.len()).find(|&k| e.near_reach(k).is_some()) {
            return Err(EngineError::Gpu(format!(
                "scene \"{}\" sets gravity.near (near pairs summed afresh every step), which only the CPU engine has; run it with --engine cpu, or remove \"near\"",
                e.scenes[k].name
            )));
        }
        if e.len() >= 1 << 24 {
            return Err(EngineError::Gpu(
                "more than 16.7 million particles: slot partner ids would not be exact in f32"
                    .into(),
            ));
        }
        let adapter =
            context::choose_adapter(policy).map_err(|e| EngineError::Gpu(e.to_string()))?;
        let info = adapter.get_info();
        Self::check_fits(&e, precision, &adapter.limits(), &info.name)?;
        let mut limits = wgpu::Limits::default();
        limits.max_immediate_size = kernels::IMMEDIATE_BYTES;
        limits.max_storage_buffers_per_shader_stage = context::REQUIRED_STORAGE_BUFFERS;
        limits.max_storage_buffer_binding_size = adapter.limits().max_storage_buffer_binding_size;
        limits.max_buffer_size = adapter.limits().max_buffer_size;
        if design == Design::SceneLoop {
            let wg = kernels::SCENE_LOOP_WG;
            let a = adapter.limits();
            if a.max_compute_invocations_per_workgroup < wg || a.max_compute_workgroup_size_x < wg {
                return Err(EngineError::Gpu(format!(
                    "{} allows {} invocations per workgroup; the scene-loop design needs {wg}",
                    info.name, a.max_compute_invocations_per_workgroup
                )));
            }
            limits.max_compute_invocations_per_workgroup = wg;
            limits.max_compute_workgroup_size_x = wg;
        }
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("rubblepile"),
            // Timestamps only feed the bench's per-kernel times; take them where offered.
            required_features: context::REQUIRED_FEATURES
                | (adapter.features() & wgpu::Features::TIMESTAMP_QUERY),
            required_limits: limits,
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|err| EngineError::Gpu(format!("cannot open {} ({err})", info.name)))?;
        let b = Buffers::new(&device, &e, precision);
        let k = Kernels::new(&device, &e, &b, precision, design == Design::SceneLoop);
        let uses_gravity = e.scenes.iter().any(|s| s.gravity.is_some());
        let uses_contacts = e.scenes.iter().any(|s| s.material.is_some());
        let uses_lists = kernels::ModelNeeds::of(&e).lists;
        let label = format!(
            "gpu ({precision:?} forces{}) on {}",
            if design == Design::SceneLoop {
                ", one workgroup per scene"
            } else {
                ""
            },
            context::describe(&info)
        );
        let mut eng = GpuEngine {
            ensemble: e,
            device,
            queue,
            buffers: b,
            kernels: k,
            precision,
            design,
            step: 0,
            label,
            uses_gravity,
            uses_contacts,
            uses_lists,
        };
        let st = eng.ensemble.initial_state();
        eng.start_from(&st, true)?;
        Ok(eng)
    }

    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// The kept tree cells of `st` built again where they were built (the twin of the first
    /// pass of CpuEngine::set_state): the scenes that keep them evaluate at `tree_origin`, with
    /// their evaluation count at zero so that the build runs; the held gravity that follows
    /// refits those cells.
    fn rebuild_kept_cells(&mut self, st: &EngineState) {
        let e = &self.ensemble;
        let (pos, budgets) = st.kept_cells_pass(e);
        self.buffers.upload_budgets(&self.queue, e, &budgets);
        self.buffers
            .request_gravity_refresh_of(&self.queue, e, st.step, |k| {
                e.scenes[k].keeps_tree_cells()
            });
        self.queue
            .write_buffer(&self.buffers.pos, 0, &buffers::vec4s(&pos));
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.kernels.record_gravity(&mut pass, self.step);
        }
        self.queue.submit([enc.finish()]);
    }

    /// Upload a state; with `evaluate`, compute its forces first (a dry run: histories dropped).
    fn start_from(&mut self, st: &EngineState, evaluate: bool) -> Result<(), EngineError> {
        self.buffers
            .upload(&self.queue, &self.ensemble, self.precision, st);
        self.step = st.step;
        // The lists are rebuilt by the first contact search from this state.
        let first_search = if evaluate { st.step } else { st.step + 1 };
        self.buffers
            .request_list_rebuild(&self.queue, &self.ensemble, first_search);
        if evaluate {
            self.buffers
                .request_gravity_refresh(&self.queue, &self.ensemble, st.step);
            self.buffers
                .upload_prediction_at_rest(&self.queue, self.precision, st);
            let mut enc = self.device.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                self.record_forces(&mut pass);
                self.kernels
                    .initial_accelerations
                    .dispatch(&mut pass, 0, self.step);
            }
            self.queue.submit([enc.finish()]);
            self.check_faults()?;
        } else if self.ensemble.gravity_impulses() {
            // Gravity at a block boundary is a function of the positions alone.
            let mut enc = self.device.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                self.kernels.record_gravity(&mut pass, self.step);
            }
            self.queue.submit([enc.finish()]);
        }
        if !evaluate && self.ensemble.uses_gravity_budget() {
            // Held gravity is a function of where the last evaluation saw the particles: take
            // it there again (a linear hold first where the evaluation before saw them: the
            // second moves it to grav_prev), then restore the state's own positions and budget.
            if self.ensemble.uses_kept_tree_cells() {
                self.rebuild_kept_cells(st);
            }
            self.buffers
                .request_gravity_refresh(&self.queue, &self.ensemble, st.step);
            let origins = if self.ensemble.uses_linear_hold() {
                vec![&st.gravity_origin_prev, &st.gravity_origin]
            } else {
                vec![&st.gravity_origin]
            };
            for origin in origins {
                self.queue
                    .write_buffer(&self.buffers.pos, 0, &buffers::vec4s(origin));
                let mut enc = self.device.create_command_encoder(&Default::default());
                {
                    let mut pass = enc.begin_compute_pass(&Default::default());
                    self.kernels.record_gravity(&mut pass, self.step);
                }
                self.queue.submit([enc.finish()]);
            }
            self.queue
                .write_buffer(&self.buffers.pos, 0, &buffers::vec4s(&st.pos));
            self.buffers
                .upload_gravity_budget(&self.queue, &self.ensemble, st);
        }
        Ok(())
    }
}

impl Engine for GpuEngine {
    fn label(&self) -> String {
        self.label.clone()
    }
    fn ensemble(&self) -> &Ensemble {
        &self.ensemble
    }
    fn step_count(&self) -> u64 {
        self.step
    }

    fn advance(&mut self, steps: u64) -> Result<(), EngineError> {
        let mut done = 0;
        while done < steps {
            let chunk = (steps - done).min(schedule::STEPS_PER_SUBMIT);
            let mut enc = self.device.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                self.record(&mut pass, self.step, chunk);
                self.step += chunk;
            }
            self.queue.submit([enc.finish()]);
            done += chunk;
        }
        self.check_faults()
    }

    fn state(&mut self) -> Result<EngineState, EngineError> {
        let n = self.ensemble.len() as u64;
        let b = &self.buffers;
        let slots_bytes = b.slots[0].size();
        let r = self.read(&[
            (&b.pos, n * 32),
            (&b.vel, n * 32),
            (&b.spin, n * 32),
            (&b.acc, 2 * n * 32),
            (&b.slots[(self.step % 2) as usize], slots_bytes),
            (&b.dissipated, n * 8),
            (&b.peak, n * 4),
            (&b.overflow, n * 4),
        ])?;
        let (gravity_origin, gravity_budget) = if self.ensemble.uses_gravity_budget() {
            let g = self.read(&[
                (&b.grav_origin, n * 32),
                (&b.grav_budget, b.grav_budget.size()),
            ])?;
            (
                buffers::decode_vec4s(&g[0]),
                buffers::decode_gravity_budget(&g[1]),
            )
        } else {
            (Vec::new(), Vec::new())
        };
        let gravity_origin_prev = if self.ensemble.uses_linear_hold() {
            buffers::decode_vec4s(&self.read(&[(&b.grav_origin_prev, n * 32)])?[0])
        } else {
            Vec::new()
        };
        let tree_origin = if self.ensemble.uses_kept_tree_cells() {
            buffers::decode_vec4s(&self.read(&[(&b.tree_origin, n * 32)])?[0])
        } else {
            Vec::new()
        };
        let (acc, spin_acc) = buffers::decode_accelerations(&r[3]);
        let mut slots = buffers::decode_slots(self.precision, &r[4]);
        slots.truncate(self.ensemble.total_slots());
        Ok(EngineState {
            step: self.step,
            pos: buffers::decode_vec4s(&r[0]),
            vel: buffers::decode_vec4s(&r[1]),
            spin: buffers::decode_vec4s(&r[2]),
            acc,
            spin_acc,
            slots,
            dissipated: bytemuck::pod_collect_to_vec(&r[5]),
            peak_overlap: bytemuck::pod_collect_to_vec::<u8, f32>(&r[6])
                .into_iter()
                .map(f64::from)
                .collect(),
            overflow: bytemuck::pod_collect_to_vec(&r[7]),
            gravity_origin,
            gravity_budget,
            gravity_origin_prev,
            tree_origin,
        })
    }

    fn set_state(&mut self, state: &EngineState) -> Result<(), EngineError> {
        state.check_shape(&self.ensemble)?;
        self.ensemble.check_block_boundary(state.step)?;
        self.start_from(state, false)
    }

    fn set_velocities(&mut self, vel: &[DVec3]) -> Result<(), EngineError> {
        self.upload_free(&self.buffers.vel, vel);
        if let Some(reset) = &self.kernels.gravity_budget_reset {
            let mut enc = self.device.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                reset.dispatch(&mut pass, 0, self.step);
            }
            self.queue.submit([enc.finish()]);
        }
        Ok(())
    }

    fn set_spins(&mut self, spin: &[DVec3]) -> Result<(), EngineError> {
        self.upload_free(&self.buffers.spin, spin);
        Ok(())
    }

    fn motion(&mut self) -> Result<super::Motion, EngineError> {
        let n = self.ensemble.len() as u64;
        let b = &self.buffers;
        let r = self.read(&[(&b.vel, n * 32), (&b.spin, n * 32), (&b.acc, 2 * n * 32)])?;
        let (acc, spin_acc) = buffers::decode_accelerations(&r[2]);
        Ok(super::Motion {
            vel: buffers::decode_vec4s(&r[0]),
            spin: buffers::decode_vec4s(&r[1]),
            acc,
            spin_acc,
        })
    }

    fn stop_scenes(&mut self, scenes: &[usize]) -> Result<(), EngineError> {
        for &k in scenes {
            let r = self.ensemble.scene_range(k);
            let zeros = buffers::vec4s(&vec![DVec3::ZERO; r.len()]);
            let offset = (r.start * 32) as u64;
            self.queue.write_buffer(&self.buffers.vel, offset, &zeros);
            self.queue.write_buffer(&self.buffers.spin, offset, &zeros);
            if self.ensemble.uses_gravity_budget() {
                // A quench voids the scene's slope (gravity_budget::SceneBudget::void_slope).
                let word = (layout::BUDGET_STRIDE * k + layout::B_SINCE_VOID) * 8;
                self.queue.write_buffer(
                    &self.buffers.grav_budget,
                    word as u64,
                    &0f64.to_le_bytes(),
                );
            }
        }
        Ok(())
    }

    fn reset_peaks(&mut self) -> Result<(), EngineError> {
        self.queue
            .write_buffer(&self.buffers.peak, 0, &vec![0u8; self.ensemble.len() * 4]);
        Ok(())
    }

    /// The dispatch design's rebuilds (the scene-loop design sweeps whole scenes, no lists).
    fn list_rebuilds(&self) -> Option<u64> {
        if !self.uses_lists || self.design == Design::SceneLoop {
            return None;
        }
        let words = self.read(&[(&self.buffers.rebuilds, 4)]).ok()?;
        let w: Vec<u32> = bytemuck::pod_collect_to_vec(&words[0]);
        Some(w[0] as u64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scene whose contact histories exceed the adapter's largest buffer is refused with both
    /// sizes and what to change; one that fits is not.
    #[test]
    fn a_scene_too_large_for_the_adapter_is_refused_by_name() {
        let scene = crate::scene::load(std::path::Path::new("configs/quick/shake.json")).unwrap();
        let e = Ensemble::new(vec![scene]).unwrap();
        // 1000 particles x 24 slots x 96 B = 2.2 MiB of histories.
        let small = wgpu::Limits {
            max_storage_buffer_binding_size: 1 << 20,
            ..wgpu::Limits::default()
        };
        let err = GpuEngine::check_fits(&e, Precision::F64, &small, "a small adapter")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("1000 particles with 24 contact slots each need 2 MiB")
                && err.contains("max_contacts_per_particle")
                && err.contains("a small adapter allows"),
            "{err}"
        );
        assert!(GpuEngine::check_fits(&e, Precision::F64, &wgpu::Limits::default(), "x").is_ok());
    }
}
