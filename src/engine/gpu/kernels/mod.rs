//! One struct per kernel entry point: its pipeline, its bind groups (built once) and its
//! workgroup arithmetic; one constructor per shader module. Bindings come from the shaders'
//! own declarations (module.rs), each bound to the buffer of its name (`Buffers::bound`).

mod module;

use super::buffers::Buffers;
use super::layout;
use super::shaders;
use super::Precision;
use crate::engine::Ensemble;
use crate::scene::GravityMethod;
use module::Module;

pub const WG: u32 = 64;

pub struct Kernel {
    pub pipeline: wgpu::ComputePipeline,
    /// One bind group, or two for kernels that read and write the ping-pong slots.
    pub groups: Vec<wgpu::BindGroup>,
    /// Workgroups per dispatch.
    pub workgroups: u32,
    /// Whether the kernel's module reads the step it completes as an immediate.
    pub takes_step: bool,
    /// A second immediate word after the step (the tree build's run width or level).
    pub arg: Option<u32>,
    /// Workgroup counts read from this buffer at this offset instead of `workgroups`.
    pub indirect: Option<(wgpu::Buffer, u64)>,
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
        match (self.takes_step, self.arg) {
            (true, Some(arg)) => {
                pass.set_immediates(0, bytemuck::cast_slice(&[step as u32, arg]));
            }
            (true, None) => pass.set_immediates(0, &(step as u32).to_le_bytes()),
            _ => {}
        }
        match &self.indirect {
            Some((buffer, offset)) => pass.dispatch_workgroups_indirect(buffer, *offset),
            None => pass.dispatch_workgroups(self.workgroups, 1, 1),
        }
    }

    /// This kernel's pipeline with only bind group `parity`, and `arg` as its second immediate
    /// word (read by the tree build; every step-reading module's layout has room for it).
    fn variant(&self, parity: usize, arg: u32) -> Kernel {
        Kernel {
            pipeline: self.pipeline.clone(),
            groups: vec![self.groups[parity].clone()],
            workgroups: self.workgroups,
            takes_step: self.takes_step,
            arg: Some(arg),
            indirect: self.indirect.clone(),
        }
    }

    /// This kernel with its workgroup count read from `buffer` at `offset` when it runs.
    fn indirect(mut self, buffer: &wgpu::Buffer, offset: u64) -> Kernel {
        self.indirect = Some((buffer.clone(), offset));
        self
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
    /// One workgroup per scene looping whole steps (the scene-loop design), where built.
    pub scene_loop: Option<Kernel>,
    /// With a tree scene: the tree's build and walk after the direct sum, in order
    /// (tree_plan.wgsl, tree_build.wgsl, tree_walk.wgsl).
    pub tree: Vec<(&'static str, Kernel)>,
}

/// Which optional parts of the contact law any scene of the ensemble needs.
pub struct ModelNeeds {
    pub contacts: bool,
    pub tangential: bool,
    pub rolling: bool,
    pub spring_rolling: bool,
    /// Some scene's grains are cohesive.
    pub cohesion: bool,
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
            cohesion: flags & super::layout::FLAG_COHESION != 0,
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
        for (_, k) in &self.tree {
            k.dispatch(pass, 0, step);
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
        let c = Constants::of(e, p);
        let pre = shaders::Prelude {
            precision: p,
            grid_dim: e.grid_dim,
            grid_levels: crate::engine::grid_levels::levels_per_scene(e),
            max_slots: e.max_slots as u32,
        };
        let per_particle = (e.len() as u32).div_ceil(WG);
        let per_scene = e.scenes.len() as u32;
        let scene_threads = per_scene.div_ceil(WG);

        let integ = Module::new(device, "integrate", shaders::INTEGRATE, pre, true);
        let fused = |impulse_between: f64| {
            let k = [c.fused.as_slice(), &[("IMPULSE_BETWEEN", impulse_between)]].concat();
            integ.kernel(b, "kick_kick_drift", &k, 1, per_particle)
        };
        let grid = Module::new(device, "grid", &[shaders::GRID], pre, true);
        let grav = Module::new(device, "gravity", shaders::GRAVITY_DIRECT, pre, true);
        let gravity_kernel =
            |entry: &str, workgroups: u32| grav.kernel(b, entry, &c.gravity, 1, workgroups);
        let split = e.gravity_split;
        let budget = e.uses_gravity_budget();
        // Step s+1 reads the slots of step s: bind group `parity` reads slots[parity].
        let cont = Module::new(device, "contacts", shaders::CONTACTS, pre, true);
        let scene_loop = scene_loop.then(|| {
            let m = Module::new(device, "scene_loop", shaders::SCENE_LOOP, pre, true);
            m.kernel(b, "main", &c.scene_loop, 1, per_scene)
        });
        Kernels {
            scene_loop,
            kick_drift: integ.kernel(b, "kick_drift", &c.drift, 1, per_particle),
            initial_accelerations: integ.kernel(
                b,
                "initial_accelerations",
                &c.integrate,
                1,
                per_particle,
            ),
            kick: integ.kernel(b, "kick", &c.integrate, 1, per_particle),
            kick_kick_drift: fused(0.0),
            kick_kick_drift_impulses: fused(1.0),
            gravity_impulse: integ.kernel(b, "gravity_impulse", &c.integrate, 1, per_particle),
            cell_ids: grid.kernel(b, "cell_ids", &c.wg, 1, per_particle),
            prefix_sum: grid.kernel(b, "prefix_sum", &c.wg, 1, per_scene),
            scatter: grid.kernel(b, "scatter", &c.wg, 1, per_particle),
            build_grid: grid.kernel(b, "build_grid", &c.wg, 1, per_scene),
            gravity: if split > 1 {
                gravity_kernel("partial_sums", (e.len() as u32 * split).div_ceil(WG))
            } else {
                gravity_kernel("main", per_particle)
            },
            gravity_budget: budget.then(|| gravity_kernel("budget", scene_threads)),
            gravity_budget_reset: budget.then(|| gravity_kernel("budget_reset", scene_threads)),
            gravity_combine: (split > 1).then(|| gravity_kernel("combine", per_particle)),
            contacts: cont.kernel(b, "main", &c.contacts, 2, per_particle),
            tree: tree_kernels(device, e, b, pre, &c),
        }
    }
}

/// Run widths the tree's sort merges at: 1, 2, 4, ... below the largest tree scene's size.
pub fn tree_merge_widths(e: &Ensemble) -> Vec<u32> {
    let largest = (0..e.scenes.len())
        .filter(|&k| matches!(e.scenes[k].gravity_method, GravityMethod::Tree(_)))
        .map(|k| e.scene_range(k).len())
        .max()
        .unwrap_or(0);
    (0..32)
        .map(|b| 1u32 << b)
        .take_while(|&w| (w as usize) < largest)
        .collect()
}

/// The tree's dispatches (none without a tree scene): plan, bounds, keys, one merge per run
/// width, levels, scan, cells, moments from the deepest level up, then the walk. All but the
/// plan take their workgroup counts from the plan (none at a step that holds gravity).
fn tree_kernels(
    device: &wgpu::Device,
    e: &Ensemble,
    b: &Buffers,
    pre: shaders::Prelude,
    c: &Constants,
) -> Vec<(&'static str, Kernel)> {
    if !e.uses_tree() {
        return Vec::new();
    }
    let widths = tree_merge_widths(e);
    // keys write tree_out, the merges ping-pong; the sorted keys end in tree_sort[done].
    let done = widths.len() % 2;
    let plan = Module::new(device, "tree_plan", shaders::TREE_PLAN, pre, true);
    let build = Module::new(device, "tree_build", shaders::TREE_BUILD, pre, true);
    let walk = Module::new(device, "gravity_tree", shaders::GRAVITY_TREE, pre, true);
    let args = &b.tree_dispatch;
    // A build stage whose workgroup count the plan writes at `offset` in tree_dispatch.
    let staged =
        |entry: &str, offset: u64| build.kernel(b, entry, &c.tree, 2, 0).indirect(args, offset);
    let per_position = |entry: &str| staged(entry, layout::TREE_PER_POSITION);
    let per_scene = |entry: &str| staged(entry, layout::TREE_PER_SCENE);
    let mut out = vec![
        ("tree_plan", plan.kernel(b, "plan", &c.tree_plan, 1, 1)),
        ("tree_bounds", per_scene("bounds").variant(0, 0)),
        // Parity 1: tree_out is tree_sort[0], the first merge's input.
        ("tree_keys", per_position("keys").variant(1, 0)),
    ];
    let merge = per_position("merge");
    for (m, &w) in widths.iter().enumerate() {
        out.push(("tree_merge", merge.variant(m % 2, w)));
    }
    out.push(("tree_levels", per_position("levels").variant(done, 0)));
    out.push(("tree_scan", per_scene("scan").variant(done, 0)));
    out.push(("tree_cells", per_position("cells").variant(done, 0)));
    let moments = per_position("moments");
    for level in (0..=crate::engine::tree::morton::BITS).rev() {
        out.push(("tree_moments", moments.variant(done, level)));
    }
    let walker = walk
        .kernel(b, "tree_walk", &c.gravity, 2, 0)
        .indirect(args, layout::TREE_PER_POSITION);
    out.push(("tree_walk", walker.variant(done, 0)));
    out
}

type Overrides = Vec<(&'static str, f64)>;

/// The override constants of each kernel family: what the ensemble needs compiled in.
struct Constants {
    wg: Overrides,
    integrate: Overrides,
    /// kick_drift: bins the new positions, or with Verlet lists checks how far they moved.
    drift: Overrides,
    /// kick_kick_drift, less IMPULSE_BETWEEN.
    fused: Overrides,
    gravity: Overrides,
    contacts: Overrides,
    scene_loop: Overrides,
    tree: Overrides,
    tree_plan: Overrides,
}

impl Constants {
    fn of(e: &Ensemble, p: Precision) -> Constants {
        let flag = |b: bool| if b { 1.0 } else { 0.0 };
        let wg = ("WG", WG as f64);
        let budget = ("BUDGET", flag(e.uses_gravity_budget()));
        let integrate = vec![
            wg,
            ("IMPULSES", flag(e.gravity_impulses())),
            ("INTERVAL", e.gravity_interval as f64),
            budget,
        ];
        let need = ModelNeeds::of(e);
        let lists = ("LISTS", flag(need.lists));
        let bin = ("BIN", flag(need.contacts && !need.lists));
        let contact_law = vec![
            wg,
            ("HAS_TANGENTIAL", flag(need.tangential)),
            ("HAS_ROLLING", flag(need.rolling)),
            ("HAS_SPRING_ROLLING", flag(need.spring_rolling)),
            ("HAS_COHESION", flag(need.cohesion)),
        ];
        let mut scene_loop = contact_law.clone();
        scene_loop[0] = ("WG", SCENE_LOOP_WG as f64);
        scene_loop.extend_from_slice(&integrate[1..3]);
        scene_loop.push(("MAX_SLOTS", e.max_slots as f64));
        Constants {
            wg: vec![wg],
            drift: vec![wg, bin, lists, budget],
            fused: [integrate.as_slice(), &[bin, lists]].concat(),
            integrate,
            gravity: vec![
                wg,
                ("RELATIVE", flag(p == Precision::F32)),
                ("SPLIT", e.gravity_split as f64),
                budget,
            ],
            contacts: [contact_law.as_slice(), &[lists]].concat(),
            scene_loop,
            tree: vec![wg, budget],
            tree_plan: vec![
                budget,
                ("PER_POSITION", (e.len() as u32).div_ceil(WG) as f64),
                ("SCENES", e.scenes.len() as f64),
            ],
        }
    }
}
