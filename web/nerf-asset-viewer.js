// <nerf-asset-viewer src="asset.glb" camera-azim="30" camera-elev="20" camera-dist="2.5">:
// an ADOBE_nerf_asset rendered in the page with WebGPU (the project's own WGSL), orbit by
// dragging (clamped to the asset's ranges), zoom by wheel, pan by shift- or middle-drag, R
// resets to the asset's camera (the controls of `nerf-asset view`, at its speeds); low
// resolution while dragging,
// full resolution when still. Without WebGPU it shows frames rendered by `nerf-asset serve`
// (/render), and says so. One script tag:
//   <script type="module" src="http://127.0.0.1:8080/viewer/nerf-asset-viewer.js"></script>

import { loadAsset } from "./loader.js";
import { orbitCamera, clampOrbit, toneScale } from "./host.js";
import { openDevice, GpuScene } from "./gpu.js";
import { LAYOUT } from "./gen/layout.js";

/// Drag and wheel speeds, from nerf-asset-core (the viewer crate uses the same constants).
const { orbit_deg_per_px: DEG_PER_PX, zoom_per_step: ZOOM_PER_STEP } = LAYOUT.controls;
/// Browsers report one wheel line as about 100 pixels of deltaY.
const WHEEL_PX_PER_STEP = 100;

const OBSERVED = ["src", "camera-azim", "camera-elev", "camera-dist", "width", "height", "exposure", "gamma", "temperature", "background", "spp", "backend"];

/// Bytes of a URL, at most `limit` (an asset server cannot make the page allocate without bound).
async function fetchBytes(url, limit = 2 * 1024 ** 3) {
  const r = await fetch(url);
  if (!r.ok) throw new Error(`${url}: HTTP ${r.status} ${(await r.text()).trim()}`);
  const buf = await r.arrayBuffer();
  if (buf.byteLength > limit) throw new Error(`${url}: larger than ${limit} bytes`);
  return new Uint8Array(buf);
}

let devicePromise = null;
function sharedDevice() {
  devicePromise ??= openDevice();
  return devicePromise;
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
    this.ready = new Promise((res) => (this.resolveReady = res));
    this.installControls();
  }

  connectedCallback() {
    if (this.getAttribute("src") && !this.loading) this.load(this.getAttribute("src"));
  }

  attributeChangedCallback(name, old, value) {
    if (!this.isConnected || old === value) return;
    if (name === "src") this.load(value);
    else if (name.startsWith("camera-") && this.asset) {
      this.orbitState = this.orbitFromAttributes();
      this.refine();
    } else if (this.asset) this.refine();
  }

  num(name, fallback) {
    const v = this.getAttribute(name);
    const x = v === null || v === "" ? NaN : Number(v);
    return Number.isFinite(x) ? x : fallback;
  }

  get size() {
    return [Math.max(1, Math.round(this.num("width", 256))), Math.max(1, Math.round(this.num("height", 256)))];
  }

  /// Colour options from the attributes, else the asset's own.
  get colour() {
    const c = this.asset.colour;
    const bg = (this.getAttribute("background") || "").split(/[ ,]+/).map(Number);
    return {
      background: bg.length === 3 && bg.every((x) => x >= 0 && x <= 1) ? bg : c.background,
      exposure: this.num("exposure", c.exposure),
      gamma: this.num("gamma", c.gamma) > 0 ? this.num("gamma", c.gamma) : c.gamma,
      temperature: this.num("temperature", c.temperature) > 0 ? this.num("temperature", c.temperature) : c.temperature,
      spp: Math.max(1, Math.round(this.num("spp", 1))),
    };
  }

  orbitFromAttributes() {
    const c = this.asset.camera;
    return clampOrbit(this.asset, {
      azim: this.num("camera-azim", c.azim), elev: this.num("camera-elev", c.elev),
      dist: this.num("camera-dist", c.dist), lookat: c.lookat,
    });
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
      const wantServer = this.getAttribute("backend") === "server";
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
          this.scene = await GpuScene.create(gpu, asset);
          this.mode = "webgpu";
          this.adapterName = gpu.name;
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

  /// Renders at `scale` of the element's resolution (progressive: 1/4 while dragging).
  async draw(scale) {
    if (!this.asset) return;
    const gen = this.generation;
    const ticket = (this.ticket = (this.ticket || 0) + 1);
    const [W, H] = this.size;
    const w = Math.max(1, Math.round(W * scale)), h = Math.max(1, Math.round(H * scale));
    this.canvas.style.aspectRatio = `${W} / ${H}`;
    const col = this.colour;
    const t0 = performance.now();
    if (this.mode === "server") return this.drawServer(w, h, col, ticket, scale);
    const camera = orbitCamera({ ...this.orbitState, fov_deg: undefined }, w, h);
    const tone = toneScale(col.exposure, col.gamma, col.temperature);
    const rgba = await this.scene.render(camera, { background: col.background, tone, spp: col.spp }, () => ticket !== this.ticket || gen !== this.generation);
    if (!rgba || ticket !== this.ticket) return;
    const px = new Uint8ClampedArray(w * h * 4);
    for (let i = 0; i < w * h; i++) {
      for (let c = 0; c < 3; c++) px[4 * i + c] = Math.round(255 * Math.min(Math.max(rgba[4 * i + c], 0), 1));
      px[4 * i + 3] = 255;
    }
    this.canvas.width = w;
    this.canvas.height = h;
    this.canvas.getContext("2d").putImageData(new ImageData(px, w, h), 0, 0);
    if (scale === 1) this.lastFrame = { width: w, height: h, rgba: px, alpha: Float32Array.from({ length: w * h }, (_, i) => rgba[4 * i + 3]) };
    const o = this.orbitState;
    this.setStatus(`${this.asset.file}: ${w}x${h} in ${(performance.now() - t0).toFixed(0)} ms on WebGPU (${this.adapterName}); azim ${o.azim.toFixed(1)} elev ${o.elev.toFixed(1)} dist ${o.dist.toFixed(2)}`);
    this.dispatchEvent(new CustomEvent("frame", { detail: { width: w, height: h, scale } }));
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
    if (scale === 1) this.lastFrame = { width: w, height: h, rgba: ctx.getImageData(0, 0, w, h).data };
    this.setStatus(`${this.asset.file}: frames rendered by the server (${this.fallbackReason}); azim ${o.azim.toFixed(1)} elev ${o.elev.toFixed(1)} dist ${o.dist.toFixed(2)}`);
    this.dispatchEvent(new CustomEvent("frame", { detail: { width: w, height: h, scale } }));
  }

  /// A full-resolution frame of the current orbit.
  async refine() {
    try {
      await this.draw(1);
    } catch (e) {
      this.fail(e);
    }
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
      this.draw(0.25).catch((e) => this.fail(e));
      clearTimeout(still);
      still = setTimeout(() => this.refine(), 200);
    };
    // Keys reach the element once it has focus (a click gives it).
    if (!this.hasAttribute("tabindex")) this.tabIndex = 0;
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
