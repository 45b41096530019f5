// bimanual's replay page: plays back per-frame link poses computed by the crate (no
// kinematics here) with a small WebGL2 renderer. The URL hash `#frame=K` opens paused at
// frame K; `#frame=K&play` plays from there.
"use strict";
(function () {
  const errors = [];
  const body = document.body;
  function showErrors() {
    body.dataset.errors = String(errors.length);
    document.getElementById("errors").textContent = errors.join("\n");
  }
  function fail(message) {
    errors.push(String(message));
    showErrors();
  }
  window.addEventListener("error", (e) => fail(e.message));
  window.addEventListener("unhandledrejection", (e) => fail(e.reason));
  const consoleError = console.error.bind(console);
  console.error = (...args) => {
    fail(args.join(" "));
    consoleError(...args);
  };
  showErrors();

  // ---- data -------------------------------------------------------------------------------
  const D = JSON.parse(document.getElementById("data").textContent);
  function bytes(b64) {
    const bin = atob(b64);
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }
  const f32 = (b64) => new Float32Array(bytes(b64).buffer);
  const u32 = (b64) => new Uint32Array(bytes(b64).buffer);
  const poses = f32(D.poses);
  const fixedPoses = f32(D.fixed_poses);
  const tips = f32(D.tips);
  const targets = f32(D.targets);
  const human = f32(D.human);
  const boxPoses = f32(D.box_poses);
  const flags = bytes(D.flags);
  const tipErrors = f32(D.tip_errors);
  const frames = D.times.length;
  const rgb = (c) => [c[0] / 255, c[1] / 255, c[2] / 255];
  const C = {};
  for (const k in D.colors) C[k] = rgb(D.colors[k]);
  const KIND_COLOR = {
    unreachable: "#e61428",
    failed: "#ff00c8",
    relaxed: "#ffd000",
    velocity_limited: "#4da3ff",
    orientation_yielded: "#b070ff",
  };
  const KIND_TEXT = {
    unreachable: "unreachable",
    failed: "solver failed",
    relaxed: "hands' distance relaxed",
    velocity_limited: "at a velocity limit",
    orientation_yielded: "orientation gave way",
  };

  // ---- small linear algebra (column-major 4×4) -------------------------------------------
  function mul(a, b) {
    const o = new Float32Array(16);
    for (let c = 0; c < 4; c++)
      for (let r = 0; r < 4; r++) {
        let s = 0;
        for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
        o[c * 4 + r] = s;
      }
    return o;
  }
  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const norm = (a) => Math.hypot(a[0], a[1], a[2]);
  const unit = (a) => {
    const n = norm(a) || 1;
    return [a[0] / n, a[1] / n, a[2] / n];
  };
  // Rotation (unit quaternion x, y, z, w) and translation as a matrix.
  function poseMatrix(p, i) {
    const [x, y, z, qx, qy, qz, qw] = [p[i], p[i + 1], p[i + 2], p[i + 3], p[i + 4], p[i + 5], p[i + 6]];
    return new Float32Array([
      1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + qz * qw), 2 * (qx * qz - qy * qw), 0,
      2 * (qx * qy - qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz + qx * qw), 0,
      2 * (qx * qz + qy * qw), 2 * (qy * qz - qx * qw), 1 - 2 * (qx * qx + qy * qy), 0,
      x, y, z, 1,
    ]);
  }
  // The unit shapes placed: a sphere of radius r at p; a cylinder of radius r from a to b.
  const sphereAt = (p, r) => new Float32Array([r, 0, 0, 0, 0, r, 0, 0, 0, 0, r, 0, p[0], p[1], p[2], 1]);
  function segment(a, b, r) {
    const z = sub(b, a);
    const len = norm(z);
    if (!(len > 1e-9)) return null;
    const w = unit(z);
    const helper = Math.abs(w[2]) < 0.9 ? [0, 0, 1] : [1, 0, 0];
    const x = unit(cross(helper, w));
    const y = cross(w, x);
    return new Float32Array([
      x[0] * r, x[1] * r, x[2] * r, 0, y[0] * r, y[1] * r, y[2] * r, 0, z[0], z[1], z[2], 0, a[0], a[1], a[2], 1,
    ]);
  }

  // ---- camera -----------------------------------------------------------------------------
  const cam = Object.assign({}, D.camera);
  function eye() {
    const az = (cam.azimuth * Math.PI) / 180;
    const el = (cam.elevation * Math.PI) / 180;
    const t = cam.target;
    return [
      t[0] + cam.distance * Math.cos(el) * Math.cos(az),
      t[1] + cam.distance * Math.cos(el) * Math.sin(az),
      t[2] + cam.distance * Math.sin(el),
    ];
  }
  function basis() {
    const e = eye();
    const f = unit(sub(cam.target, e));
    const r = unit(cross(f, [0, 0, 1]));
    const u = cross(r, f);
    return { e, f, r, u };
  }
  function viewProjection(aspect) {
    const { e, f, r, u } = basis();
    const view = new Float32Array([
      r[0], u[0], -f[0], 0, r[1], u[1], -f[1], 0, r[2], u[2], -f[2], 0,
      -dot(r, e), -dot(u, e), dot(f, e), 1,
    ]);
    const fy = 1 / Math.tan((cam.fov_y * Math.PI) / 360);
    const n = cam.near;
    const fa = cam.far;
    const proj = new Float32Array([
      fy / aspect, 0, 0, 0, 0, fy, 0, 0, 0, 0, (fa + n) / (n - fa), -1, 0, 0, (2 * fa * n) / (n - fa), 0,
    ]);
    return { vp: mul(proj, view), eye: e };
  }

  // ---- WebGL ------------------------------------------------------------------------------
  const canvas = document.getElementById("canvas");
  const gl = canvas.getContext("webgl2", { antialias: false, preserveDrawingBuffer: true });
  if (!gl) {
    fail("this browser has no WebGL2: the replay cannot be drawn");
    return;
  }
  function program(vs, fs) {
    const p = gl.createProgram();
    for (const [type, src] of [[gl.VERTEX_SHADER, vs], [gl.FRAGMENT_SHADER, fs]]) {
      const s = gl.createShader(type);
      gl.shaderSource(s, src);
      gl.compileShader(s);
      if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
      gl.attachShader(p, s);
    }
    gl.bindAttribLocation(p, 0, "a_pos");
    gl.bindAttribLocation(p, 1, "a_nrm");
    gl.linkProgram(p);
    if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
    const u = {};
    const count = gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS);
    for (let i = 0; i < count; i++) {
      const name = gl.getActiveUniform(p, i).name;
      u[name] = gl.getUniformLocation(p, name);
    }
    return { p, u };
  }
  // Lit (headlight, both faces) or flat colour.
  const shaded = program(
    `#version 300 es
    layout(location = 0) in vec3 a_pos;
    layout(location = 1) in vec3 a_nrm;
    uniform mat4 u_vp, u_model;
    out vec3 v_nrm;
    void main() {
      v_nrm = mat3(u_model) * a_nrm;
      gl_Position = u_vp * u_model * vec4(a_pos, 1.0);
    }`,
    `#version 300 es
    precision highp float;
    in vec3 v_nrm;
    uniform vec3 u_color, u_light;
    uniform float u_lit;
    out vec4 color;
    void main() {
      float d = abs(dot(normalize(v_nrm), u_light));
      color = vec4(u_color * mix(1.0, 0.35 + 0.65 * d, u_lit), 1.0);
    }`
  );
  const lines = program(
    `#version 300 es
    layout(location = 0) in vec3 a_pos;
    uniform mat4 u_vp;
    void main() { gl_Position = u_vp * vec4(a_pos, 1.0); }`,
    `#version 300 es
    precision highp float;
    uniform vec3 u_color;
    out vec4 color;
    void main() { color = vec4(u_color, 1.0); }`
  );
  function mesh(positions, normals, indices) {
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    for (const [loc, data] of [[0, positions], [1, normals]]) {
      gl.bindBuffer(gl.ARRAY_BUFFER, gl.createBuffer());
      gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
      gl.enableVertexAttribArray(loc);
      gl.vertexAttribPointer(loc, 3, gl.FLOAT, false, 0, 0);
    }
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, gl.createBuffer());
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, indices, gl.STATIC_DRAW);
    gl.bindVertexArray(null);
    return { vao, count: indices.length };
  }
  // Unit shapes of the page's own markers: sphere (radius 1), cylinder (radius 1, z 0…1),
  // cube (side 1, centred).
  function unitSphere() {
    const p = [], n = [], idx = [];
    const R = 12, S = 24;
    for (let r = 0; r <= R; r++) {
      const th = (Math.PI * r) / R;
      for (let s = 0; s <= S; s++) {
        const ph = (2 * Math.PI * s) / S;
        const v = [Math.sin(th) * Math.cos(ph), Math.sin(th) * Math.sin(ph), Math.cos(th)];
        p.push(...v);
        n.push(...v);
      }
    }
    for (let r = 0; r < R; r++)
      for (let s = 0; s < S; s++) {
        const a = r * (S + 1) + s, b = a + S + 1;
        idx.push(a, b, b + 1, a, b + 1, a + 1);
      }
    return mesh(new Float32Array(p), new Float32Array(n), new Uint32Array(idx));
  }
  function unitCylinder() {
    const p = [], n = [], idx = [];
    const S = 16;
    for (let s = 0; s <= S; s++) {
      const ph = (2 * Math.PI * s) / S;
      const c = Math.cos(ph), si = Math.sin(ph);
      p.push(c, si, 0, c, si, 1);
      n.push(c, si, 0, c, si, 0);
    }
    for (let s = 0; s < S; s++) idx.push(2 * s, 2 * s + 2, 2 * s + 3, 2 * s, 2 * s + 3, 2 * s + 1);
    return mesh(new Float32Array(p), new Float32Array(n), new Uint32Array(idx));
  }
  function unitCube() {
    const p = [], n = [], idx = [];
    for (let axis = 0; axis < 3; axis++)
      for (const sign of [-1, 1]) {
        const u = (axis + 1) % 3, v = (axis + 2) % 3;
        const base = p.length / 3;
        for (const [a, b] of [[-1, -1], [1, -1], [1, 1], [-1, 1]]) {
          const q = [0, 0, 0], m = [0, 0, 0];
          q[axis] = 0.5 * sign;
          q[u] = 0.5 * a * sign;
          q[v] = 0.5 * b;
          m[axis] = sign;
          p.push(...q);
          n.push(...m);
        }
        idx.push(base, base + 1, base + 2, base, base + 2, base + 3);
      }
    return mesh(new Float32Array(p), new Float32Array(n), new Uint32Array(idx));
  }
  const SPHERE = unitSphere();
  const CYLINDER = unitCylinder();
  const CUBE = unitCube();
  const bodies = D.bodies.map((b) => ({
    mesh: mesh(f32(b.positions), f32(b.normals), u32(b.indices)),
    moving: b.moving,
    slot: b.slot,
    color: b.color,
  }));

  // Floor grid around the camera's target and the root frame's axes.
  function lineBuffer(points) {
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    gl.bindBuffer(gl.ARRAY_BUFFER, gl.createBuffer());
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(points), gl.STATIC_DRAW);
    gl.enableVertexAttribArray(0);
    gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 0, 0);
    gl.bindVertexArray(null);
    return { vao, count: points.length / 3 };
  }
  const grid = (function () {
    const step = cam.distance > 6 ? 0.5 : 0.1;
    const half = Math.ceil((cam.distance * 0.9) / step) * step;
    const cx = Math.round(cam.target[0] / step) * step, cy = Math.round(cam.target[1] / step) * step;
    const z = D.floor;
    const pts = [];
    for (let v = -half; v <= half + 1e-9; v += step) {
      pts.push(cx - half, cy + v, z, cx + half, cy + v, z);
      pts.push(cx + v, cy - half, z, cx + v, cy + half, z);
    }
    return lineBuffer(pts);
  })();
  const AXIS = 0.25;
  const axes = [
    [lineBuffer([0, 0, 0, AXIS, 0, 0]), [0.95, 0.25, 0.25]],
    [lineBuffer([0, 0, 0, 0, AXIS, 0]), [0.3, 0.9, 0.3]],
    [lineBuffer([0, 0, 0, 0, 0, AXIS]), [0.3, 0.5, 1.0]],
  ];

  // ---- drawing ----------------------------------------------------------------------------
  let frame = 0;
  function point(a, i) {
    return [a[i], a[i + 1], a[i + 2]];
  }
  function finite(p) {
    return p.every((v) => Number.isFinite(v));
  }
  function draw() {
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(canvas.clientWidth * dpr));
    const h = Math.max(1, Math.round(canvas.clientHeight * dpr));
    if (canvas.width !== w || canvas.height !== h) {
      canvas.width = w;
      canvas.height = h;
    }
    body.dataset.canvas = canvas.clientWidth + "x" + canvas.clientHeight;
    gl.viewport(0, 0, w, h);
    const bg = C.background;
    gl.clearColor(bg[0], bg[1], bg[2], 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    const { vp, eye: e } = viewProjection(w / h);
    const light = unit(sub(e, cam.target));

    gl.useProgram(lines.p);
    gl.uniformMatrix4fv(lines.u.u_vp, false, vp);
    gl.uniform3fv(lines.u.u_color, [0.25, 0.27, 0.32]);
    gl.bindVertexArray(grid.vao);
    gl.drawArrays(gl.LINES, 0, grid.count);
    for (const [a, c] of axes) {
      gl.uniform3fv(lines.u.u_color, c);
      gl.bindVertexArray(a.vao);
      gl.drawArrays(gl.LINES, 0, a.count);
    }

    gl.useProgram(shaded.p);
    gl.uniformMatrix4fv(shaded.u.u_vp, false, vp);
    gl.uniform3fv(shaded.u.u_light, light);
    const put = (m, model, color, lit) => {
      gl.uniformMatrix4fv(shaded.u.u_model, false, model);
      gl.uniform3fv(shaded.u.u_color, color);
      gl.uniform1f(shaded.u.u_lit, lit ? 1 : 0);
      gl.bindVertexArray(m.vao);
      gl.drawElements(gl.TRIANGLES, m.count, gl.UNSIGNED_INT, 0);
    };
    // The robot.
    for (const b of bodies) {
      const model = b.moving ? poseMatrix(poses, (frame * D.moving + b.slot) * 7) : poseMatrix(fixedPoses, b.slot * 7);
      put(b.mesh, model, b.color, true);
    }
    // The placed human.
    const hp = (arm, j) => point(human, frame * 18 + arm * 9 + j * 3);
    if (finite(hp(0, 0))) {
      const bones = [[hp(0, 0), hp(0, 1)], [hp(0, 1), hp(0, 2)], [hp(1, 0), hp(1, 1)], [hp(1, 1), hp(1, 2)], [hp(0, 0), hp(1, 0)]];
      for (const [a, b] of bones) {
        const m = segment(a, b, 0.007);
        if (m) put(CYLINDER, m, C.human, true);
      }
      for (let arm = 0; arm < 2; arm++) for (let j = 0; j < 3; j++) put(SPHERE, sphereAt(hp(arm, j), 0.014), C.human, true);
      // Where the box's width moves a wrist (the placed wrists are the targets before it is
      // imposed), a thin line from the wrist to its target: what the robot was asked to do.
      for (let arm = 0; arm < 2; arm++) {
        const t = point(targets, frame * 6 + arm * 3);
        const w = hp(arm, 2);
        if (finite(t) && Math.hypot(t[0] - w[0], t[1] - w[1], t[2] - w[2]) > 0.01) {
          const m = segment(w, t, 0.003);
          if (m) put(CYLINDER, m, C.human, true);
        }
      }
    }
    // The box between the hands.
    if (D.box_size) {
      const m = poseMatrix(boxPoses, frame * 7);
      const s = D.box_size;
      const scaled = mul(m, new Float32Array([s[0], 0, 0, 0, 0, s[1], 0, 0, 0, 0, s[2], 0, 0, 0, 0, 1]));
      put(CUBE, scaled, C.box, true);
    }
    // Obstacles (a generated carry's), where they are at this frame's time.
    for (const o of D.obstacles || []) {
      const dt = D.times[frame] - D.times[0];
      const at = (p) => [p[0] + o.velocity[0] * dt, p[1] + o.velocity[1] * dt, p[2] + o.velocity[2] * dt];
      if (o.kind === "sphere") {
        put(SPHERE, sphereAt(at(o.center), o.radius), C.obstacle, true);
      } else if (o.kind === "box") {
        const c = at(o.center), h = o.half_extents;
        const cs = Math.cos(o.yaw), sn = Math.sin(o.yaw);
        const m = new Float32Array([2 * h[0] * cs, 2 * h[0] * sn, 0, 0, -2 * h[1] * sn, 2 * h[1] * cs, 0, 0, 0, 0, 2 * h[2], 0, c[0], c[1], c[2], 1]);
        put(CUBE, m, C.obstacle, true);
      } else if (o.kind === "capsule") {
        const a = at(o.a), b = at(o.b);
        const m = segment(a, b, o.radius);
        if (m) put(CYLINDER, m, C.obstacle, true);
        put(SPHERE, sphereAt(a, o.radius), C.obstacle, true);
        put(SPHERE, sphereAt(b, o.radius), C.obstacle, true);
      }
    }
    // The targets (red where out of reach), then the tips over everything; markers of at
    // least 1.6 cm, larger in a view of a large robot (the opening view's distance).
    const mark = Math.max(1, D.camera.distance / 2.2);
    const unreachable = (flags[frame] & 1) !== 0;
    const worst = Math.max(tipErrors[2 * frame], tipErrors[2 * frame + 1]);
    gl.disable(gl.DEPTH_TEST);
    for (let arm = 0; arm < 2; arm++) {
      const t = point(targets, frame * 6 + arm * 3);
      if (!finite(t)) continue;
      const off = unreachable && tipErrors[2 * frame + arm] >= 0.5 * worst;
      const tip = point(tips, frame * 6 + arm * 3);
      if (off) {
        const m = segment(tip, t, 0.004 * mark);
        if (m) put(CYLINDER, m, C.unreachable, false);
      }
      put(SPHERE, sphereAt(t, (off ? 0.02 : 0.009) * mark), off ? C.unreachable : C.target, false);
    }
    for (let arm = 0; arm < 2; arm++) put(SPHERE, sphereAt(point(tips, frame * 6 + arm * 3), 0.016 * mark), arm === 0 ? C.left : C.right, false);
    gl.bindVertexArray(null);
    document.getElementById("view").classList.toggle("unreachable", unreachable);
    document.getElementById("banner").textContent = unreachable
      ? "out of reach: a tip " + (worst * 100).toFixed(1) + " cm from its target"
      : "";
  }

  // ---- panel, timeline, controls ----------------------------------------------------------
  const slider = document.getElementById("slider");
  const clock = document.getElementById("clock");
  const timeline = document.getElementById("timeline");
  const now = document.getElementById("now");
  const T0 = D.times[0], T = Math.max(D.times[frames - 1] - T0, 1e-9);
  document.getElementById("title").textContent = "Replay — " + D.robot;
  const headline = document.getElementById("headline");
  for (const [label, value] of D.headline) {
    const tr = headline.insertRow();
    tr.insertCell().textContent = label;
    tr.insertCell().textContent = value;
  }
  const swatch = (color, text) => {
    const d = document.createElement("div");
    const s = document.createElement("span");
    s.className = "swatch";
    s.style.background = color;
    d.append(s, text);
    return d;
  };
  const css = (c) => "rgb(" + c.join(",") + ")";
  // A generated carry has no human: no entry for it.
  const entries = [
    swatch(css(D.colors.left), "left tip"),
    swatch(css(D.colors.right), "right tip"),
    swatch(css(D.colors.target), "tip target"),
    swatch(css(D.colors.unreachable), "target out of reach"),
  ];
  if (human.some(Number.isFinite))
    entries.push(swatch(css(D.colors.human), "corrected human, as placed (thin: a wrist to its target, where the box's width moves it)"));
  entries.push(swatch(css(D.colors.box), "the box between the hands"));
  document.getElementById("legend").append(...entries);
  if ((D.obstacles || []).length)
    document.getElementById("legend").append(swatch(css(D.colors.obstacle), "obstacles (" + D.obstacles.map((o) => o.name).join(", ") + ")"));
  const kinds = document.getElementById("kinds");
  D.mark_kinds.forEach((k) => kinds.append(swatch(KIND_COLOR[k], KIND_TEXT[k] + " (" + D.marks.filter((m) => m.kind === k).length + ")")));
  document.getElementById("notes").textContent = D.notes.length ? D.notes.length + " geometry notes:\n" + D.notes.join("\n") : "";
  slider.max = String(frames - 1);
  for (const m of D.marks) {
    const row = D.mark_kinds.indexOf(m.kind);
    const el = document.createElement("div");
    el.className = "mark";
    el.style.background = KIND_COLOR[m.kind];
    el.style.top = 2 + row * 7.5 + "px";
    el.style.left = ((m.from - T0) / T) * 100 + "%";
    el.style.width = ((m.to - m.from) / T) * 100 + "%";
    el.title = KIND_TEXT[m.kind] + ": " + m.steps + " steps from t = " + m.from.toFixed(2) + " s, worst tip error " + (m.worst_tip_error * 100).toFixed(1) + " cm";
    el.addEventListener("click", (e) => {
      e.stopPropagation();
      pause();
      setFrame(m.frame);
    });
    timeline.append(el);
  }
  const cursor = document.createElement("div");
  cursor.className = "cursor";
  timeline.append(cursor);
  timeline.addEventListener("click", (e) => {
    const r = timeline.getBoundingClientRect();
    const t = T0 + ((e.clientX - r.left) / r.width) * T;
    setFrame(frameAt(t));
  });
  function frameAt(t) {
    let lo = 0, hi = frames - 1;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (D.times[mid] <= t) lo = mid;
      else hi = mid - 1;
    }
    return lo;
  }
  function describe() {
    const f = flags[frame];
    const parts = [];
    D.mark_kinds.forEach((k, bit) => {
      if (f & (1 << bit)) parts.push(KIND_TEXT[k]);
    });
    const err = "tip errors " + (tipErrors[2 * frame] * 1000).toFixed(1) + " / " + (tipErrors[2 * frame + 1] * 1000).toFixed(1) + " mm";
    now.innerHTML = "";
    const line = document.createElement("div");
    line.textContent = parts.length ? parts.join(", ") : "tracked";
    if (f & 3) line.className = "bad";
    const e = document.createElement("div");
    e.textContent = err;
    now.append(line, e);
  }
  let time = D.times[0];
  function setFrame(k) {
    frame = Math.max(0, Math.min(frames - 1, k | 0));
    time = D.times[frame];
    slider.value = String(frame);
    clock.textContent = "t = " + (time - T0).toFixed(2) + " / " + T.toFixed(2) + " s · frame " + frame + "/" + (frames - 1);
    cursor.style.left = ((time - T0) / T) * 100 + "%";
    body.dataset.frame = String(frame);
    describe();
    draw();
  }
  // Playback on a 20 ms timer against the page's clock (not animation frames, which a
  // headless or hidden page may not run at all); drawing happens only when the frame changes.
  let playing = null;
  let last = 0;
  const play = document.getElementById("play");
  const speed = document.getElementById("speed");
  function pause() {
    if (playing !== null) clearInterval(playing);
    playing = null;
    play.textContent = "Play";
  }
  function start() {
    if (frame >= frames - 1) setFrame(0);
    pause();
    last = performance.now();
    playing = setInterval(tick, 20);
    play.textContent = "Pause";
  }
  function tick() {
    const ms = performance.now();
    time += ((ms - last) / 1000) * Number(speed.value);
    last = ms;
    if (time >= D.times[frames - 1]) {
      setFrame(frames - 1);
      pause();
      return;
    }
    const k = frameAt(time);
    const t = time;
    if (k !== frame) setFrame(k);
    time = t;
  }
  play.addEventListener("click", () => (playing !== null ? pause() : start()));
  slider.addEventListener("input", () => {
    pause();
    setFrame(Number(slider.value));
  });
  window.addEventListener("keydown", (e) => {
    if (e.key === " ") {
      e.preventDefault();
      if (playing !== null) pause();
      else start();
    } else if (e.key === "ArrowRight") setFrame(frame + 1);
    else if (e.key === "ArrowLeft") setFrame(frame - 1);
    else if (e.key === "Home") setFrame(0);
    else if (e.key === "End") setFrame(frames - 1);
  });
  // Orbit (left drag), pan (right drag or shift), zoom (wheel).
  let drag = null;
  canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  canvas.addEventListener("pointerdown", (e) => {
    drag = { x: e.clientX, y: e.clientY, pan: e.button === 2 || e.shiftKey };
    canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener("pointerup", () => (drag = null));
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX;
    drag.y = e.clientY;
    if (drag.pan) {
      const { r, u } = basis();
      const k = (cam.distance * 1.6) / canvas.clientHeight;
      for (let i = 0; i < 3; i++) cam.target[i] += (-dx * r[i] + dy * u[i]) * k;
    } else {
      cam.azimuth -= dx * 0.4;
      cam.elevation = Math.max(-89, Math.min(89, cam.elevation + dy * 0.4));
    }
    draw();
  });
  canvas.addEventListener(
    "wheel",
    (e) => {
      e.preventDefault();
      cam.distance = Math.max(cam.near * 2, cam.distance * Math.exp(e.deltaY * 0.001));
      draw();
    },
    { passive: false }
  );

  const hash = new URLSearchParams(location.hash.slice(1));
  setFrame(hash.has("frame") ? Number(hash.get("frame")) : 0);
  body.dataset.resources = String(performance.getEntriesByType("resource").length);
  body.dataset.status = "ready";
  // One line on the console with what a test (or a curious user) wants to know: at start
  // and each second after.
  const status = () =>
    console.log(
      "bimanual-replay " +
        JSON.stringify({
          status: body.dataset.status,
          frame,
          canvas: body.dataset.canvas,
          errors,
          resources: performance.getEntriesByType("resource").length,
        })
    );
  if (hash.has("play") || !hash.has("frame")) start();
  status();
  setInterval(status, 1000);
  window.addEventListener("resize", () => {
    draw();
    status();
  });
})();
