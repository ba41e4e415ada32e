//! The bench report as Markdown tables (what docs/PERFORMANCE.md quotes).

use super::{per_core, Report, GRAVITY_TOLERANCE};

/// The report as Markdown tables (what docs/PERFORMANCE.md quotes).
pub fn markdown(r: &Report) -> String {
    let mut s = format!(
        "Machine: {}\n\nAdapters: {}\n\n",
        r.machine,
        if r.adapters.is_empty() {
            "none".into()
        } else {
            r.adapters.join("; ")
        }
    );
    s += "| engine | case | particles | ms/step (median) | steps/s | particle-steps/s | pair interactions/s | dispatches/step | host us/step | list rebuilds per scene-step |\n|---|---|---|---|---|---|---|---|---|---|\n";
    for x in &r.throughput {
        s += &format!(
            "| {} | {} | {} | {:.3} | {:.1} | {:.3e} | {:.3e} | {} | {} | {} |\n",
            x.engine,
            x.case,
            x.particles,
            1e3 * x.seconds_per_step,
            x.steps_per_second,
            x.particle_steps_per_second,
            x.pair_interactions_per_second,
            x.dispatches_per_step
                .map(|d| format!("{d:.2}"))
                .unwrap_or("-".into()),
            x.host_record_seconds_per_step
                .map(|h| format!("{:.1}", 1e6 * h))
                .unwrap_or("-".into()),
            x.list_rebuilds_per_scene_step
                .map(|r| format!("{r:.3}"))
                .unwrap_or("-".into())
        );
    }
    s += "\nGPU time per kernel (us per step, timestamp queries, each kernel in its own pass):\n\n";
    for x in r
        .throughput
        .iter()
        .filter(|x| x.kernel_seconds_per_step.is_some())
    {
        let k = x.kernel_seconds_per_step.as_ref().expect("filtered");
        let parts: Vec<String> = k
            .iter()
            .map(|(n, t)| format!("{n} {:.0}", 1e6 * t))
            .collect();
        s += &format!("- {} / {}: {}\n", x.engine, x.case, parts.join(", "));
    }
    s += "\nProjected wall time for the 12 P16 runs (1.032e8 steps of a 12-scene ensemble):\n\n";
    for (e, h) in &r.p16_projection_hours {
        s += &format!("- {e}: {h:.1} h\n");
    }
    s += &cycles_markdown(&r.p16_cycles, &r.p16_cycle_projection_hours);
    s += &per_core_markdown(&r.cpu_per_core);
    s += &tree_markdown(&r.tree);
    s += &size_range_markdown(&r.size_range);
    if let Some(large) = &r.large_pile {
        s += &large_pile_markdown(large);
    }
    s += "\n| lever | engine | steps/s | max position error (m) | energy audit error | shell count change | steps per list rebuild | gravity evaluations per step | realised gravity error / tolerance |\n|---|---|---|---|---|---|---|---|---|\n";
    let opt =
        |v: Option<f64>, digits: usize| v.map(|x| format!("{x:.digits$}")).unwrap_or("-".into());
    for l in &r.speed_vs_error {
        s += &format!(
            "| {} | {} | {:.1} | {:.3e} | {:.2e} | {} | {} | {} | {} |\n",
            l.lever,
            l.engine,
            l.steps_per_second,
            l.max_position_error,
            l.energy_audit_error,
            l.shell_count_change,
            opt(l.steps_per_list_rebuild, 0),
            opt(l.gravity_evaluations_per_step, 3),
            opt(l.gravity_error_over_tolerance, 2)
        );
    }
    s
}

/// The P16 cycles with a gravity tolerance and the twelve runs projected from them.
pub fn cycles_markdown(
    cycles: &[super::cycles::CycleRow],
    projection: &[(String, f64, f64)],
) -> String {
    let mut s = String::new();
    let tolerance = cycles.first().map_or(GRAVITY_TOLERANCE, |c| c.tolerance);
    s += &format!("\nP16 cycles with gravity.tolerance {tolerance:e} (the bench's P16 pile, one shake; without friction as P16's runs 1-6, with mu_s 0.7 and mu_r 0.1 as runs 7-12):\n\n| engine | friction (mu_s, mu_r) | amplitude (% v_esc) | steps | gravity evaluations per step | ms/step | exact ms/step | speed-up | how |\n|---|---|---|---|---|---|---|---|---|\n");
    for c in cycles {
        s += &format!(
            "| {} | {}, {} | {:.2} | {} | {:.4} | {:.3} | {:.3} | {:.1}x | {} |\n",
            c.engine,
            c.mu_s,
            c.mu_r,
            c.amplitude_percent,
            c.steps,
            c.gravity_evaluations_per_step,
            1e3 * c.seconds_per_step,
            1e3 * c.exact_seconds_per_step,
            c.exact_seconds_per_step / c.seconds_per_step,
            c.method
        );
    }
    s += "\nProjected wall time for the 12 P16 runs from these cycles (each run at the mean of its kind of pile's two amplitudes' step cost):\n\n";
    for (e, tol, exact) in projection {
        let with_friction = cycles.iter().any(|c| c.engine == *e && c.mu_s > 0.0);
        let kinds = if with_friction {
            ""
        } else {
            " (from the frictionless piles alone)"
        };
        s += &format!(
            "- {e}: {tol:.1} h with the tolerance, {exact:.1} h exact ({:.1}x){kinds}\n",
            exact / tol
        );
    }
    s
}

