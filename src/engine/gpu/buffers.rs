//! The GPU engine's buffers, and moving an EngineState in and out of them.

use super::layout::{self, f64_bytes, u32_bytes, CONTACT_VEC4, SLOT_VEC4, STATUS_WORDS};
use super::Precision;
use crate::engine::gravity_budget::{BudgetConstants, SceneBudget};
use crate::engine::{EngineState, Ensemble, Slot, NO_PARTNER};
use crate::physics::pair::History;
use glam::DVec3;
use wgpu::util::DeviceExt;

pub struct Buffers {
    pub pos: wgpu::Buffer,
    pub vel: wgpu::Buffer,
    pub spin: wgpu::Buffer,
    /// (acc, spin_acc) per particle, vec4<f64>.
    pub acc: wgpu::Buffer,
    pub half_step: wgpu::Buffer,
    pub pred: wgpu::Buffer,
    pub body: wgpu::Buffer,
    pub body_scene: wgpu::Buffer,
    pub scene_u: wgpu::Buffer,
    pub scene_f: wgpu::Buffer,
    pub cell_of: wgpu::Buffer,
    pub counts: wgpu::Buffer,
    pub starts: wgpu::Buffer,
    pub cursor: wgpu::Buffer,
    pub sorted: wgpu::Buffer,
    pub grav: wgpu::Buffer,
    /// Split gravity's chunk sums (gravity.split x N vec4<real>; 4 bytes when unsplit).
    pub grav_partial: wgpu::Buffer,
    /// Contact histories, ping-pong: after step s the current ones are in `slots[s % 2]`.
    pub slots: [wgpu::Buffer; 2],
    /// Where each particle's slots start (n + 1 u32, `Ensemble::slot_start`); its Verlet list
    /// starts at LIST_PER_SLOT times that plus LIST_EXTRA per particle before it.
    pub slot_start: wgpu::Buffer,
    pub contact_out: wgpu::Buffer,
    pub dissipated: wgpu::Buffer,
    pub peak: wgpu::Buffer,
    pub overflow: wgpu::Buffer,
    pub status: wgpu::Buffer,
    /// Verlet lists: per scene the step whose contacts rebuild them (u32), per particle the
    /// position they were built at, `Ensemble::list_capacity` candidate ids (at
    /// `Ensemble::list_start`) and how many are in use.
    pub rebuild_at: wgpu::Buffer,
    pub built_at: wgpu::Buffer,
    pub listed: wgpu::Buffer,
    pub listed_len: wgpu::Buffer,
    /// Scene-list rebuilds so far (one atomic u32).
    pub rebuilds: wgpu::Buffer,
    /// Gravity budget: per particle where its scene's last evaluation saw it (vec4<f64>), per
    /// scene the step whose evaluation kick_drift asks for (u32) and the budget state
    /// (BUDGET_STRIDE f64). A word each where no scene has a tolerance.
    pub grav_origin: wgpu::Buffer,
    /// Per particle at its scene's last evaluation: (|a_new - a_held|^2, squared displacement).
    pub grav_change: wgpu::Buffer,
    pub refresh_at: wgpu::Buffer,
    pub grav_budget: wgpu::Buffer,
    /// A linear hold (`gravity.hold`): per particle the evaluation before the last (vec4<real>)
    /// and where it saw the particle (vec4<f64>). A word each where no scene extrapolates.
    pub grav_prev: wgpu::Buffer,
    pub grav_origin_prev: wgpu::Buffer,
    /// Tree gravity (tree_build.wgsl; one element each without a tree scene): per scene its
    /// bounding cube and cell count, per particle the sort entries (ping-pong), levels, cells
    /// before it and its leaf, the cells, and the plan's indirect workgroup counts.
    pub tree_box: wgpu::Buffer,
    pub tree_sort: [wgpu::Buffer; 2],
    pub tree_level: wgpu::Buffer,
    pub tree_before: wgpu::Buffer,
    pub scene_cells: wgpu::Buffer,
    pub tree_cell_u: wgpu::Buffer,
    pub tree_cell_f: wgpu::Buffer,
    pub tree_leaf_of: wgpu::Buffer,
    pub tree_dispatch: wgpu::Buffer,
    /// Where each particle was when its scene's kept tree cells were last built (one element
    /// when no scene keeps them).
    pub tree_origin: wgpu::Buffer,
    /// One persistent readback buffer big enough for the whole state.
    pub staging: wgpu::Buffer,
}

