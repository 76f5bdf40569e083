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

/* ---------------- plots: plotly.js draws the page's plot specs (inline JSON) ----------------
   One spec per plot (harness/report/plots.py documents the format). A click on a legend
   entry hides that sampler (or renderer) in every plot of the section; plots are drawn
   when they come near the viewport, and the rest one per idle frame. */
const SBP = (function () {
  const src = document.getElementById("sb-plots");
  if (!src || typeof Plotly === "undefined") return null;
  const D = JSON.parse(src.textContent);
  const DASH = ["solid", "dash", "dot", "dashdot"], MARK = ["circle", "square", "triangle-up", "diamond"];
  const GREY = "#9a9a9a", FLAG = "#d62728";
  const hidden = {};                 // section -> Set of "label:X" / "renderer:Y"
  const drawn = new Map();           // plot id -> graph div
  const queue = [];
  const rs = r => { const i = D.renderers.indexOf(r); return i < 0 ? 0 : i % 4; };
  const colour = s => s.grey ? GREY : (D.colors[s.label] || "#000000");
  const lg10 = v => Math.log10(v);

  function isHidden(sec, meta) {
    const h = hidden[sec];
    if (!h || !meta) return false;
    return (meta.label != null && h.has("label:" + meta.label)) || (meta.renderer != null && h.has("renderer:" + meta.renderer));
  }
  function extent(panel, key) {
    let lo = Infinity, hi = -Infinity;
    const see = v => { if (v > 0 && isFinite(v)) { if (v < lo) lo = v; if (v > hi) hi = v; } };
    for (const s of panel.series) {
      if (s.type === "null") { if (key === "x") [s.observed, s.threshold].concat(s.q || []).forEach(see); continue; }
      const v = key === "x" ? s.x : s.type === "hline" ? [s.y] : s.y;
      if (Array.isArray(v)) v.forEach(see);
      if (key === "y" && s.lo) s.lo.forEach(see);
      if (key === "y" && s.hi) s.hi.forEach(see);
    }
    return [lo, hi];
  }
  function axisOf(p, key) {
    const log = p[key + "log"], range = p[key + "range"], ticks = p[key + "ticks"], labels = p[key + "ticklabels"];
    const a = {type: log ? "log" : "linear", zeroline: false, gridcolor: "#e6e6e6", linecolor: "#888",
               mirror: true, ticks: "outside", automargin: true, title: {font: {size: 12}}};
    if (range) a.range = log ? range.map(lg10) : range.slice();
    if (ticks) { a.tickvals = ticks; a.ticktext = labels || ticks.map(t => String(t)); }
    else if (log) {
      a.exponentformat = "power";
      const [lo, hi] = extent(p, key);   // over a decade: label the decades only (minor labels crowd)
      if (hi / lo > 12) a.dtick = 1;
      else if (lo > 0 && hi > lo) {      // under one: 1-2-5 ticks (plotly's own step there is linear
        let vals = [];                   // in the value, and its labels pile up at the top);
        for (const ms of [[1, 2, 5], [1, 2, 3, 5]]) {  // values past the axis' padded range are not drawn
          vals = [];
          for (let e = Math.floor(lg10(lo)) - 1; e <= Math.ceil(lg10(hi)); e++)
            for (const m of ms) { const v = m * Math.pow(10, e); if (v >= lo / 1.25 && v <= hi * 1.25) vals.push([m, e, v]); }
          if (vals.length >= 3) break;
        }
        if (vals.length >= 2) {
          a.tickvals = vals.map(t => t[2]);
          a.ticktext = vals.map(([m, e, v]) => e < -3 || e > 4 ? (m === 1 ? "" : m + "×") + "10<sup>" + String(e).replace("-", "\u2212") + "</sup>" : String(+v.toPrecision(3)));
        }
      }
    }
    return a;
  }
  function xExtent(panel) {
    let lo = Infinity, hi = -Infinity;
    for (const s of panel.series) if (s.x && Array.isArray(s.x)) for (const v of s.x) { if (v < lo) lo = v; if (v > hi) hi = v; }
    if (panel.xrange) { lo = panel.xrange[0]; hi = panel.xrange[1]; }
    return [lo, hi];
  }
  function traces(spec, panel, k, sec) {
    const xa = k ? "x" + (k + 1) : "x", ya = k ? "y" + (k + 1) : "y";
    const out = [], notes = [];
    const single = spec.panels.length === 1;
    for (const s of panel.series) {
      const meta = {label: s.label, renderer: s.renderer};
      const base = {xaxis: xa, yaxis: ya, meta: meta, legendgroup: s.label != null ? "label:" + s.label : undefined,
                    name: s.name || s.label || "", showlegend: !!s.legend && s.label != null && spec.legend !== false,
                    hoverlabel: {align: "left"}};
      const text = Array.isArray(s.hover) ? s.hover : undefined;
      const tmpl = text ? "%{text}<extra></extra>" : (typeof s.hover === "string" ? s.hover + "<extra></extra>" : undefined);
      const c = colour(s), st = rs(s.renderer);
      if (s.type === "null") {
        if (s.q) out.push(Object.assign({}, base, {type: "box", orientation: "h", y: [s.y], q1: [s.q[1]], median: [s.q[2]],
          q3: [s.q[3]], lowerfence: [s.q[0]], upperfence: [s.q[4]], fillcolor: "#e3e3e3", boxpoints: false,
          line: {color: "#777", width: 1}, width: 0.5, hoverinfo: "skip", showlegend: false}));
        out.push(Object.assign({}, base, {type: "scatter", mode: "markers", x: [s.observed, s.threshold], y: [s.y, s.y],
          text: [s.hover, s.hover], hovertemplate: "%{text}<extra></extra>",
          marker: {symbol: [s.flag ? "x" : "circle", "line-ns-open"], size: [s.flag ? 11 : 8, 16],
                   color: [s.flag ? FLAG : c, "#000"], line: {width: [s.flag ? 1 : 0, 2], color: "#000"}},
          showlegend: !!s.legend}));
        continue;
      }
      if (s.type === "hline") {
        const [x0, x1] = xExtent(panel);
        out.push(Object.assign({}, base, {type: "scatter", mode: "lines", x: [x0, x1], y: [s.y, s.y], showlegend: false,
          line: {color: "rgba(0,0,0,0.6)", width: 1.2, dash: DASH[st]}, hovertemplate: s.hover + "<extra></extra>",
          legendgroup: undefined, meta: {renderer: s.renderer}}));
        notes.push({xref: xa + " domain", yref: ya, x: 0.01, y: panel.ylog ? lg10(s.y) : s.y, text: s.text,
                    showarrow: false, xanchor: "left", yanchor: s.below ? "top" : "bottom", font: {size: 10, color: "#444"}});
        continue;
      }
      if (s.type === "guide") {
        out.push(Object.assign({}, base, {type: "scatter", mode: "lines", x: s.x, y: s.y, showlegend: false,
          line: {color: "#8c8c8c", width: 1, dash: "dash"}, hovertemplate: s.hover + "<extra></extra>",
          legendgroup: undefined, meta: {}}));
        const xl = s.x[s.x.length - 1], yl = s.y[s.y.length - 1];
        notes.push({xref: xa, yref: ya, x: panel.xlog ? lg10(xl) : xl, y: panel.ylog ? lg10(yl) : yl, text: s.text,
                    showarrow: false, xanchor: "left", xshift: 3, font: {size: 10, color: "#666"}});
        continue;
      }
      if (s.type === "band") {
        out.push(Object.assign({}, base, {type: "scatter", mode: "lines", x: s.x, y: s.lo, line: {width: 0},
          hoverinfo: "skip", showlegend: false}));
        out.push(Object.assign({}, base, {type: "scatter", mode: "lines", x: s.x, y: s.hi, line: {width: 0},
          fill: "tonexty", fillcolor: c + "26", hoverinfo: "skip", showlegend: false}));
        continue;
      }
      const t = Object.assign({}, base, {type: "scatter", x: s.x, y: s.y, text: text, hovertemplate: tmpl});
      if (s.type === "points") {
        t.mode = "markers";
        const n = s.n || s.x.length;
        t.marker = {color: c, size: s.small ? Math.max(2, Math.min(7, 36 / Math.sqrt(n))) : 9, symbol: MARK[st]};
        if (s.small) { t.hoverinfo = "skip"; delete t.hovertemplate; }
      } else {
        t.mode = s.marker === false ? "lines" : "lines+markers";
        t.line = {color: c, width: s.grey ? 1.2 : 1.8, dash: s.dash || DASH[st]};
        t.marker = {color: c, size: 6, symbol: MARK[st]};
      }
      if (s.lo && s.hi) {
        t.error_y = {type: "data", symmetric: false, array: s.hi.map((h, i) => h - s.y[i]),
                     arrayminus: s.lo.map((l, i) => s.y[i] - l), color: c, thickness: 1.2, width: 3};
      }
      out.push(t);
    }
    if (single && spec.legend !== false && (spec.renderers_used || []).length > 1) {
      for (const r of spec.renderers_used) {
        out.push({type: "scatter", x: [null], y: [null], mode: "lines+markers", name: "renderer: " + r, xaxis: xa, yaxis: ya,
                  line: {color: "#555", dash: DASH[rs(r)], width: 1.5}, marker: {color: "#555", symbol: MARK[rs(r)], size: 6},
                  legendgroup: "renderer:" + r, meta: {renderer: r, key: "renderer:" + r}, hoverinfo: "skip"});
      }
    }
    if (panel.note) notes.push({xref: xa + " domain", yref: ya + " domain", x: 0.97, y: 0.95, text: panel.note,
                                showarrow: false, xanchor: "right", yanchor: "top", font: {size: 10, color: "#555"}});
    for (const t of out) if (isHidden(sec, t.meta)) t.visible = "legendonly";
    return [out, notes];
  }
  const MODEBAR = 24;
  function figure(spec) {
    const sec = spec.section, panels = spec.panels, n = panels.length;
    const ncol = n > 1 ? (spec.columns || n) : 1, nrow = Math.ceil(n / ncol);
    const gx = n > 1 ? (spec.kind === "null" ? 0.025 : 0.09) : 0, gy = nrow > 1 ? 0.12 / nrow + 0.04 : 0;
    // the top MODEBAR px are the modebar's row (always shown where the device has no hover):
    // the title and the panels' titles start below it instead of under its buttons
    const layout = {margin: {l: n > 1 && spec.ylabel ? 84 : 60, r: 12, t: MODEBAR + (spec.kind === "null" ? 72 : n > 1 ? 58 : 34), b: 46}, font: {size: 12, family: "system-ui, sans-serif"},
                    plot_bgcolor: "#fff", paper_bgcolor: "#fff", hovermode: "closest", annotations: [],
                    title: {text: spec.title, font: {size: 13}, x: 0.01, xanchor: "left", y: 1, yanchor: "top", pad: {t: MODEBAR + 6}},
                    legend: {title: {text: spec.legend_title || ""}, font: {size: 11}, tracegroupgap: 2}};
    let data = [];
    panels.forEach((p, k) => {
      const r = Math.floor(k / ncol), c = k % ncol;
      const w = (1 - gx * (ncol - 1)) / ncol, h = (1 - gy * (nrow - 1)) / nrow;
      const x0 = c * (w + gx), y1 = 1 - r * (h + gy);
      const xa = axisOf(p, "x"), ya = axisOf(p, "y");
      xa.domain = [x0, x0 + w]; ya.domain = [y1 - h, y1];
      const sfx = k ? String(k + 1) : "";
      xa.anchor = "y" + sfx; ya.anchor = "x" + sfx;
      if (k && spec.sharex) xa.matches = "x";
      if (k && spec.sharey) ya.matches = "y";
      if ((spec.kind === "null" || spec.sharey) && c) ya.showticklabels = false;
      if (p.square) { xa.constrain = "domain"; ya.scaleanchor = "x" + sfx; ya.scaleratio = 1; }
      const xt = p.xlabel || (spec.sharex && r === nrow - 1 ? "" : ""), yt = p.ylabel || "";
      xa.title.text = xt; ya.title.text = yt;
      layout["xaxis" + sfx] = xa; layout["yaxis" + sfx] = ya;
      if (n > 1 && p.title) layout.annotations.push({text: p.title, xref: "x" + sfx + " domain", yref: "y" + sfx + " domain",
        x: 0.5, y: 1.0, yanchor: "bottom", showarrow: false, font: {size: 11}});
      const [tr, notes] = traces(spec, p, k, sec);
      data = data.concat(tr);
      layout.annotations = layout.annotations.concat(notes);
    });
    if (n > 1 && spec.xlabel) layout.annotations.push({text: spec.xlabel, xref: "paper", yref: "paper", x: 0.5, y: -0.02,
      yanchor: "top", yshift: -22, showarrow: false, font: {size: 12}});
    if (n > 1 && spec.ylabel) layout.annotations.push({text: spec.ylabel, xref: "paper", yref: "paper", x: 0, xshift: -72,
      y: 0.5, textangle: -90, showarrow: false, font: {size: 12}});
    const square = panels.every(p => p.square);
    layout.height = MODEBAR + (spec.kind === "null" ? 110 + 26 * Math.max(...panels.map(p => (p.yticklabels || []).length)) :
      n > 1 ? (square ? 60 + 250 * nrow : 70 + 210 * nrow) : 390);
    layout.showlegend = spec.legend !== false && data.some(t => t.showlegend !== false && t.name);
    return [data, layout];
  }
  function draw(div) {
    const id = div.dataset.plot, spec = D.plots[id];
    if (!spec || drawn.has(id)) return;
    const [data, layout] = figure(spec);
    div.style.height = layout.height + "px";   // a responsive resize keeps the plot's own height
    drawn.set(id, div);
    Plotly.newPlot(div, data, layout, {displaylogo: false, responsive: true,
      modeBarButtonsToRemove: ["select2d", "lasso2d"], toImageButtonOptions: {format: "svg", filename: id}});
    div.on("plotly_legendclick", ev => {
      const t = ev.data[ev.curveNumber], m = t.meta || {};
      const key = m.key || (m.label != null ? "label:" + m.label : m.renderer != null ? "renderer:" + m.renderer : null);
      if (key) toggle(spec.section, key);
      return false;
    });
    div.on("plotly_legenddoubleclick", () => false);
  }
  function toggle(sec, key) {
    const h = hidden[sec] || (hidden[sec] = new Set());
    if (h.has(key)) h.delete(key); else h.add(key);
    for (const [id, div] of drawn) {
      if (D.plots[id].section !== sec) continue;
      Plotly.restyle(div, {visible: div.data.map(t => isHidden(sec, t.meta) ? "legendonly" : true)});
    }
  }
  function drawAll() { for (const div of document.querySelectorAll("div.plot[data-plot]")) draw(div); }
  function idle() {
    const div = queue.shift();
    if (!div) return;
    draw(div);
    setTimeout(idle, 0);
  }
  function init() {
    const divs = Array.from(document.querySelectorAll("div.plot[data-plot]"));
    if ("IntersectionObserver" in window) {
      const io = new IntersectionObserver(es => { for (const e of es) if (e.isIntersecting) { draw(e.target); io.unobserve(e.target); } },
                                          {rootMargin: "800px 0px"});
      divs.forEach(d => io.observe(d));
    }
    queue.push(...divs);
    setTimeout(idle, 50);
  }
  document.addEventListener("DOMContentLoaded", init);
  return {draw, drawAll, toggle, hidden, drawn, pending: () => document.querySelectorAll("div.plot[data-plot]").length - drawn.size,
          specs: D.plots};
})();
