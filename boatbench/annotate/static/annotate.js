// boatbench annotate: the page. The server holds the labels; every change is one POST /api/action.
// Image coordinates are pixels of the frame (x right, y down); the canvas shows the frame at `scale`.
"use strict";
(function () {
  const view = document.getElementById("view");
  const ctx = view.getContext("2d");
  const timeline = document.getElementById("timeline");
  const el = (id) => document.getElementById(id);
  const HANDLE = 7;          // screen px around a corner that grabs it
  const DRAG_MIN = 4;        // screen px of motion that makes a drag (else a click)

  const st = {
    state: null, row: 0, frame: null, img: new Image(), imgRow: -1, scale: 1,
    selected: null,          // track id
    mode: "ready",           // ready | yaw-stern | yaw-bow | merge
    stern: null, drag: null,
    queue: Promise.resolve(),   // user actions run one after the other, in order
  };

  function setStatus(text, isError) {
    const s = el("status");
    s.textContent = text || "";
    s.className = isError ? "error" : "";
  }

  function setMode(mode, text) {
    st.mode = mode;
    el("mode").textContent = text || mode;
    if (mode !== "yaw-bow") st.stern = null;
  }

  async function getJSON(url) {
    const r = await fetch(url, { credentials: "same-origin" });
    const body = await r.json();
    if (!r.ok) throw new Error(body.error || r.statusText);
    return body;
  }

  async function act(body) {
    const r = await fetch("/api/action", {
      method: "POST", credentials: "same-origin",
      headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
    });
    const out = await r.json();
    if (!r.ok) { setStatus("error: " + (out.error || r.statusText), true); await refresh(false); return null; }
    el("saved").textContent = "saved " + new Date().toLocaleTimeString();
    await refresh(false);
    return out;
  }

  function color(track) {
    const hue = (track * 137.508) % 360;
    return `hsl(${hue}, 85%, 60%)`;
  }

  // --- loading ------------------------------------------------------------------------------
  async function refresh(carry) {
    st.state = await getJSON("/api/state");
    st.frame = await getJSON(`/api/frame/${st.row}?carry=${carry ? 1 : 0}`);
    if (st.imgRow !== st.row) {
      await new Promise((resolve) => {
        st.img.onload = resolve; st.img.onerror = resolve;
        st.img.src = `/frame/${st.row}`;
      });
      st.imgRow = st.row;
    }
    if (st.selected !== null && !(String(st.selected) in st.state.tracks)) st.selected = null;
    layout(); draw(); panel();
    document.body.dataset.version = String(st.state.version);
    document.body.dataset.row = String(st.row);
  }

  async function go(row) {
    const n = st.state.frames.length;
    row = Math.max(0, Math.min(n - 1, row));
    const forward = row > st.row;
    st.row = row;
    setMode("ready");
    await refresh(forward);
  }

  // --- drawing ------------------------------------------------------------------------------
  function layout() {
    const W = st.state.width, H = st.state.height;
    const room = el("stage").clientWidth || W;
    const tall = Math.max(200, window.innerHeight - 120);
    st.scale = Math.max(0.1, Math.min(room / W, tall / H, 4));
    const cw = Math.round(W * st.scale), ch = Math.round(H * st.scale);
    if (view.width !== cw || view.height !== ch) { view.width = cw; view.height = ch; }
    view.dataset.scale = String(st.scale);
  }

  function boxesShown() {
    const boxes = st.frame ? st.frame.boxes.slice() : [];
    if (st.drag && st.drag.kind !== "draw" && st.drag.moved) {
      const b = boxes.find((o) => o.track === st.drag.track);
      if (b) b.bbox = st.drag.bbox;
    }
    return boxes;
  }

  function arrow(a, col) {
    const s = st.scale;
    const [x0, y0, x1, y1] = a.map((v) => v * s);
    const ang = Math.atan2(y1 - y0, x1 - x0), head = Math.max(6, Math.min(14, Math.hypot(x1 - x0, y1 - y0) / 3));
    for (const [w, c] of [[4, "rgba(0,0,0,.7)"], [2, col]]) {
      ctx.strokeStyle = c; ctx.lineWidth = w; ctx.setLineDash([]);
      ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x1, y1);
      ctx.lineTo(x1 - head * Math.cos(ang - 0.45), y1 - head * Math.sin(ang - 0.45));
      ctx.moveTo(x1, y1);
      ctx.lineTo(x1 - head * Math.cos(ang + 0.45), y1 - head * Math.sin(ang + 0.45));
      ctx.stroke();
    }
  }

  function draw() {
    const s = st.scale;
    ctx.clearRect(0, 0, view.width, view.height);
    if (st.img.complete && st.img.naturalWidth) ctx.drawImage(st.img, 0, 0, view.width, view.height);
    for (const b of boxesShown()) {
      const [x, y, w, h] = b.bbox.map((v) => v * s);
      const col = color(b.track), sel = b.track === st.selected;
      ctx.strokeStyle = col;
      ctx.lineWidth = b.kind === "key" ? (sel ? 3 : 2) : (sel ? 2 : 1);
      ctx.setLineDash(b.kind === "proposal" ? [5, 4] : []);
      ctx.globalAlpha = b.kind === "interpolated" && !sel ? 0.8 : 1;
      ctx.strokeRect(x, y, w, h);
      ctx.globalAlpha = 1;
      ctx.setLineDash([]);
      if (sel) {
        ctx.fillStyle = col;
        for (const [cx, cy] of [[x, y], [x + w, y], [x, y + h], [x + w, y + h]]) ctx.fillRect(cx - 3, cy - 3, 6, 6);
      }
      if (b.arrow) arrow(b.arrow, "#ffe066");
      const tag = `#${b.track}${b.yaw !== null ? " " + b.yaw.toFixed(0) + "°" : ""}${b.ignore ? " ign" : ""}`;
      ctx.font = "12px system-ui, sans-serif";
      const tw = ctx.measureText(tag).width;
      ctx.fillStyle = "rgba(0,0,0,.6)"; ctx.fillRect(x, Math.max(0, y - 15), tw + 6, 14);
      ctx.fillStyle = col; ctx.fillText(tag, x + 3, Math.max(11, y - 4));
    }
    if (st.drag && st.drag.kind === "draw" && st.drag.moved) {
      const [x, y, w, h] = st.drag.bbox.map((v) => v * s);
      ctx.strokeStyle = "#fff"; ctx.lineWidth = 1; ctx.setLineDash([3, 3]); ctx.strokeRect(x, y, w, h); ctx.setLineDash([]);
    }
    if (st.stern) {
      ctx.fillStyle = "#ff5c8a";
      ctx.beginPath(); ctx.arc(st.stern[0] * s, st.stern[1] * s, 4, 0, 2 * Math.PI); ctx.fill();
    }
    drawTimeline();
  }

  function drawTimeline() {
    const S = st.state, n = S.frames.length;
    const w = timeline.clientWidth || 600;
    if (timeline.width !== w) timeline.width = w;
    const c = timeline.getContext("2d"), cell = w / n;
    c.clearRect(0, 0, w, timeline.height);
    for (let i = 0; i < n; i++) {
      if (S.labelled[i]) { c.fillStyle = "#2f9e5b"; c.fillRect(i * cell, 3, Math.max(1, cell), 8); }
      if (S.keyframes[i]) { c.fillStyle = "#0b2416"; c.fillRect(i * cell + cell / 2 - 1, 0, 2, 14); }
    }
    c.fillStyle = "#ff5c5c"; c.fillRect(st.row * cell, 0, Math.max(2, cell), 14);
  }

  function panel() {
    const S = st.state, F = st.frame;
    el("frame-no").textContent = String(F.frame);
    el("frame-pos").textContent = `(${st.row + 1} of ${S.frames.length})`;
    el("progress-bar").style.width = `${(100 * S.done / Math.max(1, S.total)).toFixed(1)}%`;
    el("progress-text").textContent = `${S.done} / ${S.total} frames labelled`;
    const cam = F.camera;
    el("camera").textContent = `this frame: pitch ${cam.pitch.toFixed(1)}° (${cam.source}), roll ${cam.roll.toFixed(1)}°`;
    if (document.activeElement !== el("pitch")) el("pitch").value = String(S.default_pitch);
    const sel = F.boxes.find((b) => b.track === st.selected);
    el("selected").textContent = st.selected === null ? "none (the next box starts a new track)" :
      `track #${st.selected}: ` + (sel ? `${sel.kind} box, yaw ${sel.yaw === null ? "not set" : sel.yaw.toFixed(1) + "°"}`
        : "no box in this frame (click a boat to add one)");
    const ul = el("tracks");
    ul.textContent = "";
    for (const [t, [a, b]] of Object.entries(S.tracks)) {
      const li = document.createElement("li");
      const sw = document.createElement("span");
      sw.className = "swatch"; sw.style.background = color(Number(t));
      li.appendChild(sw);
      li.appendChild(document.createTextNode(`#${t}  frames ${a}–${b}`));
      if (Number(t) === st.selected) li.className = "sel";
      li.dataset.track = t;
      li.addEventListener("click", () => { st.selected = Number(t); draw(); panel(); });
      ul.appendChild(li);
    }
  }

  // --- pointer ------------------------------------------------------------------------------
  function imagePoint(ev) {
    const r = view.getBoundingClientRect();
    return [(ev.clientX - r.left) / st.scale, (ev.clientY - r.top) / st.scale];
  }

  function hit(p) {
    const tol = HANDLE / st.scale;
    const boxes = boxesShown();
    // the selected box first (its corners), then the smallest box holding the point
    const order = boxes.slice().sort((a, b) => (b.track === st.selected) - (a.track === st.selected));
    for (const b of order) {
      const [x, y, w, h] = b.bbox;
      const corners = [[x, y, "tl"], [x + w, y, "tr"], [x, y + h, "bl"], [x + w, y + h, "br"]];
      if (b.track === st.selected)
        for (const [cx, cy, name] of corners)
          if (Math.abs(p[0] - cx) <= tol && Math.abs(p[1] - cy) <= tol) return { box: b, corner: name };
    }
    let best = null;
    for (const b of boxes) {
      const [x, y, w, h] = b.bbox;
      if (p[0] >= x - tol / 2 && p[0] <= x + w + tol / 2 && p[1] >= y - tol / 2 && p[1] <= y + h + tol / 2)
        if (!best || w * h < best.box.bbox[2] * best.box.bbox[3]) best = { box: b, corner: null };
    }
    return best;
  }

  // a new box joins the selected track where that track has no box here or only the tracker's proposal
  function trackForNewBox() {
    if (st.selected === null) return null;
    const here = st.frame.boxes.find((b) => b.track === st.selected);
    return !here || here.kind === "proposal" ? st.selected : null;
  }

  view.addEventListener("mousedown", (ev) => {
    if (ev.button !== 0) return;
    const p = imagePoint(ev);
    const h = hit(p);
    if (st.mode === "yaw-stern" || st.mode === "yaw-bow" || st.mode === "merge") {
      st.drag = { kind: "click", start: p, screen: [ev.clientX, ev.clientY], moved: false, hit: h };
      return;
    }
    if (h) {
      st.selected = h.box.track;
      st.drag = { kind: h.corner ? "resize" : "move", corner: h.corner, track: h.box.track, start: p,
                  orig: h.box.bbox.slice(), bbox: h.box.bbox.slice(), screen: [ev.clientX, ev.clientY], moved: false };
      draw(); panel();
    } else {
      st.drag = { kind: "draw", start: p, bbox: [p[0], p[1], 0, 0], screen: [ev.clientX, ev.clientY], moved: false };
    }
  });

  window.addEventListener("mousemove", (ev) => {
    const d = st.drag;
    if (!d) return;
    if (!d.moved && Math.hypot(ev.clientX - d.screen[0], ev.clientY - d.screen[1]) < DRAG_MIN) return;
    d.moved = true;
    const p = imagePoint(ev), W = st.state.width, H = st.state.height;
    const clampX = (v) => Math.max(0, Math.min(W, v)), clampY = (v) => Math.max(0, Math.min(H, v));
    if (d.kind === "draw") {
      const x0 = clampX(Math.min(d.start[0], p[0])), y0 = clampY(Math.min(d.start[1], p[1]));
      const x1 = clampX(Math.max(d.start[0], p[0])), y1 = clampY(Math.max(d.start[1], p[1]));
      d.bbox = [x0, y0, x1 - x0, y1 - y0];
    } else if (d.kind === "move") {
      const [x, y, w, h] = d.orig;
      const nx = Math.max(0, Math.min(W - w, x + p[0] - d.start[0])), ny = Math.max(0, Math.min(H - h, y + p[1] - d.start[1]));
      d.bbox = [nx, ny, w, h];
    } else if (d.kind === "resize") {
      let [x0, y0] = d.orig, x1 = d.orig[0] + d.orig[2], y1 = d.orig[1] + d.orig[3];
      if (d.corner.includes("l")) x0 = clampX(p[0]); else x1 = clampX(p[0]);
      if (d.corner.includes("t")) y0 = clampY(p[1]); else y1 = clampY(p[1]);
      d.bbox = [Math.min(x0, x1), Math.min(y0, y1), Math.abs(x1 - x0), Math.abs(y1 - y0)];
    }
    draw();
  });

  window.addEventListener("mouseup", async (ev) => {
    const d = st.drag;
    if (!d) return;
    st.drag = null;
    const p = imagePoint(ev);
    enqueue(async () => {
      if (d.kind === "click") await modeClick(d.moved ? p : d.start, d.hit);
      else if (d.kind === "draw" && d.moved) {
        if (d.bbox[2] >= 1 && d.bbox[3] >= 1) {
          const out = await act({ op: "set_box", frame: st.frame.frame, bbox: d.bbox, track: trackForNewBox() });
          if (out) { st.selected = out.result.track; setStatus(`track #${st.selected}: box drawn`); }
        }
      } else if (d.kind === "draw") {
        setStatus("finding the boat ...");
        const out = await act({ op: "click", frame: st.frame.frame, x: d.start[0], y: d.start[1], track: trackForNewBox() });
        if (out) { st.selected = out.result.track; setStatus(`track #${st.selected}: box from the click (drag to correct)`); }
      } else if (d.moved) {
        const out = await act({ op: "set_box", frame: st.frame.frame, bbox: d.bbox, track: d.track });
        if (out) setStatus(`track #${d.track}: keyframe set`);
      }
    });
  });

  // document.body.dataset.idle is "1" when no user action is waiting or running (scripts wait on it)
  let pending = 0;
  function enqueue(job) {
    pending += 1;
    document.body.dataset.idle = "0";
    st.queue = st.queue.then(job).catch((e) => setStatus("error: " + e.message, true)).then(() => {
      pending -= 1;
      draw(); panel();
      if (pending === 0) document.body.dataset.idle = "1";
    });
  }

  async function modeClick(p, h) {
    if (st.mode === "yaw-stern") {
      st.stern = p; setMode("yaw-bow", "yaw: now click the bow"); st.stern = p; draw();
    } else if (st.mode === "yaw-bow") {
      const stern = st.stern;
      setMode("ready");
      const out = await act({ op: "yaw", frame: st.frame.frame, track: st.selected, stern: stern, bow: p });
      if (out) setStatus(`track #${st.selected}: yaw ${out.result.yaw.toFixed(1)}°`);
    } else if (st.mode === "merge") {
      setMode("ready");
      if (!h) { setStatus("merge: click a box of the track to merge in", true); return; }
      const out = await act({ op: "merge", into: st.selected, other: h.box.track });
      if (out) setStatus(`track #${h.box.track} merged into #${st.selected}`);
    }
  }

  // --- keys ---------------------------------------------------------------------------------
  function selectedBox() { return st.frame.boxes.find((b) => b.track === st.selected) || null; }

  function need(what) {
    if (st.selected === null) { setStatus(`${what}: select a box first (click it or Tab)`, true); return false; }
    return true;
  }

  // one entry per key: [test(ev), action]; the default action of a handled key is stopped at once
  function act2(body, ok) { return async () => { const o = await act(body()); if (o && ok) ok(o); }; }
  const KEYS = [
    [(e, c) => c && /^z$/i.test(e.key) && !e.shiftKey, act2(() => ({ op: "undo" }), (o) => setStatus(o.result.undone ? "undone" : "nothing to undo"))],
    [(e, c) => c && (/^y$/i.test(e.key) || (/^z$/i.test(e.key) && e.shiftKey)), act2(() => ({ op: "redo" }), (o) => setStatus(o.result.redone ? "redone" : "nothing to redo"))],
    [(e, c) => c && /^s$/i.test(e.key), act2(() => ({ op: "save" }), (o) => setStatus("saved to " + o.result.saved))],
    [(e, c) => c, null],
    [(e) => e.key === "ArrowRight" && e.shiftKey, () => go(st.row + st.state.step)],
    [(e) => e.key === "ArrowLeft" && e.shiftKey, () => go(st.row - st.state.step)],
    [(e) => e.key === "ArrowRight" || /^d$/i.test(e.key), () => go(st.row + 1)],
    [(e) => e.key === "ArrowLeft" || /^a$/i.test(e.key), () => go(st.row - 1)],
    [(e) => e.key === "PageDown", () => go(st.row + st.state.step)],
    [(e) => e.key === "PageUp", () => go(st.row - st.state.step)],
    [(e) => e.key === "Home", () => go(0)],
    [(e) => e.key === "End", () => go(st.state.frames.length - 1)],
    [(e) => e.key === "Enter", act2(() => ({ op: "accept", frame: st.frame.frame }), (o) => setStatus(`${o.result.accepted} tracker box(es) accepted as keyframes`))],
    [(e) => e.key === "Escape" || /^n$/i.test(e.key), async (e) => {
      const idle = st.mode === "ready"; setMode("ready"); if (e.key !== "Escape" || idle) st.selected = null; setStatus(""); }],
    [(e) => e.key === "Tab", async () => {
      const bs = st.frame.boxes;
      if (bs.length) { const i = bs.findIndex((b) => b.track === st.selected); st.selected = bs[(i + 1) % bs.length].track; } }],
    [(e) => /^y$/i.test(e.key), async () => {
      if (!need("yaw")) return;
      if (!selectedBox()) setStatus("yaw: the selected track has no box in this frame", true);
      else setMode("yaw-stern", "yaw: click the stern"); }],
    [(e) => /^m$/i.test(e.key), async () => { if (need("merge")) setMode("merge", `merge into #${st.selected}: click a box`); }],
    [(e) => /^s$/i.test(e.key), async () => {
      if (!need("split")) return;
      const o = await act({ op: "split", track: st.selected, frame: st.frame.frame });
      if (o) { setStatus(`frames from ${st.frame.frame} on are track #${o.result.track}`); st.selected = o.result.track; } }],
    [(e) => /^k$/i.test(e.key), async () => {
      const b = selectedBox();
      if (!need("keyframe") || !b) return;
      const o = await act({ op: "set_box", frame: st.frame.frame, bbox: b.bbox, track: b.track });
      if (o) setStatus(`track #${b.track}: keyframe set`); }],
    [(e) => /^i$/i.test(e.key), async () => {
      if (!need("ignore")) return;
      const o = await act({ op: "ignore", frame: st.frame.frame, track: st.selected });
      if (o) setStatus(o.result.ignore ? "ignored" : "counts again"); }],
    [(e) => /^u$/i.test(e.key), async () => {
      if (!need("yaw")) return;
      const o = await act({ op: "clear_yaw", frame: st.frame.frame, track: st.selected });
      if (o) setStatus("yaw removed"); }],
    [(e) => e.key === "Delete" || e.key === "Backspace", async (e) => {
      if (!need("delete")) return;
      if (e.shiftKey) {
        const o = await act({ op: "delete_track", track: st.selected });
        if (o) { setStatus(`track #${st.selected} deleted`); st.selected = null; }
      } else {
        const o = await act({ op: "delete_box", frame: st.frame.frame, track: st.selected });
        if (o) setStatus(`${o.result} deleted`);
      } }],
    [(e) => e.key === "?", async () => el("help").classList.toggle("hidden")],
  ];

  document.addEventListener("keydown", async (ev) => {
    if (ev.target && ev.target.tagName === "INPUT") return;
    const ctrl = ev.ctrlKey || ev.metaKey;
    const entry = KEYS.find(([test]) => test(ev, ctrl));
    if (!entry || !entry[1]) return;
    ev.preventDefault();
    const snapshot = { key: ev.key, shiftKey: ev.shiftKey };
    enqueue(() => entry[1](snapshot));
  });

  timeline.addEventListener("click", (ev) => {
    const r = timeline.getBoundingClientRect();
    const n = st.state.frames.length;
    go(Math.floor((ev.clientX - r.left) / r.width * n));
  });
  el("pitch-set").addEventListener("click", async () => {
    const v = Number(el("pitch").value);
    const o = await act({ op: "pitch", pitch: v });
    if (o) setStatus(`pitch ${v}° for frames without metadata`);
  });
  el("undo").addEventListener("click", () => act({ op: "undo" }));
  el("redo").addEventListener("click", () => act({ op: "redo" }));
  el("save").addEventListener("click", async () => { const o = await act({ op: "save" }); if (o) setStatus("saved to " + o.result.saved); });
  el("help-toggle").addEventListener("click", () => el("help").classList.toggle("hidden"));
  window.addEventListener("resize", () => { if (st.state) { layout(); draw(); } });

  refresh(false).then(() => { document.body.dataset.ready = "1"; document.body.dataset.idle = "1"; })
    .catch((e) => setStatus("error: " + e.message, true));
})();
