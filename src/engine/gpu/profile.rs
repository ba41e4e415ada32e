//! GPU time per kernel from timestamp queries, for the bench.

use super::{kernels, Design, GpuEngine};
use crate::engine::EngineError;

/// Something to record into a timed pass of its own: its name and how to record it.
type Timed<'a> = (
    &'static str,
    Box<dyn FnOnce(&mut wgpu::ComputePass<'_>) + 'a>,
);

impl GpuEngine {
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
        let s0 = self.step;
        let per_pass = if self.design == Design::SceneLoop {
            // The scene-loop design's one kernel, timed over one dispatch of `steps` steps.
            self.timed_passes(vec![(
                "scene_loop",
                Box::new(|pass: &mut wgpu::ComputePass<'_>| self.record(pass, s0, steps as u64)),
            )])?
        } else {
            // Every dispatch of `steps` steps, each in a pass of its own.
            let mut plan: Vec<(&'static str, &kernels::Kernel, usize, u64)> = Vec::new();
            self.for_each_dispatch(s0, s0 + steps as u64, |name, k, parity, at| {
                plan.push((name, k, parity, at))
            });
            self.timed_passes(
                plan.into_iter()
                    .map(|(name, k, parity, at)| -> Timed<'_> {
                        (
                            name,
                            Box::new(move |pass: &mut wgpu::ComputePass<'_>| {
                                k.dispatch(pass, parity, at)
                            }),
                        )
                    })
                    .collect(),
            )?
        };
        // Seconds per step by kernel name, in order of first appearance.
        let mut out: Vec<(&'static str, f64)> = Vec::new();
        for (name, secs) in per_pass {
            let secs = secs / steps as f64;
            match out.iter_mut().find(|(n, _)| *n == name) {
                Some(entry) => entry.1 += secs,
                None => out.push((name, secs)),
            }
        }
        self.step += steps as u64;
        self.check_faults()?;
        Ok(Some(out))
    }

    /// Record each pass with timestamps at its ends, submit, and return each one's GPU seconds.
    fn timed_passes(
        &self,
        passes: Vec<Timed<'_>>,
    ) -> Result<Vec<(&'static str, f64)>, EngineError> {
        let count = 2 * passes.len() as u32;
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
        let mut names = Vec::with_capacity(passes.len());
        for (q, (name, record)) in passes.into_iter().enumerate() {
            let writes = wgpu::ComputePassTimestampWrites {
                query_set: &qs,
                beginning_of_pass_write_index: Some(2 * q as u32),
                end_of_pass_write_index: Some(2 * q as u32 + 1),
            };
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(name),
                timestamp_writes: Some(writes),
            });
            record(&mut pass);
            names.push(name);
        }
        enc.resolve_query_set(&qs, 0..count, &resolve, 0);
        self.queue.submit([enc.finish()]);
        let ticks: Vec<u64> =
            bytemuck::pod_collect_to_vec(&self.read(&[(&resolve, count as u64 * 8)])?[0]);
        let period = self.queue.get_timestamp_period() as f64 * 1e-9;
        Ok(names
            .into_iter()
            .zip(ticks.chunks_exact(2))
            .map(|(name, t)| (name, t[1].saturating_sub(t[0]) as f64 * period))
            .collect())
    }
}
