// Browser tests of the viewer page, driven by Playwright (playwright-core) in headless
// Chromium with WebGPU on SwiftShader. `cargo xtask test` runs this against
// `nerf-asset serve fixtures`:
//   node web/test/browser.mjs --url http://127.0.0.1:PORT/ --chromium /usr/bin/chromium --out target/web-test
// Checks: every valid fixture rendered in the page at 64 x 64 equals the CPU engine's frame
// (the server's /render, the same FrameRequest path as `nerf-asset render --backend cpu`)
// within SEMANTICS.md section 14; host.js agrees with Rust's reference values; a drag moves
// the camera within the asset's clamps; without WebGPU the page shows server frames and says
// so; a hostile asset shows an error naming the file and field; every fixtures/invalid file is
// refused by the page's loader naming the file and the field the Rust reader names; the file
// picker, drag and drop, the exposure slider and shift-drag panning each give a frame equal to
// the CPU's at the same settings; the URL `serve FILE --open` handed to the browser ($BROWSER)
// shows the asset; downloads stop at their size limit (Content-Length up front, an endless
// body cancelled just past it); a destroyed GPU device is reported and a new one renders the
// CPU's frame; every kind of invalid attribute dispatches an `error` event naming it and its
// default is used; at rest 4 spp accumulate frame by frame ("frame 4/4") to the CPU's 4 spp
// frame, and moving the camera restarts at frame 1. Exit 1 on any failure.

import { chromium } from "playwright-core";
import { existsSync, mkdirSync, readFileSync, writeFileSync } from "node:fs";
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

/// SEMANTICS.md section 14's pixel rule in 1/255 steps, generated from nerf-asset-core's
/// `agreement` constants into web/gen/layout.js (read as JSON: that file is a browser module).
const AGREEMENT = (() => {
  const text = readFileSync(new URL("../gen/layout.js", import.meta.url), "utf8");
  return JSON.parse(text.slice(text.indexOf("{"), text.lastIndexOf("};") + 1)).agreement;
})();

/// SEMANTICS.md section 14, rendered pixels (RGB of 8-bit RGBA, as nerf-asset-core's
/// `PixelAgreement::of_u8(a, b, 4, 3)`): |diff| <= 2/255 on at least 99.9% of pixels, mean
/// |diff| <= 0.25/255 over the channels.
function compare(a, b) {
  let within = 0, sum = 0, worst = 0;
  const n = a.length / 4;
  for (let i = 0; i < n; i++) {
    let m = 0;
    for (let c = 0; c < 3; c++) {
      const d = Math.abs(a[4 * i + c] - b[4 * i + c]);
      sum += d;
      m = Math.max(m, d);
    }
    worst = Math.max(worst, m);
    if (m <= AGREEMENT.pixel_steps) within++;
  }
  const mean = sum / Math.max(3 * n, 1);
  const fraction = n === 0 ? 1 : within / n;
  const ok = a.length === b.length && fraction >= AGREEMENT.pixel_fraction && mean <= AGREEMENT.pixel_mean_steps;
  return { ok, over: n - within, mean, worst, n };
}

/// The viewer's state and last full-resolution frame.
const viewerState = (page) =>
  page.evaluate(() => {
    const v = document.getElementById("viewer");
    return { mode: v.mode, error: v.error, status: v.status, orbit: v.orbit, file: v.asset && v.asset.file, frame: v.lastFrame && { width: v.lastFrame.width, height: v.lastFrame.height, rgba: Array.from(v.lastFrame.rgba) } };
  });

/// Forgets the last frame, runs `action`, and waits for the next full-resolution frame.
async function nextFrame(page, action) {
  await page.evaluate(() => { const v = document.getElementById("viewer"); v.lastFrame = null; v.error = null; });
  await action();
  await page.waitForFunction(() => { const v = document.getElementById("viewer"); return v.error || (v.lastFrame && !v.loading); }, null, { timeout: 120000 });
  return viewerState(page);
}

/// Checks the page's current frame against the CPU's (/render) for `fx` at the page's orbit,
/// with `colour` query parameters added.
async function checkAgainstCpu(page, fx, what, colour = {}) {
  const s = await viewerState(page);
  if (s.error || !s.frame) return check(false, `${what}: ${s.error || "no frame"}`);
  const o = s.orbit;
  const q = new URLSearchParams({ src: fx, azim: o.azim, elev: o.elev, dist: o.dist, lookat: o.lookat.join(","), width: s.frame.width, height: s.frame.height, ...colour });
  const ref = await pngPixels(page, `/render?${q}`);
  if (ref.error) return check(false, `${what}: CPU reference frame: ${ref.error}`);
  const r = compare(s.frame.rgba, ref.rgba);
  check(r.ok, `${what}: equals the CPU frame (${r.over}/${r.n} pixels beyond 2/255, mean ${r.mean.toFixed(3)}/255, worst ${r.worst}/255)`);
}

