//! The GPU engine: the whole step in WGSL through wgpu. The host records many steps into one
//! compute pass, reads back only when asked (samples, snapshots, checkpoints), and checks the
//! fault words the kernels raise (slot overflow, coincident or deeply overlapping particles,
//! non-finite state) after every advance.

pub mod auto_precision;
pub mod buffers;
pub mod context;
pub mod kernels;
pub mod layout;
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

/// Steps one scene-loop dispatch runs. On lavapipe (Mesa 22.3.6) a dispatch looping more than
/// about 64 steps of a 1000-particle scene (some 650 workgroup barriers) silently lost whole
/// steps in scenes that filled the workgroup (tests/gpu_scene_loop.rs found it; whether llvmpipe
/// or this shader is at fault is not known); at 16 the runs equal the CPU bit for bit.
const SCENE_LOOP_STEPS_PER_DISPATCH: u64 = 16;

/// Steps recorded into one command buffer; bounds its size, not the work per submit.
const STEPS_PER_SUBMIT: u64 = 256;

pub struct GpuEngine {
    e: Ensemble,
    device: wgpu::Device,
    queue: wgpu::Queue,
    b: Buffers,
    k: Kernels,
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
        if e.len() >= 1 << 24 {
            return Err(EngineError::Gpu(
                "more than 16.7 million particles: slot partner ids would not be exact in f32"
                    .into(),
            ));
        }
        let adapter = context::choose_adapter(policy).map_err(EngineError::Gpu)?;
        let info = adapter.get_info();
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
            e,
            device,
            queue,
            b,
            k,
            precision,
            design,
            step: 0,
            label,
            uses_gravity,
            uses_contacts,
            uses_lists,
        };
        let st = eng.e.initial_state();
        eng.start_from(&st, true)?;
        Ok(eng)
    }

    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// Upload a state; with `evaluate`, compute its forces first (a dry run: histories dropped).
    fn start_from(&mut self, st: &EngineState, evaluate: bool) -> Result<(), EngineError> {
        self.b.upload(&self.queue, &self.e, self.precision, st);
        self.step = st.step;
        // The lists are rebuilt by the first contact search from this state.
        let first_search = if evaluate { st.step } else { st.step + 1 };
        self.b
            .request_list_rebuild(&self.queue, &self.e, first_search);
        if evaluate {
            self.b
                .request_gravity_refresh(&self.queue, &self.e, st.step);
            self.b
                .upload_prediction_at_rest(&self.queue, self.precision, st);
            let mut enc = self.device.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                self.record_forces(&mut pass);
                self.k
                    .initial_accelerations
                    .dispatch(&mut pass, 0, self.step);
            }
            self.queue.submit([enc.finish()]);
            self.check_faults()?;
        } else if self.e.gravity_impulses() {
            // Gravity at a block boundary is a function of the positions alone.
            let mut enc = self.device.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                self.k.record_gravity(&mut pass, self.step);
            }
            self.queue.submit([enc.finish()]);
        }
        if !evaluate && self.e.uses_gravity_budget() {
            // Held gravity is a function of where the last evaluation saw the particles: take
            // it there again, then restore the state's own positions and budget.
            self.queue
                .write_buffer(&self.b.pos, 0, &buffers::vec4s(&st.gravity_origin));
            self.b
                .request_gravity_refresh(&self.queue, &self.e, st.step);
            let mut enc = self.device.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                self.k.record_gravity(&mut pass, self.step);
            }
            self.queue.submit([enc.finish()]);
            self.queue
                .write_buffer(&self.b.pos, 0, &buffers::vec4s(&st.pos));
            self.b.upload_gravity_budget(&self.queue, &self.e, st);
        }
        Ok(())
    }

    /// Grid, gravity and contacts at the current positions and predicted velocities (the
    /// initial evaluation; steps record theirs through `for_each_dispatch`).
    fn record_forces(&self, pass: &mut wgpu::ComputePass<'_>) {
        if self.uses_lists {
            self.k.build_grid.dispatch(pass, 0, self.step);
        } else if self.uses_contacts {
            self.k.cell_ids.dispatch(pass, 0, self.step);
            self.k.prefix_sum.dispatch(pass, 0, self.step);
            self.k.scatter.dispatch(pass, 0, self.step);
        }
        if self.uses_gravity {
            self.k.record_gravity(pass, self.step);
        }
        if self.uses_contacts {
            self.k
                .contacts
                .dispatch(pass, (self.step % 2) as usize, self.step);
        }
    }

    /// Call `f(name, kernel, parity, step)` for each dispatch that takes the state from step `s0`
    /// to `s1`, in order; `step` is the step the dispatch completes. The kick of one step and the
    /// kick-drift of the next run as one kernel; only the first kick-drift and the last kick stand
    /// alone. kick_drift bins the new positions (or, with Verlet lists, asks for a rebuild when a
    /// particle has moved far enough, and build_grid bins only the scenes that asked). With gravity impulses, gravity runs only at
    /// block ends and half-impulses close and open each block.
    fn for_each_dispatch<'k>(
        &'k self,
        s0: u64,
        s1: u64,
        mut f: impl FnMut(&'static str, &'k kernels::Kernel, usize, u64),
    ) {
        let impulses = self.e.gravity_impulses();
        let k = &self.k;
        if impulses && self.e.is_gravity_step(s0) {
            f("gravity_impulse", &k.gravity_impulse, 0, s0);
        }
        f("kick_drift", &k.kick_drift, 0, s0 + 1);
        for s in s0..s1 {
            let done = s + 1;
            if self.uses_lists {
                f("build_grid", &k.build_grid, 0, done);
            } else if self.uses_contacts {
                f("prefix_sum", &k.prefix_sum, 0, done);
                f("scatter", &k.scatter, 0, done);
            }
            let block_end = impulses && self.e.is_gravity_step(done);
            if self.uses_gravity && (!impulses || block_end) {
                f("gravity", &k.gravity, 0, done);
                if let Some(c) = &k.gravity_combine {
                    f("gravity_combine", c, 0, done);
                }
                if let Some(b) = &k.gravity_budget {
                    f("gravity_budget", b, 0, done);
                }
            }
            if self.uses_contacts {
                // Step s + 1 reads the slots step s wrote.
                f("contacts", &k.contacts, (s % 2) as usize, done);
            }
            if done < s1 {
                let fused = if block_end {
                    &k.kick_kick_drift_impulses
                } else {
                    &k.kick_kick_drift
                };
                f("kick_kick_drift", fused, 0, done);
            } else {
                f("kick", &k.kick, 0, done);
                if block_end {
                    f("gravity_impulse", &k.gravity_impulse, 0, done);
                }
            }
        }
    }

    /// Record the steps from `s0` to `s0 + steps` in this engine's design.
    fn record(&self, pass: &mut wgpu::ComputePass<'_>, s0: u64, steps: u64) {
        match &self.k.scene_loop {
            Some(k) if self.design == Design::SceneLoop => {
                let mut s = s0;
                while s < s0 + steps {
                    let n = (s0 + steps - s).min(SCENE_LOOP_STEPS_PER_DISPATCH);
                    k.dispatch_chunk(pass, s + 1, n);
                    s += n;
                }
            }
            _ => self.for_each_dispatch(s0, s0 + steps, |_, k, parity, at| {
                k.dispatch(pass, parity, at)
            }),
        }
    }

    /// Host time to record one step's dispatches into a compute pass (mean of `steps` steps
    /// recorded and dropped unsubmitted), for the bench.
    pub fn host_record_seconds_per_step(&self, steps: u32) -> f64 {
        let mut enc = self.device.create_command_encoder(&Default::default());
        let t0 = std::time::Instant::now();
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.record(&mut pass, self.step, steps as u64);
        }
        let secs = t0.elapsed().as_secs_f64() / steps as f64;
        drop(enc);
        secs
    }

    /// GPU time per kernel (seconds per step, mean over `steps` steps) from timestamp queries,
    /// each kernel in a pass of its own; None where the adapter has no timestamps. Advances the
    /// state by `steps` steps.
    pub fn profile_kernels(
        &mut self,
        steps: u32,
    ) -> Result<Option<Vec<(&'static str, f64)>>, EngineError> {
        if !self
            .device
            .features()
            .contains(wgpu::Features::TIMESTAMP_QUERY)
        {
            return Ok(None);
        }
        if self.design == Design::SceneLoop {
            return self.profile_scene_loop(steps).map(Some);
        }
        // Every dispatch of `steps` steps, each in a pass of its own.
        let mut plan: Vec<(&'static str, &kernels::Kernel, usize, u64)> = Vec::new();
        self.for_each_dispatch(
            self.step,
            self.step + steps as u64,
            |name, k, parity, at| plan.push((name, k, parity, at)),
        );
        let count = 2 * plan.len() as u32;
        let qs = self.device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("kernel times"),
            ty: wgpu::QueryType::Timestamp,
            count,
        });
        let resolve = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("timestamps"),
            size: count as u64 * 8,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let mut enc = self.device.create_command_encoder(&Default::default());
        for (q, (name, k, parity, at)) in plan.iter().enumerate() {
            let writes = wgpu::ComputePassTimestampWrites {
                query_set: &qs,
                beginning_of_pass_write_index: Some(2 * q as u32),
                end_of_pass_write_index: Some(2 * q as u32 + 1),
            };
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(name),
                timestamp_writes: Some(writes),
            });
            k.dispatch(&mut pass, *parity, *at);
        }
        enc.resolve_query_set(&qs, 0..count, &resolve, 0);
        self.queue.submit([enc.finish()]);
        let ticks = self.read(&[(&resolve, count as u64 * 8)])?.remove(0);
        let t: Vec<u64> = ticks
            .chunks_exact(8)
            .map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect();
        let period = self.queue.get_timestamp_period() as f64 * 1e-9;
        // Seconds per step by kernel name, in order of first appearance.
        let mut out: Vec<(&'static str, f64)> = Vec::new();
        for ((name, _, _, _), pair) in plan.iter().zip(t.chunks_exact(2)) {
            let secs = pair[1].saturating_sub(pair[0]) as f64 * period / steps as f64;
            match out.iter_mut().find(|(n, _)| n == name) {
                Some(entry) => entry.1 += secs,
                None => out.push((name, secs)),
            }
        }
        drop(plan);
        self.step += steps as u64;
        self.check_faults()?;
        Ok(Some(out))
    }

    /// The scene-loop design's one kernel, timed over one dispatch of `steps` steps.
    fn profile_scene_loop(&mut self, steps: u32) -> Result<Vec<(&'static str, f64)>, EngineError> {
        let qs = self.device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("scene loop time"),
            ty: wgpu::QueryType::Timestamp,
            count: 2,
        });
        let resolve = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("timestamps"),
            size: 16,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("scene_loop"),
                timestamp_writes: Some(wgpu::ComputePassTimestampWrites {
                    query_set: &qs,
                    beginning_of_pass_write_index: Some(0),
                    end_of_pass_write_index: Some(1),
                }),
            });
            self.record(&mut pass, self.step, steps as u64);
        }
        enc.resolve_query_set(&qs, 0..2, &resolve, 0);
        self.queue.submit([enc.finish()]);
        self.step += steps as u64;
        let t = self.read(&[(&resolve, 16)])?.remove(0);
        let tick = |o: usize| u64::from_le_bytes(t[o..o + 8].try_into().expect("8 bytes"));
        let period = self.queue.get_timestamp_period() as f64 * 1e-9;
        self.check_faults()?;
        Ok(vec![(
            "scene_loop",
            tick(8).saturating_sub(tick(0)) as f64 * period / steps as f64,
        )])
    }

    /// Dispatches per step in `advance` (averaged over one submit of STEPS_PER_SUBMIT steps),
    /// for the bench.
    pub fn dispatches_per_step(&self) -> f64 {
        if self.design == Design::SceneLoop {
            return 1.0 / SCENE_LOOP_STEPS_PER_DISPATCH as f64;
        }
        let mut n = 0;
        self.for_each_dispatch(0, STEPS_PER_SUBMIT, |_, _, _, _| n += 1);
        n as f64 / STEPS_PER_SUBMIT as f64
    }

    /// Copy buffers into the staging buffer and read them back.
    fn read(&self, what: &[(&wgpu::Buffer, u64)]) -> Result<Vec<Vec<u8>>, EngineError> {
        let total: u64 = what.iter().map(|(_, n)| n).sum();
        let temp;
        let staging = if total <= self.b.staging.size() {
            &self.b.staging
        } else {
            temp = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("staging (large)"),
                size: total,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            &temp
        };
        let mut enc = self.device.create_command_encoder(&Default::default());
        let mut off = 0;
        for (buf, n) in what {
            enc.copy_buffer_to_buffer(buf, 0, staging, off, *n);
            off += n;
        }
        self.queue.submit([enc.finish()]);
        let slice = staging.slice(0..total);
        let (tx, rx) = futures_intrusive::channel::shared::oneshot_channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(gpu_err)?;
        pollster::block_on(rx.receive())
            .ok_or_else(|| EngineError::Gpu("readback channel closed".into()))?
            .map_err(gpu_err)?;
        let data = slice.get_mapped_range().map_err(gpu_err)?;
        let mut out = Vec::with_capacity(what.len());
        let mut off = 0usize;
        for (_, n) in what {
            out.push(data[off..off + *n as usize].to_vec());
            off += *n as usize;
        }
        drop(data);
        staging.unmap();
        Ok(out)
    }

    /// Turn raised fault words into the error for the lowest particle id of the first kind found.
    fn check_faults(&mut self) -> Result<(), EngineError> {
        use layout::*;
        let words = self
            .read(&[(&self.b.status, (STATUS_WORDS * 4) as u64)])?
            .remove(0);
        let w: Vec<u32> = words
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect();
        let raised = |code: usize| w[4 * code] > 0;
        let at = |code: usize| {
            (
                w[4 * code + 1] as usize,
                w[4 * code + 2] as u64,
                w[4 * code + 3] as usize,
            )
        };
        for code in [
            FAULT_NON_FINITE,
            FAULT_COINCIDENT,
            FAULT_DEEP_OVERLAP,
            FAULT_OVERFLOW,
            FAULT_LIST_OVERFLOW,
        ] {
            if !raised(code) {
                continue;
            }
            let (i, step, other) = at(code);
            let (k, local) = self.e.locate(i);
            let scene = self.e.scenes[k].name.clone();
            self.queue
                .write_buffer(&self.b.status, 0, &buffers::status_reset());
            return Err(match code {
                FAULT_NON_FINITE => EngineError::NonFinite {
                    scene,
                    step,
                    particle: local,
                },
                FAULT_COINCIDENT => EngineError::Coincident {
                    scene,
                    step,
                    i: local,
                    j: local + other - i,
                },
                FAULT_DEEP_OVERLAP => {
                    let st = self.state()?;
                    let d = st.pos[i].distance(st.pos[other]);
                    let fraction = (self.e.radius[i] + self.e.radius[other] - d)
                        / self.e.radius[i].min(self.e.radius[other]);
                    EngineError::DeepOverlap {
                        scene,
                        step,
                        i: local,
                        j: local + other - i,
                        fraction,
                    }
                }
                FAULT_LIST_OVERFLOW => EngineError::ListOverflow {
                    scene,
                    step,
                    particle: local,
                    candidates: other,
                    listed: MAX_LISTED,
                    skin: self.e.skin[k],
                },
                _ => EngineError::SlotOverflow {
                    scene,
                    step,
                    particle: local,
                    contacts: other,
                    slots: self.e.max_slots,
                },
            });
        }
        Ok(())
    }

    /// Run only the binning stages at the current positions and read every stage's output.
    pub fn bin_for_test(&mut self) -> Result<GridReadback, EngineError> {
        let n = self.e.len() as u64;
        let cells = self.e.total_cells() as u64;
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.k.cell_ids.dispatch(&mut pass, 0, self.step);
        }
        self.queue.submit([enc.finish()]);
        let counts = self.read(&[(&self.b.counts, cells * 4)])?.remove(0);
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.k.prefix_sum.dispatch(&mut pass, 0, self.step);
            self.k.scatter.dispatch(&mut pass, 0, self.step);
        }
        self.queue.submit([enc.finish()]);
        let r = self.read(&[
            (&self.b.cell_of, n * 4),
            (&self.b.starts, (cells + 1) * 4),
            (&self.b.sorted, n * 4),
        ])?;
        let words = |b: &[u8]| {
            b.chunks_exact(4)
                .map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes")))
                .collect::<Vec<u32>>()
        };
        Ok(GridReadback {
            cell_of: words(&r[0]),
            counts: words(&counts),
            starts: words(&r[1]),
            sorted: words(&r[2]),
        })
    }
}

