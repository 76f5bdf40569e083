/* samplerbench report: summary table filters/sorting and the image viewer.
   Plain ES2017, no libraries, works from file:// (the viewer data come as script files). */
"use strict";

/* ---------------- summary table: filter and sort ---------------- */
(function () {
  const table = document.querySelector("table.summary");
  if (!table) return;
  const bar = document.getElementById("summary-filters");
  const rows = Array.from(table.tBodies[0].rows);
  const keys = ["scene", "renderer", "sampler", "metric", "verdict"];
  const selects = {};
  for (const k of keys) {
    const vals = Array.from(new Set(rows.map(r => r.dataset[k]))).sort();
    const sel = document.createElement("select");
    sel.name = k;
    sel.innerHTML = `<option value="">all ${k}s</option>` +
      vals.map(v => `<option value="${v.replace(/"/g, "&quot;")}">${v}</option>`).join("");
    if (k === "metric" && table.dataset.defaultMetric && vals.includes(table.dataset.defaultMetric))
      sel.value = table.dataset.defaultMetric;
    sel.addEventListener("change", apply);
    const lab = document.createElement("label");
    lab.textContent = k + " ";
    lab.appendChild(sel);
    bar.appendChild(lab);
    selects[k] = sel;
  }
  const count = document.createElement("span");
  count.className = "small";
  bar.appendChild(count);
  function apply() {
    let n = 0;
    for (const r of rows) {
      const show = keys.every(k => !selects[k].value || r.dataset[k] === selects[k].value);
      r.hidden = !show;
      n += show;
    }
    count.textContent = ` ${n} of ${rows.length} curves shown`;
  }
  apply();
  let sortCol = -1, sortDir = 1;
  Array.from(table.tHead.rows[0].cells).forEach((th, i) => {
    th.classList.add("sortable");
    th.title = "sort";
    th.addEventListener("click", () => {
      sortDir = sortCol === i ? -sortDir : 1;
      sortCol = i;
      const val = r => {
        const c = r.cells[i];
        const v = c.dataset.v !== undefined ? c.dataset.v : c.textContent.trim();
        const f = parseFloat(v);
        return isNaN(f) || c.dataset.v === undefined ? v : f;
      };
      const sorted = rows.slice().sort((a, b) => {
        const x = val(a), y = val(b);
        if (typeof x === "number" && typeof y === "number") return sortDir * (x - y);
        return sortDir * String(x).localeCompare(String(y));
      });
      for (const r of sorted) table.tBodies[0].appendChild(r);
      for (const h of table.tHead.rows[0].cells) h.removeAttribute("data-sorted");
      th.dataset.sorted = sortDir > 0 ? "asc" : "desc";
    });
  });
})();