/// The viewer page with nothing loaded yet, at the test size and camera.
async function emptyViewer(ctx) {
  const page = await ctx.newPage();
  page.on("console", (m) => m.type() === "error" && console.log(`  [console] ${m.text()}`));
  await page.goto(`${url}viewer/index.html?size=${SIZE}&camera-azim=${CAMERA.azim}&camera-elev=${CAMERA.elev}`);
  return page;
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
  // The file picker and drag and drop open local files (no server rendering involved).
  if (fixtures.length >= 2) {
    const page = await emptyViewer(gpuCtx);
    const [a, b] = [fixtures[0], fixtures[1]];
    let s = await nextFrame(page, () => page.setInputFiles("#file", join("fixtures", a)));
    check(s.file === a.split("/").pop() && s.mode === "webgpu", `file picker opens ${a} (${s.error || s.status})`);
    await checkAgainstCpu(page, a, `file picker: ${a}`);
    s = await nextFrame(page, () =>
      page.evaluate(async ([path, name]) => {
        const bytes = await (await fetch(path)).arrayBuffer();
        const dt = new DataTransfer();
        dt.items.add(new File([bytes], name));
        document.getElementById("drop").dispatchEvent(new DragEvent("drop", { dataTransfer: dt, bubbles: true, cancelable: true }));
      }, [`/files/${b}`, b.split("/").pop()]),
    );
    check(s.file === b.split("/").pop(), `drag and drop opens ${b} (${s.error || s.status})`);
    await checkAgainstCpu(page, b, `drag and drop: ${b}`);

    // The exposure slider re-renders at the new exposure, as `render --exposure` does.
    s = await nextFrame(page, () => page.evaluate(() => { const e = document.getElementById("exposure"); e.value = "1.5"; e.dispatchEvent(new Event("input")); }));
    const tone = await page.evaluate(() => document.getElementById("viewer").colour);
    check(tone.exposure === 1.5, `exposure slider sets exposure ${tone.exposure}`);
    await checkAgainstCpu(page, b, "exposure slider at 1.5", { exposure: 1.5, gamma: tone.gamma, temperature: tone.temperature });
    await page.evaluate(() => { const e = document.getElementById("exposure"); document.getElementById("viewer").removeAttribute("exposure"); e.value = "0"; });

    // Shift-drag pans the look-at point; R brings the asset's camera back.
    const before = (await viewerState(page)).orbit;
    const box = await page.locator("#viewer").boundingBox();
    s = await nextFrame(page, async () => {
      await page.keyboard.down("Shift");
      await page.mouse.move(box.x + box.width / 2, box.y + box.width / 2);
      await page.mouse.down();
      await page.mouse.move(box.x + box.width / 2 + 30, box.y + box.width / 2 + 10, { steps: 3 });
      await page.mouse.up();
      await page.keyboard.up("Shift");
    });
    const moved = s.orbit.lookat.some((v, i) => Math.abs(v - before.lookat[i]) > 1e-4);
    check(moved && s.orbit.azim === before.azim && s.orbit.elev === before.elev, `shift-drag pans: lookat ${before.lookat.map((v) => v.toFixed(3))} -> ${s.orbit.lookat.map((v) => v.toFixed(3))}, azim and elev kept`);
    await checkAgainstCpu(page, b, "after panning");
    s = await nextFrame(page, () => page.keyboard.press("r"));
    check(s.orbit.lookat.every((v, i) => v === before.lookat[i]), `R resets the camera (lookat ${s.orbit.lookat})`);
    await page.close();
  }

  // The page's robustness: download limits, device loss, attributes, accumulation.
  {
    const fx = fixtures[0];
    const page = await openViewer(gpuCtx, `/files/${fx}`);
    const dl = await page.evaluate(async (fx) => {
      const { fetchBytes, readLimited } = await import("/viewer/loader.js");
      const out = {};
      try {
        await fetchBytes(`/files/${fx}`, 1000);
        out.small = "accepted";
      } catch (e) {
        out.small = e.message;
      }
      // An endless body without Content-Length: the read must stop just past the limit.
      let pulled = 0, cancelled = false;
      const body = new ReadableStream({ pull(c) { pulled += 65536; c.enqueue(new Uint8Array(65536)); }, cancel() { cancelled = true; } });
      try {
        await readLimited(new Response(body), "endless://body", 1000000);
        out.endless = "accepted";
      } catch (e) {
        out.endless = e.message;
      }
      Object.assign(out, { pulled, cancelled });
      const whole = await fetchBytes(`/files/${fx}`);
      const direct = new Uint8Array(await (await fetch(`/files/${fx}`)).arrayBuffer());
      out.same = whole.length === direct.length && whole.every((b, i) => b === direct[i]);
      return out;
    }, fx);
    check(dl.small.startsWith(`/files/${fx}: `) && dl.small.includes("1000 bytes"), `a download over its limit is refused naming the URL and limit: "${dl.small}"`);
    check(dl.endless.startsWith("endless://body: ") && dl.endless.includes("1000000 bytes") && dl.cancelled && dl.pulled <= 1000000 + 4 * 65536, `an endless body is cancelled after ${dl.pulled} bytes: "${dl.endless}"`);
    check(dl.same, "a download under its limit arrives whole");

    // A lost device: reported, then the next frame opens a new device and renders again.
    const loss = await page.evaluate(() => new Promise((resolve) => {
      const v = document.getElementById("viewer");
      window.lostDevice = v.scene.gpu.device;
      v.addEventListener("devicelost", () => resolve({ status: v.status, scene: !!v.scene }), { once: true });
      v.lastFrame = null;
      window.lostDevice.destroy();
    }));
    check(/GPU device lost/.test(loss.status) && !loss.scene, `device.destroy(): status "${loss.status}"`);
    await page.waitForFunction(() => { const v = document.getElementById("viewer"); return v.error || v.lastFrame; }, null, { timeout: 120000 });
    const after = await page.evaluate(() => { const v = document.getElementById("viewer"); return { status: v.status, error: v.error, fresh: !!v.scene && v.scene.gpu.device !== window.lostDevice }; });
    check(!after.error && after.fresh && /new GPU device/.test(after.status), `after the loss a new device renders: "${after.error || after.status}"`);
    await checkAgainstCpu(page, fx, "after a device loss");

    // Invalid attributes: an `error` event naming each, and the defaults in use.
    const attrs = await page.evaluate(() => {
      const el = document.createElement("nerf-asset-viewer");
      const got = [];
      el.addEventListener("error", (e) => got.push(e.detail));
      document.body.append(el);
      const bad = [["width", "abc"], ["height", "-3"], ["width", "1e9"], ["spp", "3"], ["spp", "0"], ["camera-azim", "north"], ["camera-elev", "120"],
        ["camera-dist", "0"], ["exposure", "bright"], ["gamma", "-1"], ["temperature", "50"], ["background", "1,2"], ["backend", "vulkan"]];
      for (const [k, v] of bad) el.setAttribute(k, v);
      const used = { size: el.size, spp: el.spp };
      const n = got.length;
      for (const [k, v] of [["width", "64"], ["height", "32"], ["spp", "9"], ["camera-elev", "-45"], ["background", "0 0.5 1"], ["backend", "server"], ["temperature", "3000"]]) el.setAttribute(k, v);
      const valid = { size: el.size, spp: el.spp, events: got.length - n };
      el.remove();
      return { got, bad, used, valid };
    });
    const missed = attrs.bad.filter(([k, v]) => !attrs.got.some((d) => d.attribute === k && d.value === v && d.message.includes(k)));
    check(missed.length === 0 && attrs.got.length === attrs.bad.length, `${attrs.got.length} error events for ${attrs.bad.length} invalid attributes${missed.length ? "; missing: " + JSON.stringify(missed) : ""} (e.g. "${attrs.got[0] && attrs.got[0].message}")`);
    check(attrs.used.size.join() === "256,256" && attrs.used.spp === 1, `invalid width/height/spp fall back to the defaults ${attrs.used.size} and ${attrs.used.spp} spp`);
    check(attrs.valid.events === 0 && attrs.valid.size.join() === "64,32" && attrs.valid.spp === 9, `valid attributes are taken without events (${attrs.valid.events} events)`);
    const elev = await nextFrame(page, () => page.evaluate(() => document.getElementById("viewer").setAttribute("camera-elev", "95")));
    const want = await page.evaluate(() => { const v = document.getElementById("viewer"); return Math.min(Math.max(v.asset.camera.elev, v.asset.camera.elevRange[0]), v.asset.camera.elevRange[1]); });
    check(elev.orbit.elev === want && /ignored: camera-elev="95"/.test(elev.status), `camera-elev="95": the asset's elevation ${elev.orbit.elev} is used and the status says ${JSON.stringify(elev.status.split("\n")[1])}`);
    await nextFrame(page, () => page.evaluate((e) => document.getElementById("viewer").setAttribute("camera-elev", e), String(CAMERA.elev)));

    // Accumulation at rest up to spp 4, then a camera move starts again from frame 1.
    const t0 = Date.now();
    await page.evaluate(() => {
      const v = document.getElementById("viewer");
      window.shown = [];
      v.addEventListener("frame", (e) => e.detail.scale === 1 && window.shown.push({ frame: e.detail.frame, spp: e.detail.spp, status: v.status, rgba: Array.from(v.lastFrame.rgba) }));
      v.setAttribute("spp", "4");
    });
    await page.waitForFunction(() => { const v = document.getElementById("viewer"); return v.error || /frame 4\/4/.test(v.status); }, null, { timeout: 120000 });
    const shown = await page.evaluate(() => window.shown);
    const last = shown[shown.length - 1];
    check(shown.map((f) => f.frame).join() === "1,2,3,4" && /frame 1\/4/.test(shown[0].status), `spp 4 at rest: frames ${shown.map((f) => f.frame)} shown, status "${last.status.split(";")[0]}" (${Date.now() - t0} ms)`);
    const firstVsLast = compare(shown[0].rgba, last.rgba);
    check(firstVsLast.worst > 0, `the accumulated frame differs from the first (${firstVsLast.over} pixels beyond 2/255, worst ${firstVsLast.worst}/255)`);
    await checkAgainstCpu(page, fx, "4 frames accumulated at 4 spp", { spp: 4 });
    await page.evaluate(() => { window.shown = []; const v = document.getElementById("viewer"); return v.setOrbit({ azim: v.orbit.azim + 10 }); });
    const moved = await page.evaluate(() => window.shown.map((f) => f.frame));
    check(moved.join() === "1,2,3,4", `a camera move restarts the accumulation: frames ${moved}`);
    await page.close();
  }

  // Every invalid fixture is refused by the page's own loader, naming the file and the field
  // the Rust reader names (fixtures/invalid/MANIFEST.json), before anything reaches the GPU.
  {
    const manifest = JSON.parse(readFileSync(join("fixtures", "invalid", "MANIFEST.json"), "utf8")).files;
    const page = await emptyViewer(gpuCtx);
    const t0 = Date.now();
    const messages = await page.evaluate(async (files) => {
      const { loadAsset } = await import("/viewer/loader.js");
      const { prepareModel } = await import("/viewer/host.js");
      const out = [];
      for (const f of files) {
        try {
          const r = await fetch(`/files/invalid/${f}`);
          if (!r.ok) { out.push(`(HTTP ${r.status})`); continue; }
          prepareModel(await loadAsset(f, new Uint8Array(await r.arrayBuffer())));
          out.push(null);
        } catch (e) {
          out.push(String(e && e.message));
        }
      }
      return out;
    }, manifest.map((m) => m.file));
    const wrong = [];
    manifest.forEach((m, i) => {
      const msg = messages[i];
      if (msg === null) wrong.push(`${m.file}: accepted (Rust: ${m.code} at ${m.path || "the file"})`);
      else if (!msg.startsWith(`${m.file}: `) || (m.path && !msg.includes(m.path))) wrong.push(`${m.file}: "${msg}" (Rust: ${m.code} at ${m.path || "the file"})`);
    });
    for (const w of wrong) console.log(`     ${w}`);
    check(wrong.length === 0, `${manifest.length - wrong.length}/${manifest.length} invalid fixtures refused by the page naming file and field (${Date.now() - t0} ms)`);
    await page.close();
  }

  // `serve FILE --open` hands the browser ($BROWSER) a URL that shows the asset.
  if (args["opened-url-file"]) {
    const deadline = Date.now() + 30000;
    while (!existsSync(args["opened-url-file"]) && Date.now() < deadline) await new Promise((r) => setTimeout(r, 100));
    const opened = existsSync(args["opened-url-file"]) ? readFileSync(args["opened-url-file"], "utf8").trim() : "";
    if (!opened.startsWith("http://")) check(false, `serve --open: no URL reached $BROWSER (${JSON.stringify(opened)})`);
    else {
      const page = await gpuCtx.newPage();
      await page.goto(`${opened}${opened.includes("?") ? "&" : "?"}size=${SIZE}`);
      await page.waitForFunction(() => { const v = document.getElementById("viewer"); return v && (v.lastFrame || v.error); }, null, { timeout: 120000 });
      const s = await viewerState(page);
      check(s.mode === "webgpu" && !s.error && s.frame, `serve --open: ${opened} shows ${s.file} (${s.error || s.status})`);
      const o = s.orbit;
      const srcParam = new URL(opened).searchParams.get("src") || "";
      const ref = await pngPixels(page, `/render?${new URLSearchParams({ src: decodeURIComponent(srcParam), azim: o.azim, elev: o.elev, dist: o.dist, width: SIZE, height: SIZE })}`);
      if (ref.error) check(false, `serve --open: CPU frame: ${ref.error}`);
      else {
        const r = compare(s.frame.rgba, ref.rgba);
        check(r.ok, `serve --open: the opened page equals the CPU frame (${r.over}/${r.n} beyond 2/255, mean ${r.mean.toFixed(3)}/255)`);
      }
      await page.close();
    }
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