const VEC4_F64: u64 = 32;

/// Sizes are exact: kernels take particle counts from `arrayLength`.
fn storage(device: &wgpu::Device, label: &str, size: u64) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size.max(4),
        usage: wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_DST
            | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    })
}

fn init(device: &wgpu::Device, label: &str, bytes: &[u8]) -> wgpu::Buffer {
    let mut padded = bytes.to_vec();
    padded.resize(bytes.len().max(4), 0);
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: &padded,
        usage: wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_DST
            | wgpu::BufferUsages::COPY_SRC,
    })
}

pub fn vec4s(v: &[DVec3]) -> Vec<u8> {
    f64_bytes(v.iter().flat_map(|x| [x.x, x.y, x.z, 0.0]))
}

/// Initial status words: zero counts, "no particle" and "no step" for the atomicMins.
pub fn status_reset() -> Vec<u8> {
    u32_bytes((0..STATUS_WORDS).map(|w| {
        if w % 4 == 1 || w % 4 == 2 {
            u32::MAX
        } else {
            0
        }
    }))
}

impl Buffers {
    /// The buffer a shader binds under `name` (its WGSL declaration's name). The slots are
    /// ping-pong: bind group `parity` reads `slots[parity]` (as `slots_in`) and writes
    /// `slots[1 - parity]` (`slots_out`); the scene loop binds both.
    pub fn bound(&self, name: &str, parity: usize) -> Option<&wgpu::Buffer> {
        Some(match name {
            "pos" => &self.pos,
            "vel" => &self.vel,
            "spin" => &self.spin,
            "acc" => &self.acc,
            "half_step" => &self.half_step,
            "pred" => &self.pred,
            "body" => &self.body,
            "body_scene" => &self.body_scene,
            "scene_u" => &self.scene_u,
            "scene_f" => &self.scene_f,
            "cell_of" => &self.cell_of,
            "counts" => &self.counts,
            "starts" => &self.starts,
            "cursor" => &self.cursor,
            "sorted" => &self.sorted,
            "grav" => &self.grav,
            "partial" => &self.grav_partial,
            "slots" | "slots_in" => &self.slots[parity],
            "slots_out" => &self.slots[1 - parity],
            "slots_a" => &self.slots[0],
            "slots_b" => &self.slots[1],
            "slot_start" => &self.slot_start,
            "contact_out" => &self.contact_out,
            "dissipated" => &self.dissipated,
            "peak" => &self.peak,
            "overflow" => &self.overflow,
            "status" => &self.status,
            "rebuild_at" => &self.rebuild_at,
            "built_at" => &self.built_at,
            "listed" => &self.listed,
            "listed_len" => &self.listed_len,
            "rebuilds" => &self.rebuilds,
            "grav_origin" => &self.grav_origin,
            "grav_change" => &self.grav_change,
            "refresh_at" => &self.refresh_at,
            "grav_budget" => &self.grav_budget,
            "grav_prev" => &self.grav_prev,
            "grav_origin_prev" => &self.grav_origin_prev,
            "tree_box" => &self.tree_box,
            "tree_in" => &self.tree_sort[parity],
            "tree_out" => &self.tree_sort[1 - parity],
            "tree_level" => &self.tree_level,
            "tree_before" => &self.tree_before,
            "scene_cells" => &self.scene_cells,
            "tree_cell_u" => &self.tree_cell_u,
            "tree_cell_f" => &self.tree_cell_f,
            "tree_leaf_of" => &self.tree_leaf_of,
            "tree_dispatch" => &self.tree_dispatch,
            "tree_origin" => &self.tree_origin,
            _ => return None,
        })
    }

    /// Bytes of one contact-slot buffer, the largest storage buffer (two are made); one slot
    /// where no scene has contacts (a binding is never smaller than its type).
    pub fn slot_bytes(e: &Ensemble, p: Precision) -> u64 {
        (e.total_slots().max(1) * SLOT_VEC4) as u64 * 4 * p.bytes() as u64
    }

