// Browser tests of the viewer page, driven by Playwright (playwright-core) in headless
// Chromium with WebGPU on SwiftShader. `cargo xtask test` runs this against
// `nerf-asset serve fixtures`:
//   node web/test/browser.mjs --url http://127.0.0.1:PORT/ --chromium /usr/bin/chromium --out target/web-test
// Checks: every valid fixture rendered in the page at 64 x 64 equals the CPU engine's frame
// (the server's /render, the same FrameRequest path as `nerf-asset render --backend cpu`)
// within SEMANTICS.md section 14; host.js agrees with Rust's reference values; a drag moves
// the camera within the asset's clamps; without WebGPU the page shows server frames and says
// so; a hostile asset shows an error naming the file and field. Exit 1 on any failure.

import { chromium } from "playwright-core";
import { mkdirSync, writeFileSync } from "node:fs";
import { join } from "node:path";

const args = Object.fromEntries(process.argv.slice(2).reduce((a, v, i, all) => (v.startsWith("--") ? [...a, [v.slice(2), all[i + 1]]] : a), []));
const url = args.url;
const out = args.out || "target/web-test";
const fixtures = (args.fixtures || "").split(",").filter(Boolean);
const invalid = args.invalid || "invalid/gzip_bomb.gltf";
const SIZE = 64;
const CAMERA = { azim: 30, elev: 20 };
mkdirSync(out, { recursive: true });

const common = ["--no-sandbox", "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic"];
const launch = (webgpu, dir) =>
  chromium.launchPersistentContext(dir, {
    executablePath: args.chromium || "/usr/bin/chromium",
    headless: true,
    args: [...common, ...(webgpu ? ["--enable-unsafe-webgpu", "--use-webgpu-adapter=swiftshader", "--enable-features=Vulkan"] : ["--disable-webgpu"])],
  });

let failures = 0;
const check = (ok, what) => {
  console.log(`${ok ? "ok  " : "FAIL"} ${what}`);
  if (!ok) failures++;
};

async function openViewer(ctx, src, extra = "") {
  const page = await ctx.newPage();
  page.on("console", (m) => m.type() === "error" && console.log(`  [console] ${m.text()}`));
  await page.goto(`${url}viewer/index.html?src=${encodeURIComponent(src)}&size=${SIZE}&camera-azim=${CAMERA.azim}&camera-elev=${CAMERA.elev}${extra}`);
  await page.waitForFunction(() => { const v = document.getElementById("viewer"); return v && (v.lastFrame || v.error); }, null, { timeout: 120000 });
  return page;
}

/// Pixels of a PNG served at `path`, decoded in the page without colour conversion.
async function pngPixels(page, path) {
  return page.evaluate(async (p) => {
    const r = await fetch(p);
    if (!r.ok) return { error: `${r.status} ${await r.text()}` };
    const bmp = await createImageBitmap(await r.blob(), { colorSpaceConversion: "none", premultiplyAlpha: "none" });
    const c = new OffscreenCanvas(bmp.width, bmp.height);
    const ctx = c.getContext("2d");
    ctx.drawImage(bmp, 0, 0);
    return { width: bmp.width, height: bmp.height, rgba: Array.from(ctx.getImageData(0, 0, bmp.width, bmp.height).data) };
  }, path);
}

/// SEMANTICS.md section 14, rendered pixels: |diff| <= 2/255 on at least 99.9% of pixels,
/// mean |diff| <= 0.25/255 (over channels).
function compare(a, b) {
  let over = 0, sum = 0, worst = 0;
  const n = a.length / 4;
  for (let i = 0; i < n; i++) {
    let m = 0;
    for (let c = 0; c < 3; c++) {
      const d = Math.abs(a[4 * i + c] - b[4 * i + c]);
      sum += d;
      m = Math.max(m, d);
    }
    worst = Math.max(worst, m);
    if (m > 2) over++;
  }
  const mean = sum / (3 * n);
  return { ok: over <= 0.001 * n && mean <= 0.25, over, mean, worst, n };
}

