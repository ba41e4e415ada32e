//! The throughput rows of `rubblepile bench`: gravity alone at growing N, the two GPU designs on
//! ensembles of P16-sized clouds, and the P16 pile with each lever, per engine.

use super::{
    gravity_cloud, measure, p16_pile, PileCase, Row, Timing, Which, GPU, GPU_SCENE_LOOP,
    GRAVITY_SPLIT, IMPULSE_INTERVAL,
};
use crate::engine::Ensemble;
use anyhow::Result;

/// Gravity only, one cloud of N bodies, on every engine.
pub fn gravity_rows(
    engines: &[Which],
    quick: bool,
    timing: Timing,
    log: &mut impl FnMut(&str),
) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    let sizes: &[usize] = if quick {
        &[1000, 4096]
    } else {
        &[1000, 4096, 16384]
    };
    for &n in sizes {
        let e = Ensemble::new(vec![gravity_cloud(n)?])?;
        for &w in engines {
            let steps = ((2e7 / (n * n) as f64).ceil() as u64).clamp(2, 200);
            let r = measure(
                w,
                e.clone(),
                &format!("gravity only, N = {n}"),
                steps,
                timing,
            )?;
            log(&format!(
                "{:<8} {:<28} {:>10.3} ms/step  {:>9.3e} pairs/s",
                r.engine,
                r.case,
                1e3 * r.seconds_per_step,
                r.pair_interactions_per_second
            ));
            rows.push(r);
        }
    }
    Ok(rows)
}

/// The two GPU designs on gravity-only ensembles of P16-sized scenes, and split gravity.
pub fn design_rows(
    engines: &[Which],
    quick: bool,
    timing: Timing,
    log: &mut impl FnMut(&str),
) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    for copies in [1usize, 12] {
        let e = Ensemble::new(vec![gravity_cloud(1000)?; copies])?;
        let mut which = vec![Which::Cpu];
        if engines.len() > 1 {
            which.push(GPU);
            // --quick times the scene-loop design once, on the pile ensemble (pile_rows).
            if !quick {
                which.push(GPU_SCENE_LOOP);
            }
        }
        // Split gravity sums (16 threads a body on the GPU, the same chunks on the CPU); the
        // lever is for few scenes on a large GPU, so --quick times it on one scene only.
        let mut split = gravity_cloud(1000)?;
        split.gravity_split = GRAVITY_SPLIT;
        let split_e = Ensemble::new(vec![split; copies])?;
        let with_split = which
            .iter()
            .filter(|&&w| w != GPU_SCENE_LOOP && !(quick && copies > 1))
            .map(|&w| (w, split_e.clone(), format!(", split {GRAVITY_SPLIT}")))
            .collect::<Vec<_>>();
        let rows_of = which
            .iter()
            .map(|&w| (w, e.clone(), String::new()))
            .chain(with_split);
        for (w, e, suffix) in rows_of {
            // 16 steps: one scene-loop dispatch; enough for the medians on lavapipe (with
            // --quick the dispatch design's ensemble takes 8).
            let steps = match w {
                Which::Cpu => (48 / copies as u64).max(16),
                GPU_SCENE_LOOP => 16,
                _ if quick && copies > 1 => 8,
                _ => 16,
            };
            let case = format!("gravity only, N = 1000 x {copies}{suffix}");
            let r = measure(w, e.clone(), &case, steps, timing)?;
            log(&format!(
                "{:<14} {:<28} {:>10.3} ms/step  {:>9.3e} pairs/s",
                r.engine,
                r.case,
                1e3 * r.seconds_per_step,
                r.pair_interactions_per_second
            ));
            rows.push(r);
        }
    }
    Ok(rows)
}

/// The P16 pile, alone and in ensembles, plain and with each lever.
pub fn pile_rows(
    engines: &[Which],
    quick: bool,
    timing: Timing,
    log: &mut impl FnMut(&str),
) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    let ensembles: &[usize] = if quick { &[1, 12] } else { &[1, 12, 96] };
    // --quick keeps within 3 minutes on 2 CPU cores: the grid-every-step rows (the lever table
    // compares lists with the grid too), the scene-loop design at x 1 (x 12 remains) and the
    // split lever on ensembles (it is for few scenes on a large GPU) go.
    let cases = ensembles.iter().flat_map(|&copies| {
        let plain = PileCase {
            copies,
            interval: 1,
            split: 1,
            lists: true,
        };
        [
            plain,
            PileCase {
                interval: IMPULSE_INTERVAL,
                ..plain
            },
            PileCase {
                split: GRAVITY_SPLIT,
                ..plain
            },
            PileCase {
                lists: false,
                ..plain
            },
        ]
        .into_iter()
        .filter(move |c| !quick || (c.lists && (c.split == 1 || c.copies == 1)))
    });
    for case in cases {
        let copies = case.copies;
        let mut pile = p16_pile(0.0, 0.0)?;
        pile.gravity_interval = case.interval;
        pile.gravity_split = case.split;
        if !case.lists {
            pile.skin = 0.0;
        }
        let e = Ensemble::new(vec![pile; copies])?;
        let mut which = engines.to_vec();
        let plain = case.interval == 1 && case.split == 1 && case.lists;
        if engines.len() > 1 && plain && !(quick && copies == 1) {
            which.push(GPU_SCENE_LOOP);
        }
        for w in which {
            // --quick: GPU rows a third as long (on a software GPU 192 steps of one pile take
            // 6 s), ensembles 8 steps (the scene-loop design keeps its one 16-step dispatch).
            let steps = match (w, quick) {
                (Which::Cpu, _) => (200 / copies as u64).max(4).next_multiple_of(16),
                (_, false) => (192 / copies as u64).max(16).next_multiple_of(16),
                (GPU_SCENE_LOOP, true) => 16,
                (_, true) => (64 / copies as u64).max(8),
            };
            let r = measure(w, e.clone(), &case.name(), steps, timing)?;
            log(&format!(
                "{:<8} {:<28} {:>10.3} ms/step  {:>9.3e} particle-steps/s{}",
                r.engine,
                r.case,
                1e3 * r.seconds_per_step,
                r.particle_steps_per_second,
                r.dispatches_per_step
                    .map(|d| format!(
                        "  ({d:.2} dispatches/step, host {:.1} us/step)",
                        1e6 * r.host_record_seconds_per_step.unwrap_or(0.0)
                    ))
                    .unwrap_or_default()
            ));
            rows.push(r);
        }
    }
    Ok(rows)
}