    /// Bytes of the readback staging buffer: the whole state, or the grid for the tests.
    pub fn staging_bytes(e: &Ensemble, p: Precision) -> u64 {
        let n = e.len() as u64;
        let budget = e.uses_gravity_budget() as u64;
        let linear = e.uses_linear_hold() as u64;
        let kept = e.uses_kept_tree_cells() as u64;
        let state_bytes = 3 * n * VEC4_F64
            + budget * (n * VEC4_F64 + (e.scenes.len() * layout::BUDGET_STRIDE * 8) as u64)
            + linear * n * VEC4_F64
            + kept * n * VEC4_F64
            + 2 * n * VEC4_F64
            + Self::slot_bytes(e, p)
            + n * 8
            + n * 4
            + n * 4
            + STATUS_WORDS as u64 * 4;
        let cells = e.total_cells() as u64;
        state_bytes.max((cells + 1) * 4 * 3 + n * 8).max(64)
    }

    pub fn new(device: &wgpu::Device, e: &Ensemble, p: Precision) -> Buffers {
        let n = e.len() as u64;
        let r = p.bytes() as u64;
        let cells = e.total_cells() as u64;
        let slots_len = Self::slot_bytes(e, p);
        let budget = e.uses_gravity_budget() as u64;
        let linear = e.uses_linear_hold() as u64;
        let trees = e.uses_tree();
        // Particles and scenes the tree buffers hold (one of each without a tree scene).
        let (tn, ts) = if trees {
            (n, e.scenes.len() as u64)
        } else {
            (1, 1)
        };
        let tree_cells = if trees {
            (0..e.scenes.len())
                .map(|k| layout::tree_cell_capacity(e.scene_range(k).len()) as u64)
                .sum()
        } else {
            1
        };
        Buffers {
            tree_box: storage(device, "tree_box", ts * VEC4_F64),
            tree_sort: [
                storage(device, "tree_sort_a", tn * 16),
                storage(device, "tree_sort_b", tn * 16),
            ],
            tree_level: storage(device, "tree_level", tn * 16),
            tree_before: storage(device, "tree_before", tn * 4),
            scene_cells: storage(device, "scene_cells", ts * 4),
            tree_cell_u: storage(device, "tree_cell_u", tree_cells * 16),
            tree_cell_f: storage(
                device,
                "tree_cell_f",
                tree_cells * layout::TREE_CELL_F as u64 * 8,
            ),
            tree_leaf_of: storage(device, "tree_leaf_of", tn * 4),
            tree_dispatch: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("tree_dispatch"),
                size: 24,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::INDIRECT,
                mapped_at_creation: false,
            }),
            pos: storage(device, "pos", n * VEC4_F64),
            vel: storage(device, "vel", n * VEC4_F64),
            spin: storage(device, "spin", n * VEC4_F64),
            acc: storage(device, "acc", 2 * n * VEC4_F64),
            half_step: storage(device, "half_step", 2 * n * VEC4_F64),
            pred: storage(device, "pred", 3 * n * 4 * r),
            body: init(device, "body", &f64_bytes(layout::body(e))),
            body_scene: init(device, "body_scene", &u32_bytes(e.scene_of.iter().copied())),
            scene_u: init(device, "scene_u", &u32_bytes(layout::scene_u(e))),
            scene_f: init(
                device,
                "scene_f",
                &f64_bytes(layout::scene_f(e, &e.initial_state().pos)),
            ),
            cell_of: storage(device, "cell_of", n * 4),
            counts: storage(device, "counts", cells * 4),
            starts: storage(device, "starts", (cells + 1) * 4),
            cursor: storage(device, "cursor", cells * 4),
            sorted: storage(device, "sorted", n * 4),
            grav: storage(device, "grav", n * 4 * r),
            grav_partial: storage(
                device,
                "grav_partial",
                if e.gravity_split > 1 {
                    e.gravity_split as u64 * n * 4 * r
                } else {
                    0
                },
            ),
            slots: [
                storage(device, "slots_a", slots_len),
                storage(device, "slots_b", slots_len),
            ],
            contact_out: storage(device, "contact_out", n * CONTACT_VEC4 as u64 * 4 * r),
            dissipated: storage(device, "dissipated", n * 8),
            peak: storage(device, "peak", n * 4),
            overflow: storage(device, "overflow", n * 4),
            status: init(device, "status", &status_reset()),
            rebuild_at: storage(device, "rebuild_at", e.scenes.len() as u64 * 4),
            built_at: storage(device, "built_at", n * VEC4_F64),
            listed: storage(device, "listed", e.list_start(e.len()) as u64 * 4),
            slot_start: init(
                device,
                "slot_start",
                &u32_bytes(e.slot_start.iter().map(|&s| s as u32)),
            ),
            listed_len: storage(device, "listed_len", n * 4),
            rebuilds: storage(device, "rebuilds", 4),
            // Unused, they still hold one element: a binding is never smaller than its type.
            grav_origin: storage(device, "grav_origin", (budget * n).max(1) * VEC4_F64),
            grav_change: storage(device, "grav_change", (budget * n).max(1) * 16),
            refresh_at: storage(device, "refresh_at", budget * e.scenes.len() as u64 * 4),
            grav_budget: storage(
                device,
                "grav_budget",
                (budget * e.scenes.len() as u64).max(1) * (layout::BUDGET_STRIDE * 8) as u64,
            ),
            grav_prev: storage(device, "grav_prev", (linear * n).max(1) * 4 * r),
            grav_origin_prev: storage(device, "grav_origin_prev", (linear * n).max(1) * VEC4_F64),
            tree_origin: storage(
                device,
                "tree_origin",
                (e.uses_kept_tree_cells() as u64 * n).max(1) * VEC4_F64,
            ),
            staging: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("staging"),
                size: Self::staging_bytes(e, p),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
        }
    }

    /// Upload a complete state; its slots go to `slots[state.step % 2]`.
    pub fn upload(&self, queue: &wgpu::Queue, e: &Ensemble, p: Precision, st: &EngineState) {
        queue.write_buffer(&self.pos, 0, &vec4s(&st.pos));
        queue.write_buffer(&self.vel, 0, &vec4s(&st.vel));
        queue.write_buffer(&self.spin, 0, &vec4s(&st.spin));
        let acc: Vec<DVec3> = st
            .acc
            .iter()
            .zip(&st.spin_acc)
            .flat_map(|(a, w)| [*a, *w])
            .collect();
        queue.write_buffer(&self.acc, 0, &vec4s(&acc));
        queue.write_buffer(
            &self.slots[(st.step % 2) as usize],
            0,
            &encode_slots(p, &st.slots),
        );
        queue.write_buffer(
            &self.dissipated,
            0,
            &f64_bytes(st.dissipated.iter().copied()),
        );
        queue.write_buffer(
            &self.peak,
            0,
            &st.peak_overlap
                .iter()
                .flat_map(|v| (*v as f32).to_le_bytes())
                .collect::<Vec<u8>>(),
        );
        queue.write_buffer(&self.overflow, 0, &u32_bytes(st.overflow.iter().copied()));
        queue.write_buffer(&self.status, 0, &status_reset());
        queue.write_buffer(&self.scene_f, 0, &f64_bytes(layout::scene_f(e, &st.pos)));
        if e.uses_gravity_budget() {
            queue.write_buffer(&self.grav_origin, 0, &vec4s(&st.gravity_origin));
            self.upload_gravity_budget(queue, e, st);
        }
        if e.uses_linear_hold() {
            queue.write_buffer(&self.grav_origin_prev, 0, &vec4s(&st.gravity_origin_prev));
        }
        if e.uses_kept_tree_cells() {
            queue.write_buffer(&self.tree_origin, 0, &vec4s(&st.tree_origin));
        }
    }

    /// Each scene's budget state from `st` (the due step is derived from the last evaluation).
    pub fn upload_gravity_budget(&self, queue: &wgpu::Queue, e: &Ensemble, st: &EngineState) {
        self.upload_budgets(queue, e, &st.gravity_budget);
    }

    /// Each scene's budget state (`budgets` in scene order).
    pub fn upload_budgets(&self, queue: &wgpu::Queue, e: &Ensemble, budgets: &[SceneBudget]) {
        let words = (0..e.scenes.len()).flat_map(|k| {
            let b = budgets[k];
            let most = BudgetConstants::of(e, k).map_or(0, |c| c.max_interval);
            [
                b.limit2,
                (b.last + most) as f64,
                b.last as f64,
                b.evaluations as f64,
                b.floor2,
                b.worst2,
                b.prev as f64,
                b.since_void as f64,
            ]
        });
        queue.write_buffer(&self.grav_budget, 0, &f64_bytes(words));
    }

    /// Make the coming gravity dispatch at `step` evaluate every scene with a budget.
    pub fn request_gravity_refresh(&self, queue: &wgpu::Queue, e: &Ensemble, step: u64) {
        self.request_gravity_refresh_of(queue, e, step, |_| true);
    }

    /// The same for the scenes `which` takes alone (the others' flags name no step).
    pub fn request_gravity_refresh_of(
        &self,
        queue: &wgpu::Queue,
        e: &Ensemble,
        step: u64,
        which: impl Fn(usize) -> bool,
    ) {
        if e.uses_gravity_budget() {
            let at = (0..e.scenes.len()).map(|k| if which(k) { step as u32 } else { u32::MAX });
            queue.write_buffer(&self.refresh_at, 0, &u32_bytes(at));
        }
    }

    /// Make the contacts of `step` rebuild every scene's Verlet lists (after a state upload the
    /// lists belong to other positions).
    pub fn request_list_rebuild(&self, queue: &wgpu::Queue, e: &Ensemble, step: u64) {
        let at = vec![step as u32; e.scenes.len()];
        queue.write_buffer(&self.rebuild_at, 0, &u32_bytes(at));
    }

    /// The predicted state the first force evaluation reads: the state itself.
    pub fn upload_prediction_at_rest(&self, queue: &wgpu::Queue, p: Precision, st: &EngineState) {
        let mut bytes = Vec::with_capacity(st.vel.len() * 12 * p.bytes());
        for i in 0..st.vel.len() {
            for v in [st.vel[i], st.spin[i], st.spin[i]] {
                for c in [v.x, v.y, v.z, 0.0] {
                    p.push(&mut bytes, c);
                }
            }
        }
        queue.write_buffer(&self.pred, 0, &bytes);
        queue.write_buffer(
            &self.half_step,
            0,
            &vec4s(
                &st.vel
                    .iter()
                    .zip(&st.spin)
                    .flat_map(|(v, w)| [*v, *w])
                    .collect::<Vec<_>>(),
            ),
        );
    }
}

