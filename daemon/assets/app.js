// FoldMold dashboard: live updates over server-sent events, no library.
//
// The page's <body data-after="N"> names the last event the server had when it rendered the page, so nothing
// stored in between is missed. Stored events (`job`, `device`) make every live region (an element with
// data-live="URL") fetch its fresh HTML from the server; data-live-on limits a region to the events of one
// job ("job:12"). Progress notes update bars and times in place.
(function () {
  "use strict";
  var after = document.body.getAttribute("data-after");
  var regions = document.querySelectorAll("[data-live]");

  // Filters apply as soon as they change; the Apply button stays for no-script use.
  var filters = document.querySelector("form.filters");
  if (filters) {
    filters.addEventListener("change", function () { filters.submit(); });
  }

  if (after === null || !window.EventSource || regions.length === 0) {
    return;
  }

  function wants(region, ev) {
    var on = region.getAttribute("data-live-on") || "all";
    if (on === "all") return true;
    if (!ev || ev.subject !== "job") return false;
    return on === "job:" + ev.subject_id;
  }

  var due = [];
  var timer = null;
  function refresh(region) {
    if (due.indexOf(region) < 0) due.push(region);
    if (timer) return;
    timer = setTimeout(function () {
      var todo = due;
      due = [];
      timer = null;
      todo.forEach(load);
    }, 120);
  }

  function load(region) {
    fetch(region.getAttribute("data-live"), { credentials: "same-origin", headers: { "Accept": "text/html" } })
      .then(function (r) {
        if (r.redirected || r.status === 401) {
          // Logged out (token revoked): the page itself goes to the login form.
          window.location.reload();
          return null;
        }
        return r.ok ? r.text() : null;
      })
      .then(function (html) {
        if (typeof html === "string") {
          region.innerHTML = html;
          region.setAttribute("data-updated", String(Date.now()));
        }
      })
      .catch(function () { /* the stream's reconnect brings the next update */ });
  }

  function onStored(e) {
    var ev = null;
    try { ev = JSON.parse(e.data); } catch (_) { return; }
    for (var i = 0; i < regions.length; i++) {
      if (wants(regions[i], ev)) refresh(regions[i]);
    }
  }

  function duration(s) {
    if (typeof s !== "number" || !isFinite(s)) return "";
    s = Math.max(0, Math.round(s));
    if (s < 60) return s + " s left";
    var m = Math.floor(s / 60);
    var r = s % 60;
    if (m < 60) return m + " min " + (r < 10 ? "0" : "") + r + " s left";
    return Math.floor(m / 60) + " h " + (m % 60) + " min left";
  }

  function onProgress(e) {
    var note = null;
    try { note = JSON.parse(e.data); } catch (_) { return; }
    var boxes = document.querySelectorAll('[data-progress-job="' + note.job + '"]');
    for (var i = 0; i < boxes.length; i++) {
      var box = boxes[i];
      var bar = box.querySelector("progress");
      var pct = Math.round(Math.max(0, Math.min(1, note.progress)) * 100);
      if (bar) {
        bar.value = note.progress;
        bar.max = 1;
        bar.textContent = pct + "%";
      }
      var label = box.querySelector(".pct");
      if (label) label.textContent = pct + "%";
      var left = box.querySelector(".left");
      if (left) left.textContent = note.paused ? "paused" : duration(note.seconds_left);
      box.setAttribute("data-progress", String(note.progress));
    }
  }

  var source = new EventSource("/dashboard/events?after=" + encodeURIComponent(after));
  source.addEventListener("job", onStored);
  source.addEventListener("device", onStored);
  source.addEventListener("progress", onProgress);
  source.addEventListener("open", function () { document.body.setAttribute("data-live-ready", "1"); });
  // Let go of the connection when the page goes away, so streams of pages left behind never hold the browser's
  // few connections to this host.
  window.addEventListener("pagehide", function () { source.close(); });
})();
