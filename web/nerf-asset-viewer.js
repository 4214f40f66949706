// <nerf-asset-viewer src="asset.glb" camera-azim="30" camera-elev="20" camera-dist="2.5">:
// an ADOBE_nerf_asset rendered in the page with WebGPU (the project's own WGSL), orbit by
// dragging (clamped to the asset's ranges), zoom by wheel, pan by shift- or middle-drag, R
// resets to the asset's camera (the controls of `nerf-asset view`, at its speeds); low
// resolution while dragging; at rest, full resolution accumulated frame by frame up to `spp`
// (one stratum of the engine's n x n sub-pixel grid per frame, "frame k/spp" in the status
// line). A lost GPU device is reported and the next frame opens a new one. An invalid
// attribute dispatches an `error` event (detail {attribute, value, message}) and its default
// is used. Without WebGPU it shows frames rendered by `nerf-asset serve` (/render), and says
// so. One script tag:
//   <script type="module" src="http://127.0.0.1:8080/viewer/nerf-asset-viewer.js"></script>

import { loadAsset, fetchBytes } from "./loader.js";
import { orbitCamera, clampOrbit, toneScale, stratumCamera } from "./host.js";
import { openDevice, GpuScene } from "./gpu.js";
import { LAYOUT } from "./gen/layout.js";

/// Drag and wheel speeds, from nerf-asset-core (the viewer crate uses the same constants).
const { orbit_deg_per_px: DEG_PER_PX, zoom_per_step: ZOOM_PER_STEP } = LAYOUT.controls;
/// Browsers report one wheel line as about 100 pixels of deltaY.
const WHEEL_PX_PER_STEP = 100;

const OBSERVED = ["src", "camera-azim", "camera-elev", "camera-dist", "width", "height", "exposure", "gamma", "temperature", "background", "spp", "backend"];

const finite = (v) => {
  const x = v.trim() === "" ? NaN : Number(v);
  if (!Number.isFinite(x)) throw new Error("not a finite number");
  return x;
};
const [TEMP_LO, TEMP_HI] = LAYOUT.temperature_range;
/// The widest and tallest canvas the page draws (Chromium's own canvas side limit).
const MAX_SIDE = 16384;
/// Each attribute's parser: the value, or an Error saying why not (the default is then used).
const PARSE = {
  width: side, height: side,
  spp: (v) => {
    const x = finite(v), n = Math.round(Math.sqrt(x));
    if (!Number.isInteger(x) || x < 1 || n * n !== x) throw new Error("not a positive perfect square (1, 4, 9, ...), as the engine's spp");
    return x;
  },
  "camera-azim": finite,
  "camera-elev": (v) => {
    const x = finite(v);
    if (x < -90 || x > 90) throw new Error("outside [-90, 90] degrees");
    return x;
  },
  "camera-dist": positive,
  exposure: finite,
  gamma: positive,
  temperature: (v) => {
    const x = positive(v);
    if (x < TEMP_LO || x > TEMP_HI) throw new Error(`outside the engine's ${TEMP_LO}..${TEMP_HI} K`);
    return x;
  },
  background: (v) => {
    const c = v.trim().split(/[ ,]+/).map(Number);
    if (c.length !== 3 || !c.every((x) => Number.isFinite(x) && x >= 0 && x <= 1)) throw new Error("not three numbers in [0, 1]");
    return c;
  },
  backend: (v) => {
    if (v !== "webgpu" && v !== "server") throw new Error('not "webgpu" or "server"');
    return v;
  },
};
function side(v) {
  const x = finite(v);
  if (!Number.isInteger(x) || x < 1) throw new Error("not a positive whole number of pixels");
  if (x > MAX_SIDE) throw new Error(`over ${MAX_SIDE} pixels (the page's canvas limit)`);
  return x;
}
function positive(v) {
  const x = finite(v);
  if (!(x > 0)) throw new Error("not positive");
  return x;
}

