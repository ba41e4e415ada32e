// tree_plan.wgsl: before a gravity evaluation, one thread decides whether any tree scene
// evaluates at this step and writes the workgroup counts of the tree's dispatches (issued
// indirectly): all of them, or none, so a step that holds its gravity costs no tree work.

@group(0) @binding(0) var<storage, read> scene_f: array<f64>;
@group(0) @binding(1) var<storage, read> refresh_at: array<u32>;
// (per-position workgroups, 1, 1, per-scene workgroups, 1, 1).
@group(0) @binding(2) var<storage, read_write> tree_dispatch: array<u32>;

var<immediate> now: Now;

override BUDGET: bool = false;
override PER_POSITION: u32 = 1u;
override SCENES: u32 = 1u;

@compute @workgroup_size(1)
fn plan() {
    var any = false;
    for (var k = 0u; k < SCENES; k++) {
        any = any || tree_evaluates(k, now.step);
    }
    tree_dispatch[0] = select(0u, PER_POSITION, any);
    tree_dispatch[1] = 1u;
    tree_dispatch[2] = 1u;
    tree_dispatch[3] = select(0u, SCENES, any);
    tree_dispatch[4] = 1u;
    tree_dispatch[5] = 1u;
}
