#!/bin/bash
# A short check of rubblepile on a GPU machine, e.g. a cluster node with no Rust toolchain. Build a
# release binary on a machine that has one, strip it, and copy it into device/ of a clone on the
# GPU machine (with Debian's libvulkan.so.1 beside it if that machine has no Vulkan loader):
#   cargo build --release && strip target/release/rubblepile && mkdir -p device \
#     && cp target/release/rubblepile device/ && cp /usr/lib/x86_64-linux-gnu/libvulkan.so.1 device/
# then run `bash benches/device_check.sh` there (about 8 minutes at most). It writes to $OUT
# (default ./device-out): the Vulkan setup it found (ICD files, loader, nvidia-smi), `rubblepile
# info`, two energy-audit validation cases per GPU design, and `rubblepile bench --quick` as
# Markdown and JSON (throughput, kernel times, speed against error, P16 cycles, the CPU engine
# per core); it prints the setup summary with each step's exit status.
set -u
OUT=${OUT:-device-out}
mkdir -p "$OUT"
BIN=${BIN:-device/rubblepile}
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp/xdg}; mkdir -p "$XDG_RUNTIME_DIR"; chmod 700 "$XDG_RUNTIME_DIR"
export WGPU_BACKEND=vulkan
{
  echo "== ICD files"; ls -l /usr/share/vulkan/icd.d /etc/vulkan/icd.d 2>&1
  echo "== libvulkan"; ldconfig -p 2>/dev/null | grep -i libvulkan || echo "no libvulkan in ldconfig"
  echo "== nvidia-smi"; nvidia-smi 2>&1 | head -15
} > "$OUT/setup.txt" 2>&1
if ! ldconfig -p 2>/dev/null | grep -q libvulkan.so.1 && [ -f device/libvulkan.so.1 ]; then
  export LD_LIBRARY_PATH="$PWD/device${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  echo "using the carried libvulkan.so.1" >> "$OUT/setup.txt"
fi
"$BIN" info > "$OUT/info.txt" 2>&1
for engine in gpu gpu-scene-loop; do
  timeout 120 "$BIN" validate --engine $engine --case energy_audit --case impulse_energy_audit \
    > "$OUT/validate-$engine.md" 2>&1
  echo "validate $engine: exit $?" >> "$OUT/setup.txt"
done
timeout 300 "$BIN" bench --quick --json "$OUT/bench.json" > "$OUT/bench.md" 2> "$OUT/bench.log"
echo "bench: exit $?" >> "$OUT/setup.txt"
cat "$OUT/setup.txt"