/// One device for every viewer on the page, until it is lost: then the next request opens a
/// new one, and every viewer using the lost one hears of it.
let devicePromise = null;
const deviceUsers = new Set();
function sharedDevice() {
  if (devicePromise) return devicePromise;
  const p = (devicePromise = openDevice().then((gpu) => {
    gpu.lost = null;
    gpu.device.lost.then((info) => {
      gpu.lost = info;
      if (devicePromise === p) devicePromise = null;
      for (const v of deviceUsers) v.deviceLost(gpu, info);
    });
    return gpu;
  }));
  // A failed open is tried again by the next load (an adapter can come back).
  p.catch(() => {
    if (devicePromise === p) devicePromise = null;
  });
  return p;
}

export class NerfAssetViewer extends HTMLElement {
  static observedAttributes = OBSERVED;

  constructor() {
    super();
    const root = this.attachShadow({ mode: "open" });
    root.innerHTML = `<style>
      :host { display: inline-flex; flex-direction: column; width: 512px; user-select: none; }
      canvas { width: 100%; aspect-ratio: 1; display: block; touch-action: none; background: #888; cursor: grab; }
      .status { font: 12px system-ui, sans-serif; color: #fff; background: #444; padding: 2px 6px; white-space: pre-wrap; min-height: 2.6em; }
      .status.error { background: #a00d; }
    </style><canvas part="canvas"></canvas><div class="status" part="status"></div>`;
    this.canvas = root.querySelector("canvas");
    this.statusEl = root.querySelector(".status");
    this.asset = null;
    this.scene = null;
    this.orbitState = null;
    this.generation = 0;
    this.lastFrame = null;
    this.mode = null;
    this.invalid = {};
    this.ready = new Promise((res) => (this.resolveReady = res));
    this.installControls();
  }

  connectedCallback() {
    deviceUsers.add(this);
    // Keys reach the element once it has focus (a click gives it). Set here, not in the
    // constructor: document.createElement refuses an element that gains attributes there.
    if (!this.hasAttribute("tabindex")) this.tabIndex = 0;
    if (this.getAttribute("src") && !this.loading) this.load(this.getAttribute("src"));
  }

  disconnectedCallback() {
    deviceUsers.delete(this);
  }

  attributeChangedCallback(name, old, value) {
    if (old === value) return;
    this.checkAttribute(name, value);
    if (!this.isConnected) return;
    if (name === "src") this.load(value);
    else if (name.startsWith("camera-") && this.asset) {
      this.orbitState = this.orbitFromAttributes();
      this.refine();
    } else if (this.asset) this.refine();
  }

  /// Parses attribute `name` (value `value`); an invalid one is recorded and announced with
  /// an `error` event, detail {attribute, value, message}.
  checkAttribute(name, value) {
    delete this.invalid[name];
    if (!PARSE[name] || value === null || value === "") return;
    try {
      PARSE[name](value);
    } catch (e) {
      const message = `${name}="${value}": ${e.message}; using the default`;
      this.invalid[name] = message;
      console.warn(`nerf-asset-viewer: ${message}`);
      this.dispatchEvent(new CustomEvent("error", { detail: { attribute: name, value, message } }));
    }
  }

  /// Attribute `name` parsed, or `fallback` when absent or invalid (announced when set).
  attr(name, fallback) {
    const v = this.getAttribute(name);
    if (v === null || v === "") return fallback;
    try {
      return PARSE[name](v);
    } catch {
      return fallback;
    }
  }

  get size() {
    return [this.attr("width", 256), this.attr("height", 256)];
  }

  /// Samples per pixel the view refines to at rest.
  get spp() {
    return this.attr("spp", 1);
  }

  /// Colour options from the attributes, else the asset's own.
  get colour() {
    const c = this.asset.colour;
    return {
      background: this.attr("background", c.background),
      exposure: this.attr("exposure", c.exposure),
      gamma: this.attr("gamma", c.gamma),
      temperature: this.attr("temperature", c.temperature),
      spp: this.spp,
    };
  }

  orbitFromAttributes() {
    const c = this.asset.camera;
    return clampOrbit(this.asset, {
      azim: this.attr("camera-azim", c.azim), elev: this.attr("camera-elev", c.elev),
      dist: this.attr("camera-dist", c.dist), lookat: c.lookat,
    });
  }

  /// The status line's note on ignored attributes ("" when all are valid).
  get ignored() {
    const m = Object.values(this.invalid);
    return m.length ? `\nignored: ${m.join("; ")}` : "";
  }

