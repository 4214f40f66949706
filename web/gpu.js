// The WebGPU host of nerf.wgsl: the model upload and the wavefront render loop of
// nerf-asset-wgpu (render.rs): ray_init, ray_march rounds until no ray is live (the live
// count read after batches of 1, 2, 4 ... 32 rounds), ray_finish (deferred only), resolve.
// Bind group layouts as pipelines.rs: group 0 the model, group 1 the render job.

import { NERF_WGSL } from "./gen/shaders.js";
import { LAYOUT } from "./gen/layout.js";
import { prepareModel, modelParams, jobParams, packNetwork, waveCosts, slots, maxRounds } from "./host.js";

const C = LAYOUT.constants;

export class GpuError extends Error {}

/// A device with the adapter's own storage limits (a 512^3 density grid is exactly the
/// default 128 MiB binding limit), or a GpuError saying why not.
export async function openDevice() {
  if (!navigator.gpu) throw new GpuError("this browser has no WebGPU (navigator.gpu is missing)");
  const adapter = await navigator.gpu.requestAdapter();
  if (!adapter) throw new GpuError("WebGPU is present but no adapter is available");
  const want = ["maxStorageBufferBindingSize", "maxBufferSize", "maxComputeWorkgroupsPerDimension"];
  const requiredLimits = {};
  for (const k of want) requiredLimits[k] = adapter.limits[k];
  const device = await adapter.requestDevice({ requiredLimits });
  const info = adapter.info || {};
  return { adapter, device, name: [info.vendor, info.architecture, info.description].filter(Boolean).join(" ") || "WebGPU adapter" };
}

function bufferOf(device, label, data, usage) {
  const bytes = data instanceof ArrayBuffer ? new Uint8Array(data) : new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  const size = Math.max(4, Math.ceil(bytes.byteLength / 4) * 4);
  const b = device.createBuffer({ label, size, usage: usage | GPUBufferUsage.COPY_DST, mappedAtCreation: true });
  new Uint8Array(b.getMappedRange()).set(bytes);
  b.unmap();
  return b;
}

const layoutEntry = (binding, type) => ({ binding, visibility: GPUShaderStage.COMPUTE, buffer: { type } });

/// An asset uploaded to a device, ready to render frames.
export class GpuScene {
  static async create(gpu, asset) {
    const model = prepareModel(asset);
    const { device } = gpu;
    const limit = Math.min(device.limits.maxStorageBufferBindingSize, device.limits.maxBufferSize);
    const { weights, meta } = packNetwork(model);
    const big = [
      ["hash table", asset.hashGrid.table.byteLength],
      ["MLP weights", weights.byteLength],
      ["density grid", asset.density.data.byteLength],
      ["distance grid", asset.distance.data.byteLength],
    ];
    for (const [what, bytes] of big)
      if (bytes > limit)
        throw new GpuError(`${asset.file}: the ${what} needs ${bytes} bytes in one storage binding; this adapter allows ${limit} (maxStorageBufferBindingSize)`);
    const S = GPUBufferUsage.STORAGE;
    const buffers = [
      bufferOf(device, "params", modelParams(model), GPUBufferUsage.UNIFORM),
      bufferOf(device, "hash table", asset.hashGrid.table, S),
      bufferOf(device, "weights", weights, S),
      bufferOf(device, "meta", meta, S),
      bufferOf(device, "density grid", asset.density.data, S),
      bufferOf(device, "distance grid", asset.distance.data, S),
    ];
    const modelLayout = device.createBindGroupLayout({
      label: "nerf model",
      entries: [layoutEntry(0, "uniform"), ...[1, 2, 3, 4, 5].map((b) => layoutEntry(b, "read-only-storage"))],
    });
    const waveLayout = device.createBindGroupLayout({
      label: "nerf render job",
      entries: [layoutEntry(0, "uniform"), layoutEntry(2, "storage"), layoutEntry(4, "storage"), layoutEntry(5, "storage")],
    });
    const pipelineLayout = device.createPipelineLayout({ bindGroupLayouts: [modelLayout, waveLayout] });
    device.pushErrorScope("validation");
    const module = device.createShaderModule({ label: "nerf.wgsl", code: NERF_WGSL.replace("{{MAXW}}", String(model.bucket)) });
    const pipelines = {};
    for (const entry of ["ray_init", "ray_march", "ray_finish", "resolve"])
      pipelines[entry] = await device.createComputePipelineAsync({ label: entry, layout: pipelineLayout, compute: { module, entryPoint: entry } });
    const err = await device.popErrorScope();
    if (err) throw new GpuError(`compiling nerf.wgsl: ${err.message}`);
    const bind = device.createBindGroup({
      layout: modelLayout,
      entries: buffers.map((buffer, binding) => ({ binding, resource: { buffer } })),
    });
    return new GpuScene(gpu, asset, model, pipelines, waveLayout, bind, buffers);
  }

  constructor(gpu, asset, model, pipelines, waveLayout, bind, buffers) {
    Object.assign(this, { gpu, asset, model, pipelines, waveLayout, bind, buffers });
    this.costs = waveCosts(model);
  }

  destroy() {
    for (const b of this.buffers) b.destroy();
  }

