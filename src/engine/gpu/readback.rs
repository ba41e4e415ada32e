//! Reading GPU buffers back: the staging copy, and the binning stages for the integer tests.

use super::{gpu_err, GpuEngine, GridReadback};
use crate::engine::EngineError;

impl GpuEngine {
    /// Copy buffers into the staging buffer and read them back.
    pub(super) fn read(&self, what: &[(&wgpu::Buffer, u64)]) -> Result<Vec<Vec<u8>>, EngineError> {
        let total: u64 = what.iter().map(|(_, n)| n).sum();
        let temp;
        let staging = if total <= self.buffers.staging.size() {
            &self.buffers.staging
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

    /// Run only the binning stages at the current positions and read every stage's output.
    pub fn bin_for_test(&mut self) -> Result<GridReadback, EngineError> {
        let n = self.ensemble.len() as u64;
        let cells = self.ensemble.total_cells() as u64;
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.kernels.cell_ids.dispatch(&mut pass, 0, self.step);
        }
        self.queue.submit([enc.finish()]);
        let counts = self.read(&[(&self.buffers.counts, cells * 4)])?.remove(0);
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.kernels.prefix_sum.dispatch(&mut pass, 0, self.step);
            self.kernels.scatter.dispatch(&mut pass, 0, self.step);
        }
        self.queue.submit([enc.finish()]);
        let r = self.read(&[
            (&self.buffers.cell_of, n * 4),
            (&self.buffers.starts, (cells + 1) * 4),
            (&self.buffers.sorted, n * 4),
        ])?;
        let words = |b: &[u8]| -> Vec<u32> { bytemuck::pod_collect_to_vec(b) };
        Ok(GridReadback {
            cell_of: words(&r[0]),
            counts: words(&counts),
            starts: words(&r[1]),
            sorted: words(&r[2]),
        })
    }
}