  /// `device.lost` of the device this viewer renders with: say so, forget the scene, and
  /// render again (the next frame opens a new device).
  deviceLost(gpu, info) {
    if (!this.scene || this.scene.gpu !== gpu) return;
    this.scene = null;
    this.deviceLoss = `${info.reason || "unknown"}${info.message ? ": " + info.message : ""}`;
    this.error = null;
    this.setStatus(`GPU device lost (${this.deviceLoss}); requesting a new device`, true);
    this.dispatchEvent(new CustomEvent("devicelost", { detail: { reason: info.reason, message: info.message } }));
    if (this.asset && this.mode === "webgpu") this.refine();
  }

  /// The asset on the shared device (a new device after a loss).
  async gpuScene() {
    const gen = this.generation;
    for (let tries = 0; !this.scene; tries++) {
      if (tries === 3) throw new Error("the GPU device was lost three times in a row while uploading the asset");
      const gpu = await sharedDevice();
      const scene = await GpuScene.create(gpu, this.asset);
      if (gen !== this.generation) {
        scene.destroy();
        return null;
      }
      if (gpu.lost) continue;
      if (this.scene) scene.destroy();
      else {
        this.scene = scene;
        this.adapterName = gpu.name;
      }
    }
    return this.scene;
  }

  /// The orbit in use (after clamping).
  get orbit() {
    return this.orbitState && { ...this.orbitState };
  }

  setStatus(text, error = false) {
    this.statusEl.textContent = text;
    this.statusEl.classList.toggle("error", error);
    this.status = text;
  }

  fail(e) {
    const message = e && e.message ? e.message : String(e);
    this.error = message;
    this.setStatus(`error: ${message}`, true);
    this.dispatchEvent(new CustomEvent("error", { detail: message }));
    this.resolveReady(false);
  }

  /// Loads an asset from a URL, or from bytes (file picker, drag and drop) with a name.
  async load(src, bytes = null, name = null) {
    const gen = ++this.generation;
    this.loading = true;
    this.error = null;
    this.ready = new Promise((res) => (this.resolveReady = res));
    try {
      this.src = src;
      const file = name || decodeURIComponent(String(src).split("?")[0].split("/").pop() || "asset");
      this.setStatus(`loading ${file}...`);
      const data = bytes || (await fetchBytes(src));
      const asset = await loadAsset(file, data);
      if (gen !== this.generation) return;
      this.asset = asset;
      this.orbitState = this.orbitFromAttributes();
      if (this.scene) this.scene.destroy();
      this.scene = null;
      this.deviceLoss = null;
      const wantServer = this.attr("backend", null) === "server";
      let why = null;
      if (!wantServer) {
        let gpu = null;
        try {
          gpu = await sharedDevice();
        } catch (e) {
          why = e.message;
        }
        // An adapter that cannot hold the asset is an error the page shows, not a fallback.
        if (gpu) {
          this.mode = "webgpu";
          if (!(await this.gpuScene())) return;
        }
      } else why = "backend=\"server\" asked for server frames";
      if (!this.scene) {
        if (!bytes && src) {
          this.mode = "server";
          this.fallbackReason = why;
        } else throw new Error(`${why}; and a local file cannot be rendered by the server`);
      }
      await this.refine();
      if (gen === this.generation) this.resolveReady(true);
    } catch (e) {
      if (gen === this.generation) this.fail(e);
    } finally {
      if (gen === this.generation) this.loading = false;
    }
  }