  /// Renders `camera` (host.js orbitCamera) with `options` {background, tone, spp}: RGBA
  /// floats in [0, 1], alpha = 1 - transmittance, row-major from the top-left.
  async render(camera, options, isCancelled = () => false) {
    const { device } = this.gpu;
    const n = Math.round(Math.sqrt(options.spp || 1));
    const spp = n * n;
    const pixels = camera.width * camera.height;
    const costs = this.costs;
    // Software adapters (SwiftShader) and real GPUs alike get the CPU budget: rounds cost a
    // little more on a GPU, and no invocation runs long enough to trip a watchdog.
    const s = slots(costs, C.CPU_ROUND_BUDGET);
    const rounds = maxRounds(costs, s);
    const limit = Math.min(device.limits.maxStorageBufferBindingSize, device.limits.maxBufferSize);
    const per = Math.max(1, Math.min(Math.floor(C.MAX_RAYS_PER_TILE / spp), Math.floor(limit / (4 * costs.rayWords * spp)), Math.floor(limit / 20)));
    const rgba = new Float32Array(pixels * 4);
    for (let offset = 0; offset < pixels; offset += per) {
      if (isCancelled()) return null;
      const count = Math.min(per, pixels - offset);
      const job = jobParams({
        count, offset, flags: (options.noSkip ? 0 : 3), width: camera.width, height: camera.height,
        spp_side: n, aux: costs.rayWords, shape: [s, C.STEPS_PER_SLOT, rounds, 0],
        eye: [...camera.eye, camera.tanHalfFov], forward: [...camera.forward, 0], right: [...camera.right, 0],
        up: [...camera.up, 0], background: [...options.background, 0], tone: [...options.tone, 1],
      });
      const out = await this.tile(job, count, count * spp, rounds, isCancelled);
      if (!out) return null;
      rgba.set(out.subarray(0, count * 4), offset * 4);
    }
    return rgba;
  }

  async tile(jobBytes, count, rays, rounds, isCancelled) {
    const { device } = this.gpu;
    const maxDim = device.limits.maxComputeWorkgroupsPerDimension;
    const grid = (items) => {
      const groups = Math.max(1, Math.ceil(items / C.WORKGROUP));
      const x = Math.min(groups, maxDim);
      return [x, Math.ceil(groups / x)];
    };
    const rayGrid = grid(rays), pixGrid = grid(count);
    const statsWords = 5 * pixGrid[0] * pixGrid[1];
    const U = GPUBufferUsage;
    const mk = (label, words, usage) => device.createBuffer({ label, size: Math.max(1, words) * 4, usage });
    const job = bufferOf(device, "render job", jobBytes, U.UNIFORM);
    const raysBuf = mk("ray state", rays * this.costs.rayWords, U.STORAGE);
    const output = mk("pixels", count * 5, U.STORAGE | U.COPY_SRC);
    const counters = mk("counters", rounds + statsWords, U.STORAGE | U.COPY_SRC);
    const outRead = mk("pixels readback", count * 5, U.MAP_READ | U.COPY_DST);
    const bind = device.createBindGroup({
      layout: this.waveLayout,
      entries: [
        { binding: 0, resource: { buffer: job } },
        { binding: 2, resource: { buffer: output } },
        { binding: 4, resource: { buffer: raysBuf } },
        { binding: 5, resource: { buffer: counters } },
      ],
    });
    const temps = [job, raysBuf, output, counters, outRead];
    try {
      let round = 0, batch = 1;
      for (;;) {
        const nr = Math.min(batch, rounds - round);
        const enc = device.createCommandEncoder();
        const pass = enc.beginComputePass();
        pass.setBindGroup(0, this.bind);
        pass.setBindGroup(1, bind);
        if (round === 0) {
          pass.setPipeline(this.pipelines.ray_init);
          pass.dispatchWorkgroups(rayGrid[0], rayGrid[1]);
        }
        pass.setPipeline(this.pipelines.ray_march);
        for (let i = 0; i < nr; i++) pass.dispatchWorkgroups(rayGrid[0], rayGrid[1]);
        pass.end();
        const sync = mk("live count", 1, U.MAP_READ | U.COPY_DST);
        enc.copyBufferToBuffer(counters, (round + nr - 1) * 4, sync, 0, 4);
        device.queue.submit([enc.finish()]);
        await sync.mapAsync(GPUMapMode.READ);
        const live = new Uint32Array(sync.getMappedRange())[0];
        sync.destroy();
        round += nr;
        if (live === 0) break;
        if (isCancelled()) return null;
        if (round >= rounds) throw new GpuError(`render: ${live} rays still marching after ${rounds} rounds (the bound for this model); this is a bug`);
        batch = Math.min(batch * 2, C.MAX_BATCH);
      }
      const enc = device.createCommandEncoder();
      const pass = enc.beginComputePass();
      pass.setBindGroup(0, this.bind);
      pass.setBindGroup(1, bind);
      pass.setPipeline(this.pipelines.resolve);
      pass.dispatchWorkgroups(pixGrid[0], pixGrid[1]);
      pass.end();
      enc.copyBufferToBuffer(output, 0, outRead, 0, count * 5 * 4);
      device.queue.submit([enc.finish()]);
      await outRead.mapAsync(GPUMapMode.READ);
      return new Float32Array(outRead.getMappedRange().slice(0));
    } finally {
      for (const b of temps) b.destroy();
    }
  }
}
