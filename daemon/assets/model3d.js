// FoldMold dashboard: the 3D view of a job's model, coloured by piece, linked both ways with the sheets.
// A small hand-written WebGL 1 viewer (no library): drag to turn, wheel or pinch to zoom, tap a face to see its
// piece and sheet; a piece's button on a sheet shows where it goes on the model. Without WebGL the page keeps its
// flat previews and says why.
(function () {
  "use strict";
  var box = document.getElementById("model3d");
  if (!box) return;
  var job = box.getAttribute("data-job");

  function hue(i) {
    // Golden-angle hues: neighbouring piece names get far-apart colours.
    var h = (i * 137.508) % 360 / 60, c = 0.62, x = c * (1 - Math.abs(h % 2 - 1)), m = 0.3;
    var rgb = h < 1 ? [c, x, 0] : h < 2 ? [x, c, 0] : h < 3 ? [0, c, x] : h < 4 ? [0, x, c] : h < 5 ? [x, 0, c] : [c, 0, x];
    return [rgb[0] + m, rgb[1] + m, rgb[2] + m];
  }

  function say(text) {
    var p = document.createElement("p");
    p.className = "no3d";
    p.textContent = text;
    box.parentNode.insertBefore(p, box);
  }

  var canvas = document.createElement("canvas");
  var gl = null;
  try { gl = canvas.getContext("webgl", { antialias: true, preserveDrawingBuffer: true }); } catch (_) { gl = null; }
  if (!gl) {
    box.setAttribute("data-no-webgl", "1");
    say("This browser cannot draw the 3D view (no WebGL); the sheet previews below show every piece.");
    return;
  }

  fetch("/jobs/" + job + "/model.bin", { credentials: "same-origin" })
    .then(function (r) { return r.ok ? r.arrayBuffer() : r.text().then(function (t) { throw new Error(t); }); })
    .then(function (buf) { start(decode(buf)); })
    .catch(function () {
      box.setAttribute("data-no-model", "1");
      say("The 3D view is not available for this pattern; the sheet previews below show every piece.");
    });

  // The binary model (see daemon/src/dashboard/model3d.rs): "FM3D", version, a JSON header, then per piece its
  // triangles as 16-bit steps of the model's box.
  function decode(buf) {
    var dv = new DataView(buf);
    var magic = String.fromCharCode(dv.getUint8(0), dv.getUint8(1), dv.getUint8(2), dv.getUint8(3));
    if (magic !== "FM3D" || dv.getUint32(4, true) !== 1) throw new Error("not a model");
    var len = dv.getUint32(8, true);
    var head = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 12, len)));
    var q = new Uint16Array(buf, 12 + len);
    var lo = head.lo, span = [head.hi[0] - head.lo[0], head.hi[1] - head.lo[1], head.hi[2] - head.lo[2]];
    var at = 0;
    var pieces = head.pieces.map(function (p) {
      var n = p.tris * 9, tri = new Float32Array(n);
      for (var k = 0; k < n; k++) { var d = k % 3; tri[k] = lo[d] + q[at + k] / 65535 * span[d]; }
      at += n;
      return { id: p.id, sheet: p.sheet, rib: p.kind === "rib", tri: tri };
    });
    return { pieces: pieces, faces: head.faces, triangles: head.triangles, thinned: head.thinned };
  }

  function shader(type, src) {
    var s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    return s;
  }

  function program(vs, fs) {
    var p = gl.createProgram();
    gl.attachShader(p, shader(gl.VERTEX_SHADER, vs));
    gl.attachShader(p, shader(gl.FRAGMENT_SHADER, fs));
    gl.linkProgram(p);
    return p;
  }

  function start(model) {
    var pieces = model.pieces || [];
    var tris = 0, islandTris = 0, ribs = 0;
    pieces.forEach(function (p) {
      tris += p.tri.length / 9;
      if (p.rib) ribs++; else islandTris += p.tri.length / 9;
    });
    // The ribs stand round the model and hide it: shown on asking (the tick box, or picking a rib on its sheet).
    var showRibs = false;
    if (tris === 0) { box.setAttribute("data-no-model", "1"); return; }
    var pos = new Float32Array(tris * 9), nor = new Float32Array(tris * 9), col = new Float32Array(tris * 9);
    var pick = new Float32Array(tris * 3);
    var lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    var t = 0;
    pieces.forEach(function (p, i) {
      var c = hue(i), a = p.tri;
      for (var k = 0; k < a.length; k += 9) {
        var ux = a[k + 3] - a[k], uy = a[k + 4] - a[k + 1], uz = a[k + 5] - a[k + 2];
        var vx = a[k + 6] - a[k], vy = a[k + 7] - a[k + 1], vz = a[k + 8] - a[k + 2];
        var nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
        var l = Math.sqrt(nx * nx + ny * ny + nz * nz) || 1;
        for (var v = 0; v < 3; v++) {
          for (var d = 0; d < 3; d++) {
            var val = a[k + v * 3 + d];
            pos[t * 9 + v * 3 + d] = val;
            lo[d] = Math.min(lo[d], val);
            hi[d] = Math.max(hi[d], val);
            col[t * 9 + v * 3 + d] = c[d];
          }
          nor[t * 9 + v * 3] = nx / l; nor[t * 9 + v * 3 + 1] = ny / l; nor[t * 9 + v * 3 + 2] = nz / l;
          pick[t * 3 + v] = i + 1;
        }
        t++;
      }
    });
    var centre = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2];
    // Half the bounding box's diagonal, with a margin: the model fits the view whichever way it is turned.
    var radius = Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) * 0.55 || 1;

    function buffer(data) {
      var b = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, b);
      gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
      return b;
    }
    var bPos = buffer(pos), bNor = buffer(nor), bCol = buffer(col), bPick = buffer(pick);
    var vs = "attribute vec3 p; attribute vec3 n; attribute vec3 c; attribute float k; uniform mat4 m; uniform mat3 r;" +
      "uniform float sel; varying vec3 vc; varying float vk; varying float vl;" +
      "void main() { gl_Position = m * vec4(p, 1.0); vec3 nn = normalize(r * n);" +
      " vl = 0.35 + 0.65 * abs(nn.z); vc = c; vk = k; }";
    var fs = "precision mediump float; uniform float sel; uniform float picking; varying vec3 vc; varying float vk; varying float vl;" +
      "void main() { if (picking > 0.5) { float id = floor(vk + 0.5); gl_FragColor = vec4(mod(id, 256.0) / 255.0, floor(id / 256.0) / 255.0, 0.0, 1.0); return; }" +
      " vec3 c = vc * vl; if (sel > 0.5) { if (abs(vk - sel) < 0.5) { c = mix(c, vec3(1.0, 0.85, 0.1), 0.45); } else { c = mix(c, vec3(0.85), 0.6); } }" +
      " gl_FragColor = vec4(c, 1.0); }";
    var prog = program(vs, fs);
    var at = {
      p: gl.getAttribLocation(prog, "p"), n: gl.getAttribLocation(prog, "n"),
      c: gl.getAttribLocation(prog, "c"), k: gl.getAttribLocation(prog, "k")
    };
    var un = {
      m: gl.getUniformLocation(prog, "m"), r: gl.getUniformLocation(prog, "r"),
      sel: gl.getUniformLocation(prog, "sel"), picking: gl.getUniformLocation(prog, "picking")
    };
    function bind(b, loc, size) {
      if (loc < 0) return;
      gl.bindBuffer(gl.ARRAY_BUFFER, b);
      gl.enableVertexAttribArray(loc);
      gl.vertexAttribPointer(loc, size, gl.FLOAT, false, 0, 0);
    }

    box.hidden = false;
    box.appendChild(canvas);
    // Over the view: the ribs on or off (they stand round the model and can hide it), and a note when a large
    // model is shown thinned.
    var tools = document.createElement("div");
    tools.className = "model3d-tools";
    var toggle = null;
    if (ribs > 0) {
      var label = document.createElement("label");
      label.className = "check";
      toggle = document.createElement("input");
      toggle.type = "checkbox";
      toggle.checked = false;
      toggle.id = "model3d-ribs";
      label.appendChild(toggle);
      label.appendChild(document.createTextNode(" Show the ribs (" + ribs + ")"));
      tools.appendChild(label);
      toggle.addEventListener("change", function () {
        showRibs = toggle.checked;
        if (!showRibs && selected && pieces[selected - 1].rib) select("", false); else redraw();
      });
    }
    if (model.thinned) {
      var note = document.createElement("p");
      note.className = "model3d-note";
      note.textContent = "Shown with " + model.triangles.toLocaleString("en") + " of its " +
        model.faces.toLocaleString("en") + " triangles, thinned for viewing; the sheets are exact.";
      tools.appendChild(note);
    }
    if (tools.firstChild) box.appendChild(tools);
    canvas.setAttribute("role", "img");
    canvas.setAttribute("aria-label", "The model in 3D, coloured by piece (" + (pieces.length - ribs) + " pieces" +
      (ribs ? ", " + ribs + " ribs" : "") + "): drag to turn it, tap a face to find its sheet");
    var yaw = 0.6, pitch = -0.5, zoom = 1, selected = 0;

    function matrices() {
      var cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
      // Rotation: about Z (yaw, the model's up axis), then about X (pitch).
      var r = [cy, -sy * cp, sy * sp, sy, cy * cp, -cy * sp, 0, sp, cp];
      // Column-major mat3 of r (rows above).
      var r3 = [r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8]];
      var aspect = canvas.width / Math.max(1, canvas.height);
      var s = zoom / radius;
      var sx = aspect >= 1 ? s / aspect : s, syy = aspect >= 1 ? s : s * aspect;
      var tx = -(r[0] * centre[0] + r[1] * centre[1] + r[2] * centre[2]);
      var ty = -(r[3] * centre[0] + r[4] * centre[1] + r[5] * centre[2]);
      var tz = -(r[6] * centre[0] + r[7] * centre[1] + r[8] * centre[2]);
      var zs = -0.5 / radius;
      var m = [
        sx * r[0], syy * r[3], zs * r[6], 0,
        sx * r[1], syy * r[4], zs * r[7], 0,
        sx * r[2], syy * r[5], zs * r[8], 0,
        sx * tx, syy * ty, zs * tz, 1
      ];
      return { m: m, r: r3 };
    }

    function draw(picking) {
      var w = Math.max(1, Math.round(box.clientWidth * (window.devicePixelRatio || 1)));
      var h = Math.max(1, Math.round(box.clientHeight * (window.devicePixelRatio || 1)));
      if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
      gl.viewport(0, 0, w, h);
      gl.enable(gl.DEPTH_TEST);
      if (picking) gl.clearColor(0, 0, 0, 1); else gl.clearColor(1, 1, 1, 1);
      gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
      gl.useProgram(prog);
      var mm = matrices();
      gl.uniformMatrix4fv(un.m, false, new Float32Array(mm.m));
      gl.uniformMatrix3fv(un.r, false, new Float32Array(mm.r));
      gl.uniform1f(un.sel, selected);
      gl.uniform1f(un.picking, picking ? 1 : 0);
      bind(bPos, at.p, 3); bind(bNor, at.n, 3); bind(bCol, at.c, 3); bind(bPick, at.k, 1);
      // Islands come first in the buffers, then the ribs: hiding the ribs draws the islands only.
      gl.drawArrays(gl.TRIANGLES, 0, (showRibs ? tris : islandTris) * 3);
    }

    var queued = false;
    function redraw() {
      if (queued) return;
      queued = true;
      requestAnimationFrame(function () { queued = false; draw(false); canvas.setAttribute("data-drawn", "1"); });
    }

    // The piece under a point of the canvas (CSS pixels from its top-left), or null.
    function pieceAt(x, y) {
      draw(true);
      var dpr = canvas.width / Math.max(1, canvas.clientWidth);
      var px = new Uint8Array(4);
      gl.readPixels(Math.round(x * dpr), Math.round(canvas.height - y * dpr), 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
      draw(false);
      var id = px[0] + px[1] * 256;
      return id > 0 && pieces[id - 1] ? pieces[id - 1] : null;
    }

    function select(id, from3d) {
      var index = 0;
      for (var i = 0; i < pieces.length; i++) if (pieces[i].id === id) index = i + 1;
      selected = index;
      if (index && pieces[index - 1].rib && !showRibs) { showRibs = true; if (toggle) toggle.checked = true; }
      box.setAttribute("data-selected", index ? id : "");
      var buttons = document.querySelectorAll("button.piece");
      for (var b = 0; b < buttons.length; b++) {
        buttons[b].setAttribute("aria-pressed", buttons[b].getAttribute("data-piece") === id ? "true" : "false");
      }
      var figures = document.querySelectorAll(".sheets figure");
      var piece = index ? pieces[index - 1] : null;
      for (var f = 0; f < figures.length; f++) {
        var on = piece && figures[f].getAttribute("data-sheet") === String(piece.sheet);
        if (on) figures[f].setAttribute("data-selected", "1"); else figures[f].removeAttribute("data-selected");
        if (on && from3d) figures[f].scrollIntoView({ block: "nearest" });
      }
      redraw();
    }

    // Turning and zooming with a mouse, a pen or fingers.
    var pointers = {}, moved = 0, last = null, pinch = 0;
    canvas.addEventListener("pointerdown", function (e) {
      pointers[e.pointerId] = [e.clientX, e.clientY];
      moved = 0; last = [e.clientX, e.clientY];
      try { canvas.setPointerCapture(e.pointerId); } catch (_) { /* a pointer the browser does not track */ }
    });
    canvas.addEventListener("pointermove", function (e) {
      if (!pointers[e.pointerId]) return;
      pointers[e.pointerId] = [e.clientX, e.clientY];
      var ids = Object.keys(pointers);
      if (ids.length === 2) {
        var a = pointers[ids[0]], b = pointers[ids[1]];
        var d = Math.hypot(a[0] - b[0], a[1] - b[1]);
        if (pinch) zoom = Math.max(0.3, Math.min(8, zoom * d / pinch));
        pinch = d; moved += 10; redraw();
        return;
      }
      var dx = e.clientX - last[0], dy = e.clientY - last[1];
      last = [e.clientX, e.clientY];
      moved += Math.abs(dx) + Math.abs(dy);
      yaw += dx * 0.01; pitch = Math.max(-1.55, Math.min(1.55, pitch + dy * 0.01));
      redraw();
    });
    function up(e) {
      var was = pointers[e.pointerId];
      delete pointers[e.pointerId];
      pinch = 0;
      if (was && moved < 6 && e.type === "pointerup") {
        var r = canvas.getBoundingClientRect();
        var p = pieceAt(e.clientX - r.left, e.clientY - r.top);
        select(p ? p.id : "", true);
      }
    }
    canvas.addEventListener("pointerup", up);
    canvas.addEventListener("pointercancel", up);
    canvas.addEventListener("wheel", function (e) {
      e.preventDefault();
      zoom = Math.max(0.3, Math.min(8, zoom * (e.deltaY < 0 ? 1.1 : 1 / 1.1)));
      redraw();
    }, { passive: false });
    window.addEventListener("resize", redraw);

    // A piece's button on a sheet shows where the piece goes (the sheet list is a live region: delegate).
    document.addEventListener("click", function (e) {
      var b = e.target && e.target.closest ? e.target.closest("button.piece") : null;
      if (!b) return;
      select(b.getAttribute("data-piece"), false);
      box.scrollIntoView({ block: "nearest" });
    });

    // The job's content is a live region that is fetched again on every change: put the view back in its place.
    document.addEventListener("foldmold:region", function () {
      var fresh = document.getElementById("model3d");
      if (fresh && fresh !== box) {
        fresh.replaceWith(box);
        select(selected ? pieces[selected - 1].id : "", false);
      }
    });

    window.__foldmold3d = {
      pieces: pieces.map(function (p) { return p.id; }),
      ribs: pieces.filter(function (p) { return p.rib; }).map(function (p) { return p.id; }),
      triangles: tris,
      faces: model.faces,
      thinned: !!model.thinned,
      showRibs: function (on) { if (toggle) toggle.checked = !!on; showRibs = !!on && ribs > 0; redraw(); return showRibs; },
      pieceAt: function (x, y) { var p = pieceAt(x, y); return p ? p.id : null; },
      select: select,
      selected: function () { return selected ? pieces[selected - 1].id : null; }
    };
    canvas.setAttribute("data-pieces", String(pieces.length));
    redraw();
  }
})();