  /// Renders at `scale` of the element's resolution (1/4 while dragging); at full scale,
  /// `frame` k of the spp strata, averaged with frames 0..k-1 of the same view (`accum`).
  async draw(scale, frame = 0, accum = null) {
    if (!this.asset) return null;
    const gen = this.generation;
    const ticket = (this.ticket = (this.ticket || 0) + 1);
    const [W, H] = this.size;
    const w = Math.max(1, Math.round(W * scale)), h = Math.max(1, Math.round(H * scale));
    this.canvas.style.aspectRatio = `${W} / ${H}`;
    const col = this.colour;
    const t0 = performance.now();
    if (this.mode === "server") return this.drawServer(w, h, col, ticket, scale);
    const scene = await this.gpuScene();
    if (!scene || ticket !== this.ticket) return null;
    this.drawingGpu = scene.gpu;
    const spp = scale === 1 ? col.spp : 1;
    const n = Math.round(Math.sqrt(spp));
    const camera = orbitCamera({ ...this.orbitState, fov_deg: undefined }, w, h);
    const tone = toneScale(col.exposure, col.gamma, col.temperature);
    const cancelled = () => ticket !== this.ticket || gen !== this.generation;
    // One stratum per frame: the pixel centre when spp is 1.
    const rgba = await scene.render(stratumCamera(camera, frame, n), { background: col.background, tone, spp: 1 }, cancelled);
    if (!rgba || cancelled()) return null;
    // The running mean in f32, summed in stratum order as nerf.wgsl's resolve does.
    if (frame > 0 && (!accum || accum.length !== w * h * 4)) return null;
    const sum = frame > 0 ? accum : new Float32Array(w * h * 4);
    for (let i = 0; i < sum.length; i++) sum[i] = Math.fround(sum[i] + rgba[i]);
    const k = frame + 1;
    const px = new Uint8ClampedArray(w * h * 4);
    const alpha = new Float32Array(w * h);
    for (let i = 0; i < w * h; i++) {
      for (let c = 0; c < 3; c++) px[4 * i + c] = Math.round(255 * Math.min(Math.max(Math.fround(sum[4 * i + c] / k), 0), 1));
      px[4 * i + 3] = 255;
      alpha[i] = Math.fround(sum[4 * i + 3] / k);
    }
    this.canvas.width = w;
    this.canvas.height = h;
    this.canvas.getContext("2d").putImageData(new ImageData(px, w, h), 0, 0);
    if (scale === 1) this.lastFrame = { width: w, height: h, rgba: px, alpha, frame: k, spp };
    const o = this.orbitState;
    const count = scale === 1 ? `frame ${k}/${spp}` : "moving";
    const recovered = this.deviceLoss ? `; on a new GPU device after a loss (${this.deviceLoss})` : "";
    this.setStatus(`${this.asset.file}: ${w}x${h} ${count} in ${(performance.now() - t0).toFixed(0)} ms on WebGPU (${this.adapterName})${recovered}; azim ${o.azim.toFixed(1)} elev ${o.elev.toFixed(1)} dist ${o.dist.toFixed(2)}${this.ignored}`);
    this.dispatchEvent(new CustomEvent("frame", { detail: { width: w, height: h, scale, frame: k, spp } }));
    return { sum, k, spp, ticket };
  }

  async drawServer(w, h, col, ticket, scale) {
    const o = this.orbitState;
    const src = String(this.src);
    const base = new URL(src, location.href);
    const q = new URLSearchParams({
      src: decodeURIComponent(base.pathname), azim: o.azim, elev: o.elev, dist: o.dist, lookat: o.lookat.join(","), width: w, height: h,
      exposure: col.exposure, gamma: col.gamma, temperature: col.temperature, background: col.background.join(","), spp: col.spp,
    });
    const url = new URL(`/render?${q}`, base);
    const r = await fetch(url);
    if (ticket !== this.ticket) return;
    if (!r.ok) throw new Error(`server render: HTTP ${r.status}: ${(await r.text()).trim()}`);
    const blob = await r.blob();
    const bitmap = await createImageBitmap(blob);
    if (ticket !== this.ticket) return;
    this.canvas.width = w;
    this.canvas.height = h;
    const ctx = this.canvas.getContext("2d", { willReadFrequently: true });
    ctx.drawImage(bitmap, 0, 0);
    if (scale === 1) this.lastFrame = { width: w, height: h, rgba: ctx.getImageData(0, 0, w, h).data, frame: 1, spp: col.spp };
    this.setStatus(`${this.asset.file}: frames rendered by the server at ${col.spp} spp (${this.fallbackReason}); azim ${o.azim.toFixed(1)} elev ${o.elev.toFixed(1)} dist ${o.dist.toFixed(2)}${this.ignored}`);
    this.dispatchEvent(new CustomEvent("frame", { detail: { width: w, height: h, scale, frame: 1, spp: col.spp } }));
    return null;
  }