/// The per-core table; the peers' figures come from the scripts in benches/, run beside it.
pub fn per_core_markdown(rows: &[per_core::PerCoreRow]) -> String {
    let mut s = String::from(
        "\nCPU engine on one thread and on all (P16 aggregate; compare with benches/lammps_contacts.sh and benches/rebound_gravity.py run beside it):\n\n| case | threads | steps | us/step wall | us/step CPU | pair interactions per CPU second |\n|---|---|---|---|---|---|\n",
    );
    for x in rows {
        s += &format!(
            "| {} | {} | {} | {:.1} | {:.1} | {} |\n",
            x.case,
            x.threads,
            x.steps,
            1e6 * x.wall_seconds_per_step,
            1e6 * x.cpu_seconds_per_step,
            x.pair_interactions_per_cpu_second
                .map(|p| format!("{p:.3e}"))
                .unwrap_or("-".into())
        );
    }
    s
}

/// The size-range table: the grid's search cost per step against equal sizes.
pub fn size_range_markdown(rows: &[super::size_range::SizeRangeRow]) -> String {
    let mut s = String::from(
        "\nContact search across a range of radii (20,000 spheres of 10 m and 10 m x ratio, equal solid volume per size, packing fraction 0.2, grid and search every step; the GPU engine with f64 forces):\n\n| engine | size ratio | small : large | ms/step | against 1:1 |\n|---|---|---|---|---|\n",
    );
    for x in rows {
        let base = rows
            .iter()
            .find(|b| b.engine == x.engine)
            .map(|b| b.seconds_per_step);
        s += &format!(
            "| {} | {} | {} : {} | {:.1} | {:.1}x |\n",
            x.engine,
            x.ratio,
            x.small,
            x.large,
            1e3 * x.seconds_per_step,
            base.map_or(f64::NAN, |b| x.seconds_per_step / b)
        );
    }
    s
}

/// The tree table: error against the direct sum and cost beside it, per engine, N and theta.
pub fn tree_markdown(rows: &[super::tree::TreeRow]) -> String {
    let mut s = String::from(
        "\nTree gravity (quadrupole cells; error over the rms acceleration, against the exact sum at the same positions; the GPU engine's f64 tree gives the CPU's bits; compare with benches/rebound_tree.py run beside it):\n\n| engine | N | theta | rms error | max error | tree ms/step | direct ms/step | direct / tree |\n|---|---|---|---|---|---|---|---|\n",
    );
    for x in rows {
        // The direct sum not timed (the GPU's at 10^5, and at 10^4 with --quick): a dash.
        let (direct, ratio) = if x.direct_seconds.is_nan() {
            ("-".to_string(), "-".to_string())
        } else {
            (
                format!("{:.2}", 1e3 * x.direct_seconds),
                format!("{:.1}x", x.direct_seconds / x.tree_seconds),
            )
        };
        s += &format!(
            "| {} | {} | {} | {:.2e} | {:.2e} | {:.2} | {direct} | {ratio} |\n",
            x.engine,
            x.particles,
            x.theta,
            x.rms_error,
            x.max_error,
            1e3 * x.tree_seconds,
        );
    }
    s
}

/// The 10^5-particle pile's step with its tolerance beside the direct sum's.
pub fn large_pile_markdown(x: &super::large_pile::LargePileRow) -> String {
    format!(
        "\nA shipped 10^5-particle pile ({}, CPU engine, all threads): {} particles, {} contacts; tree gravity at theta {} chosen by gravity.tolerance {:e}; ready to step {:.1} s after reading the scene.\n\n| case | steps | gravity evaluations | ms/step | against the direct sum |\n|---|---|---|---|---|\n| tree, tolerance {:e}, amortised over a settle | {} | {} | {:.1} | {:.0}x faster |\n| exact direct sum every step | 1 | 1 | {:.0} | 1x |\n",
        x.scene,
        x.particles,
        x.contacts,
        x.theta,
        x.tolerance,
        x.start_seconds,
        x.tolerance,
        x.settle_steps,
        x.evaluations,
        1e3 * x.seconds_per_step,
        x.direct_seconds_per_step / x.seconds_per_step,
        1e3 * x.direct_seconds_per_step,
    )
}
