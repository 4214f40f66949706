// The viewer page: wires the URL box, file picker, drag and drop, sliders and the screenshot
// button to one <nerf-asset-viewer>. `?src=URL` loads an asset on open (what
// `nerf-asset serve FILE` links to).

import "./nerf-asset-viewer.js";

const viewer = document.getElementById("viewer");
const params = new URLSearchParams(location.search);
const src = params.get("src");
if (params.get("backend")) viewer.setAttribute("backend", params.get("backend"));
if (params.get("size")) {
  viewer.setAttribute("width", params.get("size"));
  viewer.setAttribute("height", params.get("size"));
  viewer.style.width = `${Math.max(256, Number(params.get("size")))}px`;
  document.getElementById("resolution").value = params.get("size");
}
for (const k of ["camera-azim", "camera-elev", "camera-dist"]) if (params.get(k)) viewer.setAttribute(k, params.get(k));
if (src) {
  document.getElementById("url").value = src;
  viewer.setAttribute("src", src);
}

document.getElementById("open").addEventListener("submit", (e) => {
  e.preventDefault();
  const u = document.getElementById("url").value.trim();
  if (u) viewer.setAttribute("src", u);
});
const openFile = async (file) => viewer.load(null, new Uint8Array(await file.arrayBuffer()), file.name);
document.getElementById("file").addEventListener("change", (e) => e.target.files[0] && openFile(e.target.files[0]));
const drop = document.getElementById("drop");
drop.addEventListener("dragover", (e) => { e.preventDefault(); drop.classList.add("over"); });
drop.addEventListener("dragleave", () => drop.classList.remove("over"));
drop.addEventListener("drop", (e) => {
  e.preventDefault();
  drop.classList.remove("over");
  const f = e.dataTransfer.files[0];
  if (f) openFile(f);
});

// Sliders start at the asset's own values once it is loaded.
const sliders = ["exposure", "gamma", "temperature"];
const show = () => { for (const k of sliders) document.querySelector(`output[for=${k}]`).textContent = document.getElementById(k).value; };
viewer.addEventListener("frame", () => {
  if (viewer.assetShown === viewer.asset) return;
  viewer.assetShown = viewer.asset;
  const c = viewer.asset.colour;
  for (const [k, v] of [["exposure", c.exposure], ["gamma", c.gamma], ["temperature", c.temperature]])
    if (!viewer.hasAttribute(k)) document.getElementById(k).value = v;
  document.getElementById("background").value = "#" + c.background.map((x) => Math.round(x * 255).toString(16).padStart(2, "0")).join("");
  show();
});
for (const k of sliders) document.getElementById(k).addEventListener("input", (e) => { viewer.setAttribute(k, e.target.value); show(); });
document.getElementById("background").addEventListener("input", (e) => {
  const h = e.target.value;
  viewer.setAttribute("background", [1, 3, 5].map((i) => (parseInt(h.slice(i, i + 2), 16) / 255).toFixed(4)).join(","));
});
document.getElementById("resolution").addEventListener("change", (e) => {
  viewer.setAttribute("width", e.target.value);
  viewer.setAttribute("height", e.target.value);
});
document.getElementById("screenshot").addEventListener("click", () => {
  const a = document.createElement("a");
  a.href = viewer.screenshot();
  a.download = `${(viewer.asset && viewer.asset.file) || "nerf-asset"}.png`;
  a.click();
});
show();