  /// Full-resolution frames of the current view, accumulated up to spp; any later draw (a
  /// camera move, an attribute change) cancels this one and starts again from frame 1.
  async refine() {
    try {
      let acc = await this.draw(1, 0);
      while (acc && acc.k < acc.spp) {
        // Yield to input between frames; a draw begun meanwhile takes over.
        await new Promise((r) => setTimeout(r, 0));
        if (this.ticket !== acc.ticket) return;
        acc = await this.draw(1, acc.k, acc.sum);
      }
    } catch (e) {
      await this.failUnlessLost(e);
    }
  }

  /// Shows `e`, unless it is a render cut off by a lost device (deviceLost redraws on a new
  /// one; the loss may be reported just after the failed GPU call).
  async failUnlessLost(e) {
    const gpu = this.drawingGpu;
    if (gpu && this.mode === "webgpu") {
      const lost = gpu.lost || (await Promise.race([gpu.device.lost.then(() => true), new Promise((r) => setTimeout(() => r(false), 100))]));
      if (lost) return;
    }
    this.fail(e);
  }

  /// Moves the camera (clamped to the asset's ranges) and renders the full frame.
  async setOrbit(o) {
    this.orbitState = clampOrbit(this.asset, { ...this.orbitState, ...o });
    await this.refine();
    return this.orbit;
  }

  /// Back to the asset's own camera (the attributes' camera-* values where given).
  async reset() {
    if (!this.asset) return null;
    this.orbitState = this.orbitFromAttributes();
    await this.refine();
    return this.orbit;
  }

  /// Shift- or middle-drag by (dx, dy) pixels: the look-at point moves in the image plane so
  /// the point under the cursor at the look-at depth stays under it (as `nerf-asset view`).
  pan(dx, dy) {
    const o = this.orbitState;
    const h = Math.max(1, this.canvas.getBoundingClientRect().height || this.size[1]);
    const cam = orbitCamera({ ...o, fov_deg: undefined }, h, h);
    const perPx = (2 * o.dist * cam.tanHalfFov) / h;
    const lookat = o.lookat.map((v, i) => v - perPx * (dx * cam.right[i] - dy * cam.up[i]));
    this.orbitState = clampOrbit(this.asset, { ...o, lookat });
  }

  installControls() {
    let drag = null;
    let still = null;
    const preview = () => {
      this.draw(0.25).catch((e) => this.failUnlessLost(e));
      clearTimeout(still);
      still = setTimeout(() => this.refine(), 200);
    };
    this.addEventListener("pointerdown", (e) => {
      if (!this.asset) return;
      this.focus({ preventScroll: true });
      drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 1 };
      this.setPointerCapture?.(e.pointerId);
    });
    this.addEventListener("pointermove", (e) => {
      if (!drag || !this.asset) return;
      const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      drag = { ...drag, x: e.clientX, y: e.clientY };
      if (drag.pan) this.pan(dx, dy);
      else this.orbitState = clampOrbit(this.asset, { ...this.orbitState, azim: this.orbitState.azim - dx * DEG_PER_PX, elev: this.orbitState.elev + dy * DEG_PER_PX });
      preview();
    });
    const end = () => {
      if (!drag) return;
      drag = null;
      clearTimeout(still);
      this.refine();
    };
    this.addEventListener("pointerup", end);
    this.addEventListener("pointercancel", end);
    this.addEventListener("wheel", (e) => {
      if (!this.asset) return;
      e.preventDefault();
      // Wheel up (negative deltaY) moves closer, as in `nerf-asset view`.
      const steps = -e.deltaY / WHEEL_PX_PER_STEP;
      this.orbitState = clampOrbit(this.asset, { ...this.orbitState, dist: this.orbitState.dist * Math.pow(ZOOM_PER_STEP, steps) });
      preview();
    }, { passive: false });
    this.addEventListener("keydown", (e) => {
      if (e.key === "r" || e.key === "R") {
        e.preventDefault();
        this.reset();
      }
    });
  }

  /// The current canvas as a PNG data URL.
  screenshot() {
    return this.canvas.toDataURL("image/png");
  }
}

if (!customElements.get("nerf-asset-viewer")) customElements.define("nerf-asset-viewer", NerfAssetViewer);