pub fn encode_slots(p: Precision, slots: &[Slot]) -> Vec<u8> {
    let mut out = Vec::with_capacity(slots.len() * SLOT_VEC4 * 4 * p.bytes());
    for s in slots {
        let h = &s.history;
        let partner = if s.partner == NO_PARTNER {
            -1.0
        } else {
            s.partner as f64
        };
        for c in [
            h.s.x,
            h.s.y,
            h.s.z,
            partner,
            h.n_old.x,
            h.n_old.y,
            h.n_old.z,
            h.theta_t,
            h.theta_r.x,
            h.theta_r.y,
            h.theta_r.z,
            0.0,
        ] {
            p.push(&mut out, c);
        }
    }
    out
}

pub fn decode_slots(p: Precision, bytes: &[u8]) -> Vec<Slot> {
    p.decode(bytes)
        .chunks_exact(SLOT_VEC4 * 4)
        .map(|w| {
            if w[3] < 0.0 {
                Slot::EMPTY
            } else {
                Slot {
                    partner: w[3] as u32,
                    history: History {
                        s: DVec3::new(w[0], w[1], w[2]),
                        n_old: DVec3::new(w[4], w[5], w[6]),
                        theta_r: DVec3::new(w[8], w[9], w[10]),
                        theta_t: w[7],
                    },
                }
            }
        })
        .collect()
}

