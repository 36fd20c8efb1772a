/* safestop replay viewer: draws one recorded run with three.js (the global THREE of the
 * bundled three-replay.min.js). Reads the scene from <script id="replay-data">, written by
 * safestop.replay. Plain browser JavaScript, no build step: edit and re-run
 * 'safestop replay'. Every THREE.<name> used here must be exported by assets/entry.mjs.
 */
(function () {
  "use strict";
  const D = JSON.parse(document.getElementById("replay-data").textContent);
  const S = D.samples;
  const N = S.n;
  const NSSL = D.robot.ssl_radii.length;
  const NPTS = D.robot.point_frames.length;
  const NH = D.human.radii.length;
  const NQ = D.robot.n_joints;
  const api = { ready: false, firstFrameMs: null, nSamples: N, rate: D.rate, nJoints: NQ, nSSL: NSSL,
                nHuman: NH, stateColors: D.state_colors, stops: D.stops };
  window.safestopReplay = api;

  // ---- the 3D scene ------------------------------------------------------------------
  const view = document.getElementById("view");
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
  view.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xf4f5f7);
  const camera = new THREE.PerspectiveCamera(40, 1, 0.02, 100);
  camera.up.set(0, 0, 1);  // the robot's world frame is z-up
  scene.add(new THREE.HemisphereLight(0xffffff, 0x8090a0, 2.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(2, -3, 5);
  scene.add(sun);

  const UP = new THREE.Vector3(0, 1, 0);
  const cylGeo = new THREE.CylinderGeometry(1, 1, 1, 28, 1, true);
  cylGeo.translate(0, 0.5, 0);  // from y = 0 to y = 1
  const capGeo = new THREE.SphereGeometry(1, 28, 14, 0, Math.PI * 2, 0, Math.PI / 2);  // upper half

  // A capsule (SSL) drawn as an open cylinder and two half-spheres, so that a translucent
  // zone has no doubly blended overlaps; set(a, b, r) moves it.
  function Capsule(material) {
    this.group = new THREE.Group();
    this.cyl = new THREE.Mesh(cylGeo, material);
    this.top = new THREE.Mesh(capGeo, material);
    this.bottom = new THREE.Mesh(capGeo, material);
    this.bottom.rotation.x = Math.PI;
    this.group.add(this.cyl, this.top, this.bottom);
    this.material = material;
    this.dir = new THREE.Vector3();
    this.radius = 0;
  }
  Capsule.prototype.set = function (ax, ay, az, bx, by, bz, r) {
    const g = this.group;
    g.position.set(ax, ay, az);
    this.dir.set(bx - ax, by - ay, bz - az);
    let len = this.dir.length();
    if (len > 1e-9) g.quaternion.setFromUnitVectors(UP, this.dir.multiplyScalar(1 / len));
    len = Math.max(len, 1e-6);
    r = Math.max(r, 1e-6);
    this.radius = r;
    this.cyl.scale.set(r, len, r);
    this.top.position.set(0, len, 0);
    this.top.scale.set(r, r, r);
    this.bottom.scale.set(r, r, r);
  };
  Capsule.prototype.ends = function () {
    this.group.updateMatrixWorld(true);
    const a = new THREE.Vector3().setFromMatrixPosition(this.group.matrixWorld);
    const b = new THREE.Vector3().setFromMatrixPosition(this.top.matrixWorld);
    return [a.x, a.y, a.z, b.x, b.y, b.z];
  };

  function solid(color) {
    return new THREE.MeshStandardMaterial({ color: color, roughness: 0.55, metalness: 0.05 });
  }
  const linkMat = solid(D.state_colors.moving);
  const zoneMat = new THREE.MeshStandardMaterial({ color: D.state_colors.moving, transparent: true, opacity: 0.16,
                                                   depthWrite: false, roughness: 0.9, side: THREE.DoubleSide });
  const humanMat = solid(0x8c6d5a);
  const links = [], zones = [], limbs = [];
  for (let k = 0; k < NSSL; k++) {
    links.push(new Capsule(linkMat));
    zones.push(new Capsule(zoneMat));
    scene.add(links[k].group);
  }
  for (let j = 0; j < NH; j++) {
    limbs.push(new Capsule(humanMat));
    scene.add(limbs[j].group);
  }
  // Translucent zones last, so that the solid links show through them.
  zones.forEach(function (z) { z.group.renderOrder = 1; scene.add(z.group); });

  // The bench: a plane at the bench height under the robot's reach in this run (the model
  // knows only its height); the floor the person walks on: a grid at their lowest point.
  const v = new THREE.Vector3();
  const reach = new THREE.Box3(), people = new THREE.Box3();
  for (let i = 0; i < S.points.length; i += 3) reach.expandByPoint(v.set(S.points[i], S.points[i + 1], S.points[i + 2]));
  [S.human_a, S.human_b].forEach(function (h) {
    for (let i = 0; i < h.length; i += 3) people.expandByPoint(v.set(h[i], h[i + 1], h[i + 2]));
  });
  const benchSize = reach.getSize(new THREE.Vector3()).addScalar(0.3);
  const benchCentre = reach.getCenter(new THREE.Vector3());
  const bench = new THREE.Mesh(new THREE.PlaneGeometry(benchSize.x, benchSize.y),
                               new THREE.MeshStandardMaterial({ color: 0xcfc6b4, roughness: 1, side: THREE.DoubleSide }));
  bench.position.set(benchCentre.x, benchCentre.y, D.bench_z - 0.002);
  scene.add(bench);
  const all = reach.clone().union(people);
  const floorZ = Math.min(people.min.z, D.bench_z);
  const floorCentre = all.getCenter(new THREE.Vector3());
  const floorSize = Math.ceil(Math.max(all.max.x - all.min.x, all.max.y - all.min.y) + 1);
  const grid = new THREE.GridHelper(floorSize, floorSize * 4, 0x9a9488, 0xc9c4b8);
  grid.rotation.x = Math.PI / 2;  // GridHelper lies in the x-z plane; the floor is x-y
  grid.position.set(floorCentre.x, floorCentre.y, floorZ);
  scene.add(grid);

  // Nominal TCP path, and the TCP now.
  const pathGeo = new THREE.BufferGeometry();
  pathGeo.setAttribute("position", new THREE.Float32BufferAttribute(D.tcp_path, 3));
  scene.add(new THREE.Line(pathGeo, new THREE.LineBasicMaterial({ color: 0x3b4cc0 })));
  const tcpDot = new THREE.Mesh(new THREE.SphereGeometry(0.012, 12, 8), new THREE.MeshBasicMaterial({ color: 0x3b4cc0 }));
  scene.add(tcpDot);

  // Closest robot-human pair: a segment between the two surfaces, and a label.
  const pairGeo = new THREE.BufferGeometry();
  pairGeo.setAttribute("position", new THREE.Float32BufferAttribute(new Float32Array(6), 3));
  const pairLine = new THREE.Line(pairGeo, new THREE.LineBasicMaterial({ color: 0x000000 }));
  pairLine.renderOrder = 2;
  scene.add(pairLine);
  const dotGeo = new THREE.SphereGeometry(0.01, 10, 6);
  const pairDots = [new THREE.Mesh(dotGeo, new THREE.MeshBasicMaterial({ color: 0x000000 })),
                    new THREE.Mesh(dotGeo, new THREE.MeshBasicMaterial({ color: 0x000000 }))];
  pairDots.forEach(function (m) { scene.add(m); });
  const pairLabel = document.getElementById("pair-label");

  // Camera framing: everything the run ever occupies, seen from the side away from the
  // person's path (they walk at x > 0 of the base), so that the robot is in front.
  const centre = all.getCenter(new THREE.Vector3());
  const size = all.getSize(new THREE.Vector3()).length();
  camera.position.set(centre.x - 0.8 * size, centre.y - 1.05 * size, centre.z + 0.6 * size);
  const controls = new THREE.OrbitControls(camera, renderer.domElement);
  controls.target.copy(centre);
  controls.enableDamping = false;
  controls.update();
  controls.addEventListener("change", function () { needsRender = true; });

  // ---- per-sample state ---------------------------------------------------------------
  const stateName = function (i) { return D.states[S.state[i]]; };
  function stopAt(i) {
    const t = S.t[i];
    for (const s of D.stops) if (t >= s.t_start - 1e-9 && t < s.t_end - 1e-9) return s;
    return null;
  }
  const pairNames = function (i) {
    return D.robot.ssl_index.length ? "robot SSL " + (S.pair[2 * i] + 1) + " / " + D.human.names[S.pair[2 * i + 1]] : "";
  };
  function fmt(x, digits, unit) { return x === null || x === undefined ? "n/a" : x.toFixed(digits) + (unit || ""); }

  const ui = {
    scrub: document.getElementById("scrub"), play: document.getElementById("play"), speed: document.getElementById("speed"),
    time: document.getElementById("time"), state: document.getElementById("state"), reason: document.getElementById("reason"),
    values: document.getElementById("values"), stopsBar: document.getElementById("stops-bar"),
  };
  ui.scrub.max = String(N - 1);

  let index = -1, playing = false, simTime = S.t[0], speed = 1, needsRender = true, lastWall = null;

  function show(i) {
    i = Math.max(0, Math.min(N - 1, Math.round(i)));
    index = i;
    const st = stateName(i);
    const color = D.state_colors[st];
    linkMat.color.set(color);
    zoneMat.color.set(color);
    const P = S.points, base3 = i * NPTS * 3;
    for (let k = 0; k < NSSL; k++) {
      const ia = base3 + 3 * D.robot.ssl_index[k][0], ib = base3 + 3 * D.robot.ssl_index[k][1];
      const r = S.r_sz[i * NSSL + k];
      links[k].set(P[ia], P[ia + 1], P[ia + 2], P[ib], P[ib + 1], P[ib + 2], D.robot.ssl_radii[k]);
      zones[k].set(P[ia], P[ia + 1], P[ia + 2], P[ib], P[ib + 1], P[ib + 2], r === null ? D.robot.ssl_radii[k] : r);
      zones[k].group.visible = r !== null;
    }
    const it = base3 + 3 * D.robot.tcp_index;
    tcpDot.position.set(P[it], P[it + 1], P[it + 2]);
    for (let j = 0; j < NH; j++) {
      const o = (i * NH + j) * 3;
      limbs[j].set(S.human_a[o], S.human_a[o + 1], S.human_a[o + 2], S.human_b[o], S.human_b[o + 1], S.human_b[o + 2],
                   D.human.radii[j]);
    }
    const c = S.closest, o6 = 6 * i;
    const pos = pairGeo.attributes.position;
    for (let m = 0; m < 6; m++) pos.array[m] = c[o6 + m];
    pos.needsUpdate = true;
    pairDots[0].position.set(c[o6], c[o6 + 1], c[o6 + 2]);
    pairDots[1].position.set(c[o6 + 3], c[o6 + 4], c[o6 + 5]);

    const stop = stopAt(i);
    const reason = D.reasons[S.reason[i]];
    ui.scrub.value = String(i);
    ui.time.textContent = S.t[i].toFixed(2) + " s / " + S.t[N - 1].toFixed(2) + " s";
    ui.state.textContent = st;
    ui.state.style.background = color;
    ui.reason.textContent = stop ? "stop at " + stop.t_start.toFixed(3) + " s: " + stop.reason : (reason || "");
    ui.values.textContent = "t_s " + fmt(S.t_s[i] === null ? null : 1000 * S.t_s[i], 1, " ms") +
      "   margin " + fmt(S.margin[i], 3, " m") + "   clearance " + fmt(S.clearance[i], 3, " m") +
      (S.gamma ? "   gamma " + fmt(S.gamma[i], 3) : "");

    api.index = i;
    api.time = S.t[i];
    api.cycle = S.cycle[i];
    api.state = st;
    api.stateColor = "#" + linkMat.color.getHexString();
    api.zoneColor = "#" + zoneMat.color.getHexString();
    api.reason = reason;
    api.stopReason = stop ? stop.reason : "";
    api.jointPositions = S.q.slice(i * NQ, (i + 1) * NQ);
    api.closest = { robotSSL: S.pair[2 * i], humanSSL: S.pair[2 * i + 1], clearance: S.pair_clearance[i],
                    points: c.slice(o6, o6 + 6) };
    plots.forEach(function (p) { p.cursor(i); });
    needsRender = true;
  }
  // What is drawn, read back from the scene graph (for tests and the console).
  api.drawnSegments = function () { return links.map(function (c) { return c.ends(); }); };
  api.drawnZoneRadii = function () { return zones.map(function (c) { return c.radius; }); };
  api.drawnHuman = function () { return limbs.map(function (c) { return c.ends(); }); };
  api.seek = function (i) { playing = false; updatePlay(); show(i); simTime = S.t[index]; render(); return index; };
  api.play = function () { playing = true; updatePlay(); };
  api.pause = function () { playing = false; updatePlay(); };
  api.setSpeed = function (s) { speed = s; ui.speed.value = String(s); };
  Object.defineProperty(api, "playing", { get: function () { return playing; } });

  function updatePlay() { ui.play.textContent = playing ? "\u275a\u275a pause" : "\u25b6 play"; }
  ui.play.addEventListener("click", function () {
    if (!playing && index >= N - 1) { show(0); simTime = S.t[0]; }
    playing = !playing;
    lastWall = null;
    updatePlay();
  });
  ui.speed.addEventListener("change", function () { speed = parseFloat(ui.speed.value); });
  ui.scrub.addEventListener("input", function () { show(parseInt(ui.scrub.value, 10)); simTime = S.t[index]; });
  window.addEventListener("keydown", function (e) {
    if (e.code === "Space" && e.target.tagName !== "SELECT") { e.preventDefault(); ui.play.click(); }
  });

  // ---- stop markers on the timeline -----------------------------------------------------
  const t0 = S.t[0], t1 = S.t[N - 1], span = Math.max(t1 - t0, 1e-9);
  const pct = function (t) { return (100 * (t - t0) / span) + "%"; };
  // The first sample at or after time t.
  function indexAt(t) {
    let lo = 0, hi = N - 1;
    while (lo < hi) { const mid = (lo + hi) >> 1; if (S.t[mid] < t - 1e-9) lo = mid + 1; else hi = mid; }
    return lo;
  }
  const flags = [];
  D.stops.forEach(function (s, n) {
    const band = document.createElement("div");
    band.className = "stop-band";
    band.style.left = pct(s.t_start);
    band.style.width = "calc(" + pct(s.t_end) + " - " + pct(s.t_start) + ")";
    band.title = "stop " + (n + 1) + ", " + s.t_start.toFixed(3) + "-" + s.t_end.toFixed(3) + " s: " + s.reason;
    ui.stopsBar.appendChild(band);
    const flag = document.createElement("div");
    flag.style.left = pct(s.t_start);
    flag.title = band.title;
    flag.addEventListener("click", function () { api.seek(indexAt(s.t_start)); });
    ui.stopsBar.appendChild(flag);
    flags.push({ el: flag, text: s.key, frac: (s.t_start - t0) / span });
  });
  // Each stop's reason is written where it starts, in the first of three rows with room;
  // where none has room (many stops close together) a tick marks the start and the reason
  // shows on hover and in the side panel.
  function layoutFlags() {
    const w = ui.stopsBar.clientWidth;
    const ends = [-Infinity, -Infinity, -Infinity];
    flags.forEach(function (f) {
      f.el.className = "stop-flag row0";
      f.el.textContent = f.text;
      const x = f.frac * w, width = f.el.offsetWidth + 4;
      const row = ends.findIndex(function (e) { return e <= x; });
      if (row < 0) {
        f.el.textContent = "";
        f.el.className = "stop-flag bare";
      } else {
        ends[row] = x + width;
        f.el.className = "stop-flag row" + row;
      }
    });
    api.labelledStops = flags.filter(function (f) { return f.el.textContent !== ""; }).length;
  }

  // ---- small time-series plots with a cursor ------------------------------------------------
  function Plot(id, title, series, unit) {
    this.canvas = document.getElementById(id);
    this.ctx = this.canvas.getContext("2d");
    this.bg = document.createElement("canvas");  // the curves, drawn once; the cursor goes on top
    this.title = title;
    this.series = series;  // [{values: [...], color}]
    this.unit = unit;
    this.ready = false;
    const self = this;
    const seekFromEvent = function (e) {
      const r = self.canvas.getBoundingClientRect();
      const f = (e.clientX - r.left - self.pad) / (r.width - self.pad - 4);
      api.seek(Math.round(f * (N - 1)));
    };
    this.canvas.addEventListener("mousedown", function (e) { seekFromEvent(e); self.drag = true; });
    window.addEventListener("mouseup", function () { self.drag = false; });
    this.canvas.addEventListener("mousemove", function (e) { if (self.drag) seekFromEvent(e); });
  }
  Plot.prototype.layout = function () {
    const dpr = window.devicePixelRatio || 1;
    const w = this.canvas.clientWidth, h = this.canvas.clientHeight;
    this.canvas.width = Math.max(1, Math.round(w * dpr));
    this.canvas.height = Math.max(1, Math.round(h * dpr));
    this.w = w; this.h = h; this.dpr = dpr; this.pad = 44;
    let lo = Infinity, hi = -Infinity;
    this.series.forEach(function (s) { s.values.forEach(function (x) { if (x !== null) { lo = Math.min(lo, x); hi = Math.max(hi, x); } }); });
    if (!isFinite(lo)) { lo = 0; hi = 1; }
    if (hi - lo < 1e-9) { hi += 0.5; lo -= 0.5; }
    const m = 0.08 * (hi - lo);
    // A quantity that is never negative (t_s, r_SZ) gets no negative axis.
    this.lo = lo >= 0 ? Math.max(0, lo - m) : lo - m;
    this.hi = hi + m;
    this.bg.width = this.canvas.width;
    this.bg.height = this.canvas.height;
    const ctx = this.bg.getContext("2d");
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, w, h);
    const X = this.x.bind(this), Y = this.y.bind(this);
    ctx.fillStyle = "rgba(214,39,40,0.12)";
    D.stops.forEach(function (s) {
      const i0 = (s.t_start - t0) * D.rate, i1 = (s.t_end - t0) * D.rate;
      ctx.fillRect(X(i0), 0, Math.max(1, X(i1) - X(i0)), h);
    });
    if (this.lo < 0 && this.hi > 0) {
      ctx.strokeStyle = "#999"; ctx.lineWidth = 0.6; ctx.beginPath(); ctx.moveTo(this.pad, Y(0)); ctx.lineTo(w, Y(0)); ctx.stroke();
    }
    this.series.forEach(function (s) {
      ctx.strokeStyle = s.color; ctx.lineWidth = 1.1; ctx.beginPath();
      let pen = false;
      for (let i = 0; i < N; i++) {
        const x = s.values[i];
        if (x === null) { pen = false; continue; }
        if (pen) ctx.lineTo(X(i), Y(x)); else ctx.moveTo(X(i), Y(x));
        pen = true;
      }
      ctx.stroke();
    });
    ctx.fillStyle = "#333"; ctx.font = "11px sans-serif";
    ctx.fillText(this.title, this.pad + 4, 12);
    ctx.fillText(this.hi.toPrecision(3), 2, 12);
    ctx.fillText(this.lo.toPrecision(3), 2, h - 3);
    this.ready = true;
  };
  Plot.prototype.x = function (i) { return this.pad + (this.w - this.pad - 4) * i / Math.max(N - 1, 1); };
  Plot.prototype.y = function (val) { return this.h - 2 - (this.h - 16) * (val - this.lo) / (this.hi - this.lo); };
  Plot.prototype.cursor = function (i) {
    if (!this.ready) return;
    const ctx = this.ctx;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.clearRect(0, 0, this.canvas.width, this.canvas.height);
    ctx.drawImage(this.bg, 0, 0);
    ctx.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
    ctx.strokeStyle = "#000"; ctx.lineWidth = 1; ctx.beginPath();
    ctx.moveTo(this.x(i), 0); ctx.lineTo(this.x(i), this.h); ctx.stroke();
    const now = this.series.map(function (s) { return s.values[i]; });
    ctx.fillStyle = "#000"; ctx.font = "11px sans-serif";
    const text = now.map(function (x) { return x === null ? "n/a" : x.toFixed(3); }).join(" / ") + " " + this.unit;
    ctx.fillText(text, this.w - ctx.measureText(text).width - 6, this.h - 5);
  };
  const ts_ms = S.t_s.map(function (x) { return x === null ? null : 1000 * x; });
  const zoneColors = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22"];
  const rsz = [];
  for (let k = 0; k < NSSL; k++) {
    const vals = new Array(N);
    for (let i = 0; i < N; i++) vals[i] = S.r_sz[i * NSSL + k];
    rsz.push({ values: vals, color: zoneColors[k % zoneColors.length] });
  }
  const plots = [
    new Plot("plot-ts", "stop time t_s [ms]", [{ values: ts_ms, color: "#222" }], "ms"),
    new Plot("plot-rsz", "safety-zone radii r_SZ,k [m], k = 1.." + NSSL, rsz, "m"),
    new Plot("plot-margin", "margin [m]", [{ values: S.margin, color: "#d62728" }], "m"),
  ];

  // ---- layout and the render loop ---------------------------------------------------
  function resize() {
    const w = view.clientWidth, h = view.clientHeight;
    renderer.setSize(w, h, false);
    renderer.domElement.style.width = w + "px";
    renderer.domElement.style.height = h + "px";
    camera.aspect = w / Math.max(h, 1);
    camera.updateProjectionMatrix();
    plots.forEach(function (p) { p.layout(); p.cursor(Math.max(index, 0)); });
    layoutFlags();
    needsRender = true;
  }
  const tmp = new THREE.Vector3();
  const gl = renderer.getContext();
  function render() {
    if (gl.isContextLost()) return;  // drawn again on webglcontextrestored
    renderer.render(scene, camera);
    const c = S.closest, o6 = 6 * index;
    tmp.set((c[o6] + c[o6 + 3]) / 2, (c[o6 + 1] + c[o6 + 4]) / 2, (c[o6 + 2] + c[o6 + 5]) / 2).project(camera);
    pairLabel.style.left = ((tmp.x + 1) / 2 * view.clientWidth) + "px";
    pairLabel.style.top = ((1 - tmp.y) / 2 * view.clientHeight) + "px";
    const d = S.pair_clearance[index];
    pairLabel.textContent = (d === null ? "n/a" : (100 * d).toFixed(1) + " cm") + " (" + pairNames(index) + ")";
    needsRender = false;
    api.framesDrawn += 1;
  }
  // A lost WebGL context (a GPU process reset, a driver's watchdog) leaves the canvas blank;
  // three.js rebuilds its GL state when the browser restores the context, and the scene is
  // then drawn again.
  api.framesDrawn = 0;
  api.contextLosses = 0;
  Object.defineProperty(api, "renderPending", { get: function () { return needsRender; } });
  renderer.domElement.addEventListener("webglcontextlost", function () { api.contextLosses += 1; needsRender = true; });
  renderer.domElement.addEventListener("webglcontextrestored", function () { needsRender = true; });
  function frame(now) {
    if (playing) {
      if (lastWall !== null) {
        simTime += speed * (now - lastWall) / 1000;
        let i = Math.floor((simTime - t0) * D.rate + 1e-9);
        if (i >= N - 1) { i = N - 1; playing = false; updatePlay(); }
        if (i !== index) show(i);
      }
      lastWall = now;
    } else {
      lastWall = null;
    }
    if (needsRender) render();
    requestAnimationFrame(frame);
  }
  window.addEventListener("resize", resize);
  resize();
  show(0);
  render();
  updatePlay();
  requestAnimationFrame(function () {
    api.firstFrameMs = performance.now();
    api.ready = true;
    document.body.dataset.ready = "1";
    requestAnimationFrame(frame);
  });
})();