/* ---------------- image viewer ---------------- */
const SBV = (function () {
  const groups = {}, waiting = {};
  let lut = null;
  const el = id => document.getElementById(id);
  const state = {key: null, i: 0, b: null, ev: 0, err: false, split: false, split_at: 50,
                 zoom: 1, px: 0, py: 0};
  const SRGB = new Uint8ClampedArray(4097);
  for (let k = 0; k <= 4096; k++) {
    const x = k / 4096;
    SRGB[k] = Math.round(255 * (x <= 0.0031308 ? 12.92 * x : 1.055 * Math.pow(x, 1 / 2.4) - 0.055));
  }

  function decode(b64) {
    const bin = atob(b64), bytes = new Uint8Array(bin.length);
    for (let k = 0; k < bin.length; k++) bytes[k] = bin.charCodeAt(k);
    return new Float32Array(bytes.buffer);
  }
  function add(key, g) {
    for (const it of g.items) it.rgb = decode(it.data), delete it.data;
    g.ref = g.items.findIndex(it => it.name === "reference");
    groups[key] = g;
    (waiting[key] || []).forEach(f => f());
    delete waiting[key];
  }
  function load(key, then) {
    if (groups[key]) return then();
    if (waiting[key]) return waiting[key].push(then);
    waiting[key] = [then];
    const s = document.createElement("script");
    s.src = key;
    s.onerror = () => { el("sbv-name").textContent = "could not load " + key; };
    document.head.appendChild(s);
  }
  function paint(canvas, g, i) {
    const it = g.items[i], w = g.w, h = g.h, n = w * h;
    canvas.width = w;
    canvas.height = h;
    const ctx = canvas.getContext("2d"), im = ctx.createImageData(w, h), d = im.data, x = it.rgb;
    if (state.err && g.ref >= 0) {
      const r = g.items[g.ref].rgb, s = g.scale * Math.pow(2, -state.ev);
      for (let p = 0; p < n; p++) {
        const q = 3 * p;
        const e = 0.2126 * (x[q] - r[q]) + 0.7152 * (x[q + 1] - r[q + 1]) + 0.0722 * (x[q + 2] - r[q + 2]);
        const t = Math.min(255, Math.max(0, Math.round(127.5 + 127.5 * e / s)));
        const c = lut[t];
        d[4 * p] = c[0]; d[4 * p + 1] = c[1]; d[4 * p + 2] = c[2]; d[4 * p + 3] = 255;
      }
    } else {
      const m = Math.pow(2, g.exposure + state.ev) * 4096;
      for (let p = 0; p < n; p++) {
        for (let c = 0; c < 3; c++) {
          const v = x[3 * p + c] * m;
          d[4 * p + c] = SRGB[v > 4096 ? 4096 : v > 0 ? v | 0 : 0];
        }
        d[4 * p + 3] = 255;
      }
    }
    ctx.putImageData(im, 0, 0);
    canvas.dataset.item = it.name;
  }
  function fit() {
    const g = groups[state.key], stage = el("sbv-stage");
    const z = Math.max(1, Math.floor(Math.min(stage.clientWidth / g.w, stage.clientHeight / g.h)));
    state.zoom = z;
    state.px = (stage.clientWidth - g.w * z) / 2;
    state.py = (stage.clientHeight - g.h * z) / 2;
  }
  function place() {
    const t = `translate(${state.px}px, ${state.py}px) scale(${state.zoom})`;
    el("sbv-a").style.transform = t;
    el("sbv-b").style.transform = t;
    el("sbv-zoom").textContent = `${state.zoom}×`;
    const stage = el("sbv-stage"), g = groups[state.key];
    // the split line at split_at % of the image's displayed width, in the image's own pixels
    const cut = state.split_at / 100 * g.w;
    el("sbv-b").style.clipPath = `inset(0 0 0 ${cut}px)`;
    el("sbv-b").hidden = !state.split;
    el("sbv-line").hidden = !state.split;
    el("sbv-line").style.left = `${state.px + cut * state.zoom}px`;
    stage.dataset.zoom = state.zoom;
  }
  function draw() {
    const g = groups[state.key];
    if (!g) return;
    const it = g.items[state.i];
    paint(el("sbv-a"), g, state.i);
    if (state.split) paint(el("sbv-b"), g, state.b);
    const err = state.err && g.ref >= 0;
    el("sbv-name").textContent = it.name + (state.split ? `  |  ${g.items[state.b].name} (right of the line)` : "");
    el("sbv-title").textContent = g.title;
    el("sbv-ev").value = state.ev;
    el("sbv-evtext").textContent = err ? `error scale ±${(g.scale * Math.pow(2, -state.ev)).toPrecision(2)}`
                                       : `${state.ev >= 0 ? "+" : "−"}${Math.abs(state.ev)} EV`;
    el("sbv-err").setAttribute("aria-pressed", String(err));
    el("sbv-err").disabled = g.ref < 0;
    el("sbv-rmse").textContent = it.rmse == null ? "" : `RMSE ${it.rmse.toPrecision(3)}`;
    const links = [];
    if (it.png) links.push(`<a href="${it.png}">PNG</a>`);
    if (it.exr) links.push(`<a href="${it.exr}">EXR</a>`);
    el("sbv-links").innerHTML = links.join(" · ");
    el("sbv-list").innerHTML = g.items.map((x, k) =>
      `<button type="button" data-k="${k}" class="${k === state.i ? "on" : ""}${k === state.b && state.split ? " b" : ""}"` +
      ` title="key ${k + 1}">${k + 1} ${x.name}</button>`).join("");
    el("sbv-bsel").innerHTML = g.items.map((x, k) =>
      `<option value="${k}"${k === state.b ? " selected" : ""}>${x.name}</option>`).join("");
    el("sbv-splitbox").checked = state.split;
    el("sbv-split").value = state.split_at;
    el("sbv-split").disabled = !state.split;
    place();
  }
  function open(key, item) {
    load(key, () => {
      const g = groups[key];
      state.key = key;
      state.i = Math.max(0, g.items.findIndex(it => it.name === item));
      state.b = g.ref >= 0 ? g.ref : (state.i + 1) % g.items.length;
      el("sbv").hidden = false;
      document.body.classList.add("sbv-open");
      draw();   // fills the toolbars first: the stage's size depends on them
      fit();
      place();
      el("sbv").focus();
    });
  }
  function close() {
    el("sbv").hidden = true;
    document.body.classList.remove("sbv-open");
  }
  function show(k) {
    const g = groups[state.key];
    state.i = (k + g.items.length) % g.items.length;
    draw();
  }
  function zoomBy(f, cx, cy) {
    const stage = el("sbv-stage");
    if (cx === undefined) { cx = stage.clientWidth / 2; cy = stage.clientHeight / 2; }
    const z = Math.min(64, Math.max(1, state.zoom * f));
    state.px = cx - (cx - state.px) * z / state.zoom;
    state.py = cy - (cy - state.py) * z / state.zoom;
    state.zoom = z;
    place();
  }
  function key(e) {
    if (el("sbv").hidden || e.target.tagName === "SELECT") return;
    const g = groups[state.key];
    const k = e.key;
    if (k === "Escape") close();
    else if (k === "ArrowRight" || k === "." || k === "n") show(state.i + 1);
    else if (k === "ArrowLeft" || k === "," || k === "p") show(state.i - 1);
    else if (/^[1-9]$/.test(k) && +k <= g.items.length) show(+k - 1);
    else if (k === "r" && g.ref >= 0) show(g.ref);
    else if (k === "e") { state.err = !state.err; draw(); }
    else if (k === "s") { state.split = !state.split; draw(); }
    else if (k === "+" || k === "=") zoomBy(2);
    else if (k === "-") zoomBy(0.5);
    else if (k === "0") { fit(); place(); }
    else if (k === "]") { state.ev = Math.min(8, state.ev + 0.5); draw(); }
    else if (k === "[") { state.ev = Math.max(-8, state.ev - 0.5); draw(); }
    else return;
    e.preventDefault();
  }
  function init() {
    const v = el("sbv");
    if (!v) return;
    lut = JSON.parse(v.dataset.lut);
    document.addEventListener("click", e => {
      const c = e.target.closest("[data-view]");
      if (c && !v.contains(c)) { e.preventDefault(); open(c.dataset.view, c.dataset.item); }
    });
    document.addEventListener("keydown", key);
    el("sbv-close").onclick = close;
    el("sbv-prev").onclick = () => show(state.i - 1);
    el("sbv-next").onclick = () => show(state.i + 1);
    el("sbv-ref").onclick = () => { const g = groups[state.key]; if (g.ref >= 0) show(g.ref); };
    el("sbv-err").onclick = () => { state.err = !state.err; draw(); };
    el("sbv-ev").oninput = e => { state.ev = parseFloat(e.target.value); draw(); };
    el("sbv-zin").onclick = () => zoomBy(2);
    el("sbv-zout").onclick = () => zoomBy(0.5);
    el("sbv-fit").onclick = () => { fit(); place(); };
    el("sbv-splitbox").onchange = e => { state.split = e.target.checked; draw(); };
    el("sbv-bsel").onchange = e => { state.b = +e.target.value; draw(); };
    el("sbv-split").oninput = e => { state.split_at = parseFloat(e.target.value); place(); };
    el("sbv-list").onclick = e => { const b = e.target.closest("button"); if (b) show(+b.dataset.k); };
    const stage = el("sbv-stage");
    stage.addEventListener("wheel", e => {
      e.preventDefault();
      const r = stage.getBoundingClientRect();
      zoomBy(e.deltaY < 0 ? 2 : 0.5, e.clientX - r.left, e.clientY - r.top);
    }, {passive: false});
    let drag = null;
    stage.addEventListener("pointerdown", e => { drag = [e.clientX, e.clientY, state.px, state.py]; });
    window.addEventListener("pointerup", () => { drag = null; });
    window.addEventListener("pointermove", e => {
      if (!drag) return;
      state.px = drag[2] + e.clientX - drag[0];
      state.py = drag[3] + e.clientY - drag[1];
      place();
    });
  }
  document.addEventListener("DOMContentLoaded", init);
  return {add, open, close, state, groups};
})();