/// The `acc` buffer's pairs per particle: (linear, angular) accelerations.
pub fn decode_accelerations(bytes: &[u8]) -> (Vec<DVec3>, Vec<DVec3>) {
    let both = decode_vec4s(bytes);
    (
        both.iter().step_by(2).copied().collect(),
        both.iter().skip(1).step_by(2).copied().collect(),
    )
}

pub fn decode_vec4s(bytes: &[u8]) -> Vec<DVec3> {
    let words: Vec<f64> = bytemuck::pod_collect_to_vec(bytes);
    words
        .chunks_exact(4)
        .map(|w| DVec3::new(w[0], w[1], w[2]))
        .collect()
}

/// Budget state words (BUDGET_STRIDE f64 per scene) back into per-scene budgets.
pub fn decode_gravity_budget(bytes: &[u8]) -> Vec<SceneBudget> {
    let words: Vec<f64> = bytemuck::pod_collect_to_vec(bytes);
    words
        .chunks_exact(layout::BUDGET_STRIDE)
        .map(|w| SceneBudget {
            limit2: w[layout::B_LIMIT2],
            floor2: w[layout::B_FLOOR2],
            worst2: w[layout::B_WORST2],
            last: w[layout::B_LAST] as u64,
            evaluations: w[layout::B_EVALUATIONS] as u64,
            prev: w[layout::B_PREV] as u64,
            since_void: w[layout::B_SINCE_VOID] as u64,
        })
        .collect()
}