impl Engine for GpuEngine {
    fn label(&self) -> String {
        self.label.clone()
    }
    fn ensemble(&self) -> &Ensemble {
        &self.e
    }
    fn step_count(&self) -> u64 {
        self.step
    }

    fn advance(&mut self, steps: u64) -> Result<(), EngineError> {
        let mut done = 0;
        while done < steps {
            let chunk = (steps - done).min(STEPS_PER_SUBMIT);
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
        let n = self.e.len() as u64;
        let b = &self.b;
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
        let (gravity_origin, gravity_budget) = if self.e.uses_gravity_budget() {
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
        let acc = buffers::decode_vec4s(&r[3]);
        let mut slots = buffers::decode_slots(self.precision, &r[4]);
        slots.truncate(self.e.len() * self.e.max_slots);
        Ok(EngineState {
            step: self.step,
            pos: buffers::decode_vec4s(&r[0]),
            vel: buffers::decode_vec4s(&r[1]),
            spin: buffers::decode_vec4s(&r[2]),
            acc: acc.iter().step_by(2).copied().collect(),
            spin_acc: acc.iter().skip(1).step_by(2).copied().collect(),
            slots,
            dissipated: r[5]
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                .collect(),
            peak_overlap: r[6]
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")) as f64)
                .collect(),
            overflow: r[7]
                .chunks_exact(4)
                .map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes")))
                .collect(),
            gravity_origin,
            gravity_budget,
        })
    }

    fn set_state(&mut self, state: &EngineState) -> Result<(), EngineError> {
        state.check_shape(&self.e)?;
        self.e.check_block_boundary(state.step)?;
        self.start_from(state, false)
    }

    fn set_velocities(&mut self, vel: &[DVec3]) -> Result<(), EngineError> {
        let v: Vec<DVec3> = vel
            .iter()
            .enumerate()
            .map(|(i, v)| {
                if self.e.inv_mass[i] > 0.0 {
                    *v
                } else {
                    DVec3::ZERO
                }
            })
            .collect();
        self.queue.write_buffer(&self.b.vel, 0, &buffers::vec4s(&v));
        if let Some(reset) = &self.k.gravity_budget_reset {
            let mut enc = self.device.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                reset.dispatch(&mut pass, 0, self.step);
            }
            self.queue.submit([enc.finish()]);
        }
        Ok(())
    }

    fn reset_peaks(&mut self) -> Result<(), EngineError> {
        self.queue
            .write_buffer(&self.b.peak, 0, &vec![0u8; self.e.len() * 4]);
        Ok(())
    }

    /// The dispatch design's rebuilds (the scene-loop design sweeps whole scenes, no lists).
    fn list_rebuilds(&self) -> Option<u64> {
        if !self.uses_lists || self.design == Design::SceneLoop {
            return None;
        }
        let words = self.read(&[(&self.b.rebuilds, 4)]).ok()?;
        let w: [u8; 4] = words[0][..4].try_into().ok()?;
        Some(u32::from_le_bytes(w) as u64)
    }
}