const gpuCtx = await launch(true, join(out, "profile-webgpu"));
try {
  let first = true;
  for (const fx of fixtures) {
    const page = await openViewer(gpuCtx, `/files/${fx}`);
    const state = await page.evaluate(() => { const v = document.getElementById("viewer"); return { mode: v.mode, error: v.error, status: v.status, orbit: v.orbit, frame: v.lastFrame && { width: v.lastFrame.width, height: v.lastFrame.height, rgba: Array.from(v.lastFrame.rgba) } }; });
    if (state.error || state.mode !== "webgpu") {
      check(false, `${fx}: rendered with WebGPU in the page (mode ${state.mode}, ${state.error || state.status})`);
      await page.close();
      continue;
    }
    if (first) {
      const bad = await page.evaluate(async () => (await import("/viewer/host.js")).selfCheck());
      check(bad.length === 0, `host.js agrees with Rust's reference values (q_tau, tone, camera)${bad.length ? ": " + bad.join("; ") : ""}`);
    }
    const o = state.orbit;
    const ref = await pngPixels(page, `/render?src=${encodeURIComponent(fx)}&azim=${o.azim}&elev=${o.elev}&dist=${o.dist}&width=${SIZE}&height=${SIZE}`);
    if (ref.error) {
      check(false, `${fx}: CPU reference frame: ${ref.error}`);
    } else {
      const r = compare(state.frame.rgba, ref.rgba);
      check(r.ok, `${fx}: WebGPU (SwiftShader) vs CPU at ${SIZE}x${SIZE}, azim ${o.azim} elev ${o.elev}: ${r.over}/${r.n} pixels beyond 2/255, mean ${(r.mean).toFixed(3)}/255, worst ${r.worst}/255`);
    }
    if (first) {
      // A drag far past the top of the elevation range: the camera moves and stays clamped.
      const box = await page.locator("#viewer").boundingBox();
      const before = state.orbit;
      const range = await page.evaluate(() => document.getElementById("viewer").asset.camera);
      await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
      await page.mouse.down();
      for (let i = 1; i <= 5; i++) await page.mouse.move(box.x + box.width / 2 - 8 * i, box.y + box.height / 2 + 200 * i);
      await page.mouse.up();
      await page.waitForFunction((b) => { const o = document.getElementById("viewer").orbit; return o.azim !== b.azim; }, before, { timeout: 60000 });
      const after = await page.evaluate(() => document.getElementById("viewer").orbit);
      check(after.azim !== before.azim && after.elev === range.elevRange[1], `drag: azim ${before.azim} -> ${after.azim}, elev ${before.elev} -> ${after.elev} (clamped to the range top ${range.elevRange[1]})`);
      await page.waitForTimeout(500);
      writeFileSync(join(out, "page.png"), await page.screenshot({ fullPage: true }));
      console.log(`     screenshot: ${join(out, "page.png")}`);
      first = false;
    }
    await page.close();
  }
  // `--shot-size N`: a larger screenshot of the first fixture for people (docs/web-viewer.png).
  if (args["shot-size"]) {
    const page = await gpuCtx.newPage();
    await page.setViewportSize({ width: 1000, height: Number(args["shot-size"]) + 260 });
    await page.goto(`${url}viewer/index.html?src=${encodeURIComponent(`/files/${fixtures[0]}`)}&size=${args["shot-size"]}&camera-azim=${CAMERA.azim}&camera-elev=${CAMERA.elev}`);
    await page.waitForFunction(() => { const v = document.getElementById("viewer"); return v && (v.lastFrame || v.error); }, null, { timeout: 300000 });
    writeFileSync(join(out, "page-large.png"), await page.screenshot());
    console.log(`     screenshot: ${join(out, "page-large.png")}`);
    await page.close();
  }
  // A hostile asset: an error naming the file and field, not a hang.
  const t0 = Date.now();
  const bad = await openViewer(gpuCtx, `/files/${invalid}`);
  const err = await bad.evaluate(() => document.getElementById("viewer").error);
  const name = invalid.split("/").pop();
  check(!!err && err.includes(name) && err.includes("nodes[0].extensions.ADOBE_nerf_asset"), `hostile ${invalid}: page shows "${err}" after ${Date.now() - t0} ms`);
} finally {
  await gpuCtx.close();
}

// Without WebGPU: server frames, and the page says so.
const plain = await launch(false, join(out, "profile-plain"));
try {
  const fx = fixtures[0];
  const page = await openViewer(plain, `/files/${fx}`);
  const s = await page.evaluate(() => { const v = document.getElementById("viewer"); return { mode: v.mode, status: v.status, error: v.error, frame: v.lastFrame && v.lastFrame.width }; });
  check(s.mode === "server" && s.frame === SIZE && /rendered by the server/.test(s.status), `no WebGPU: ${s.error || s.status}`);
  writeFileSync(join(out, "page-fallback.png"), await page.screenshot({ fullPage: true }));
} finally {
  await plain.close();
}
console.log(failures ? `browser tests: ${failures} failed` : "browser tests: all passed");
process.exit(failures ? 1 : 0);
