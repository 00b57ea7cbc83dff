// graspopt dataset browser: a small WebGL2 renderer for one object page (no libraries, no network).
// Data: <script id="gp-data"> {object: {positions, parts: [{name, colour, indices}]}, grasps: [{id, hand,
// poses: [[r00..r22, tx, ty, tz] per link], contacts: [[x, y, z, colour]], target, eye, caption}], fov}
// and window.GRASPSITE_HANDS[hand] = {links, geometries: [{link, colour, positions, indices}]}.
// Frame O: z up, metres. One hidden WebGL canvas draws every view; thumbnails are copied from it
// when they scroll into view.
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("gp-data").textContent);
  var HANDS = window.GRASPSITE_HANDS || {};
  var MARKER_RADIUS = 0.006;
  if (location.hash.indexOf("clean") >= 0) { document.body.classList.add("gp-clean"); }

  function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
  function norm(a) { var l = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / l, a[1] / l, a[2] / l]; }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  // 4x4 matrices, column-major (as WebGL expects).
  function multiply(a, b) {
    var out = new Float32Array(16);
    for (var c = 0; c < 4; c++) { for (var r = 0; r < 4; r++) {
      var s = 0; for (var k = 0; k < 4; k++) { s += a[k * 4 + r] * b[c * 4 + k]; } out[c * 4 + r] = s;
    } }
    return out;
  }
  function perspective(fovyDeg, aspect, near, far) {
    var f = 1 / Math.tan(fovyDeg * Math.PI / 360), nf = 1 / (near - far);
    return new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1, 0, 0, 2 * far * near * nf, 0]);
  }
  function lookAt(eye, target, up) {
    var z = norm(sub(eye, target)), x = norm(cross(up, z)), y = cross(z, x);
    return new Float32Array([x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0,
      -dot(x, eye), -dot(y, eye), -dot(z, eye), 1]);
  }
  function poseMatrix(p) {  // [r00 r01 r02 r10 r11 r12 r20 r21 r22 tx ty tz] -> column-major 4x4
    return new Float32Array([p[0], p[3], p[6], 0, p[1], p[4], p[7], 0, p[2], p[5], p[8], 0, p[9], p[10], p[11], 1]);
  }
  function translateScale(p, s) {
    return new Float32Array([s, 0, 0, 0, 0, s, 0, 0, 0, 0, s, 0, p[0], p[1], p[2], 1]);
  }
  function rgb(hex) { var n = parseInt(hex.slice(1), 16); return [(n >> 16 & 255) / 255, (n >> 8 & 255) / 255, (n & 255) / 255]; }

  var glCanvas = document.createElement("canvas");
  var gl = glCanvas.getContext("webgl2", {preserveDrawingBuffer: true, antialias: true});
  var mainCanvas = document.getElementById("gp-view");
  if (!gl) {
    var note = document.createElement("p");
    note.textContent = "This browser has no WebGL2; the 3-D views are not available.";
    mainCanvas.parentNode.insertBefore(note, mainCanvas);
    return;
  }
  var VS = "#version 300 es\nin vec3 p; uniform mat4 model, viewProj; out vec3 w;\n" +
    "void main() { vec4 q = model * vec4(p, 1.0); w = q.xyz; gl_Position = viewProj * q; }";
  var FS = "#version 300 es\nprecision highp float; in vec3 w; uniform vec3 colour, eye; out vec4 o;\n" +
    "void main() { vec3 n = normalize(cross(dFdx(w), dFdy(w))); vec3 v = normalize(eye - w);\n" +
    " if (dot(n, v) < 0.0) n = -n; vec3 l = normalize(v + vec3(0.0, 0.0, 0.6));\n" +
    " float d = 0.35 + 0.55 * max(dot(n, l), 0.0) + 0.1 * max(dot(n, v), 0.0); o = vec4(colour * d, 1.0); }";
  function shader(type, source) {
    var s = gl.createShader(type); gl.shaderSource(s, source); gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) { throw new Error(gl.getShaderInfoLog(s)); }
    return s;
  }
  var program = gl.createProgram();
  gl.attachShader(program, shader(gl.VERTEX_SHADER, VS));
  gl.attachShader(program, shader(gl.FRAGMENT_SHADER, FS));
  gl.linkProgram(program);
  var loc = {p: gl.getAttribLocation(program, "p"), model: gl.getUniformLocation(program, "model"),
    viewProj: gl.getUniformLocation(program, "viewProj"), colour: gl.getUniformLocation(program, "colour"),
    eye: gl.getUniformLocation(program, "eye")};

  function mesh(positions, indices, colour) {
    var vao = gl.createVertexArray(); gl.bindVertexArray(vao);
    var vb = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, vb);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(positions), gl.STATIC_DRAW);
    gl.enableVertexAttribArray(loc.p); gl.vertexAttribPointer(loc.p, 3, gl.FLOAT, false, 0, 0);
    var ib = gl.createBuffer(); gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ib);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, new Uint32Array(indices), gl.STATIC_DRAW);
    gl.bindVertexArray(null);
    return {vao: vao, count: indices.length, colour: colour ? rgb(colour) : null};
  }
  function icosahedron() {
    var t = (1 + Math.sqrt(5)) / 2, v = [-1, t, 0, 1, t, 0, -1, -t, 0, 1, -t, 0, 0, -1, t, 0, 1, t, 0, -1, -t, 0, 1, -t,
      t, 0, -1, t, 0, 1, -t, 0, -1, -t, 0, 1], s = 1 / Math.hypot(1, t);
    return mesh(v.map(function (x) { return x * s; }), [0, 11, 5, 0, 5, 1, 0, 1, 7, 0, 7, 10, 0, 10, 11, 1, 5, 9, 5, 11, 4,
      11, 10, 2, 10, 7, 6, 7, 1, 8, 3, 9, 4, 3, 4, 2, 3, 2, 6, 3, 6, 8, 3, 8, 9, 4, 9, 5, 2, 4, 11, 6, 2, 10, 8, 6, 7, 9, 8, 1]);
  }
  var objectMeshes = data.object.parts.map(function (part) { return mesh(data.object.positions, part.indices, part.colour); });
  var marker = icosahedron();
  var handMeshes = {};
  function handMesh(name) {
    if (!handMeshes[name]) {
      var hand = HANDS[name];
      handMeshes[name] = hand ? hand.geometries.map(function (g) {
        var m = mesh(g.positions, g.indices, g.colour); m.link = g.link; return m;
      }) : [];
    }
    return handMeshes[name];
  }
  var IDENTITY = new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);
  function draw(m, model, colour) {
    gl.uniformMatrix4fv(loc.model, false, model); gl.uniform3fv(loc.colour, colour || m.colour);
    gl.bindVertexArray(m.vao); gl.drawElements(gl.TRIANGLES, m.count, gl.UNSIGNED_INT, 0);
  }
  var EMPTY = location.hash.indexOf("empty") >= 0;  // background only (the browser test compares against it)
  function render(grasp, view, width, height) {
    glCanvas.width = width; glCanvas.height = height; gl.viewport(0, 0, width, height);
    gl.clearColor(1, 1, 1, 1); gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT); gl.enable(gl.DEPTH_TEST);
    var distance = Math.hypot.apply(null, sub(view.eye, view.target));
    var viewProj = multiply(perspective(data.fov, width / height, distance / 50, distance * 10),
      lookAt(view.eye, view.target, [0, 0, 1]));
    gl.useProgram(program); gl.uniformMatrix4fv(loc.viewProj, false, viewProj); gl.uniform3fv(loc.eye, view.eye);
    if (EMPTY) { return; }
    objectMeshes.forEach(function (m) { draw(m, IDENTITY); });
    var poses = grasp.poses.map(poseMatrix);
    handMesh(grasp.hand).forEach(function (m) { draw(m, poses[m.link]); });
    grasp.contacts.forEach(function (c) { draw(marker, translateScale(c, MARKER_RADIUS), rgb(c[3])); });
  }
  function paint(canvas, grasp, view) {
    render(grasp, view, canvas.width, canvas.height);
    var ctx = canvas.getContext("2d"); ctx.clearRect(0, 0, canvas.width, canvas.height); ctx.drawImage(glCanvas, 0, 0);
  }
  function initialView(grasp) { return {eye: grasp.eye.slice(), target: grasp.target.slice()}; }

  // Main view: the selected grasp; drag orbits about the target, the wheel zooms.
  var selected = 0, view = data.grasps.length ? initialView(data.grasps[0]) : null;
  var caption = document.getElementById("gp-caption");
  function select(index) {
    selected = index; view = initialView(data.grasps[index]);
    caption.innerHTML = data.grasps[index].caption;
    document.querySelectorAll(".gp-card").forEach(function (card) {
      card.classList.toggle("gp-selected", parseInt(card.dataset.grasp, 10) === index);
    });
    paint(mainCanvas, data.grasps[selected], view);
  }
  function orbit(dAzimuth, dElevation, scale) {
    var offset = sub(view.eye, view.target), r = Math.hypot(offset[0], offset[1], offset[2]) * scale;
    var azimuth = Math.atan2(offset[1], offset[0]) + dAzimuth;
    var elevation = Math.max(-1.5, Math.min(1.5, Math.asin(offset[2] / Math.hypot(offset[0], offset[1], offset[2])) + dElevation));
    view.eye = [view.target[0] + r * Math.cos(elevation) * Math.cos(azimuth),
      view.target[1] + r * Math.cos(elevation) * Math.sin(azimuth), view.target[2] + r * Math.sin(elevation)];
    paint(mainCanvas, data.grasps[selected], view);
  }
  var dragging = null;
  mainCanvas.addEventListener("pointerdown", function (e) { dragging = [e.clientX, e.clientY]; mainCanvas.setPointerCapture(e.pointerId); });
  mainCanvas.addEventListener("pointerup", function () { dragging = null; });
  mainCanvas.addEventListener("pointermove", function (e) {
    if (!dragging || !view) { return; }
    orbit(-(e.clientX - dragging[0]) * 0.01, (e.clientY - dragging[1]) * 0.01, 1);
    dragging = [e.clientX, e.clientY];
  });
  mainCanvas.addEventListener("wheel", function (e) { if (view) { e.preventDefault(); orbit(0, 0, Math.exp(e.deltaY * 0.001)); } },
    {passive: false});
  document.querySelectorAll(".gp-card").forEach(function (card) {
    card.addEventListener("click", function (e) {
      if (e.target.closest("details")) { return; }
      select(parseInt(card.dataset.grasp, 10)); window.scrollTo({top: 0, behavior: "smooth"});
    });
  });

  // Thumbnails: drawn once, when they come near the viewport.
  var thumbs = document.querySelectorAll(".gp-thumb");
  function paintThumb(canvas) {
    if (canvas.dataset.painted) { return; }
    var grasp = data.grasps[parseInt(canvas.dataset.grasp, 10)];
    paint(canvas, grasp, initialView(grasp)); canvas.dataset.painted = "1";
  }
  if ("IntersectionObserver" in window) {
    var observer = new IntersectionObserver(function (entries) {
      entries.forEach(function (entry) { if (entry.isIntersecting) { paintThumb(entry.target); observer.unobserve(entry.target); } });
    }, {rootMargin: "300px"});
    thumbs.forEach(function (t) { observer.observe(t); });
  } else {
    thumbs.forEach(paintThumb);
  }
  var wanted = /grasp=(\d+)/.exec(location.hash);  // #grasp=K opens on grasp K (1-based)
  if (data.grasps.length) { select(wanted ? Math.max(0, Math.min(data.grasps.length - 1, parseInt(wanted[1], 10) - 1)) : 0); }
})();
