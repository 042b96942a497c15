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

  // Times as the reader thinks of them: "just now", "5 min ago", "3 h ago" within a day, else the date and time
  // in the reader's own time zone; the exact time (local and as the server wrote it, UTC) in the title. Kept
  // fresh every 30 s.
  function ago(d, now) {
    var s = Math.round((now - d.getTime()) / 1000);
    if (s < -60) return null;
    if (s < 45) return "just now";
    if (s < 3600) return Math.max(1, Math.round(s / 60)) + " min ago";
    if (s < 86400) return Math.round(s / 3600) + " h ago";
    return null;
  }
  function localTimes(root) {
    var times = (root || document).querySelectorAll("time[datetime]");
    var now = Date.now();
    for (var i = 0; i < times.length; i++) {
      var t = times[i];
      var d = new Date(t.getAttribute("datetime"));
      if (isNaN(d.getTime())) continue;
      if (!t.getAttribute("data-local")) {
        var exact = d.toLocaleString([], { dateStyle: "medium", timeStyle: "short" });
        t.setAttribute("title", exact + " (" + t.textContent + ")");
        t.setAttribute("data-local", exact);
      }
      t.textContent = ago(d, now) || t.getAttribute("data-local");
    }
  }
  setInterval(function () { localTimes(document); }, 30000);
  localTimes(document);
  document.addEventListener("foldmold:region", function (e) { localTimes(e.detail); });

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

  // Someone in the middle of a confirmation, typing in a region or with a box ticked that they have not sent yet
  // (the "material loaded" tick of a start form) keeps it as it is until they are done.
  function busy(region) {
    if (region.querySelector("details.confirm[open]")) return true;
    var boxes = region.querySelectorAll("form[method=post] input[type=checkbox]");
    for (var i = 0; i < boxes.length; i++) {
      if (boxes[i].checked !== boxes[i].defaultChecked) return true;
    }
    var a = document.activeElement;
    return !!(a && region.contains(a) && /^(INPUT|TEXTAREA|SELECT)$/.test(a.tagName));
  }

  function load(region) {
    if (busy(region)) {
      setTimeout(function () { refresh(region); }, 1000);
      return;
    }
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
        // The same HTML as last time is left in place: a control someone is reaching for stays the same element.
        if (typeof html === "string" && html !== region.fmShown) {
          region.fmShown = html;
          region.innerHTML = html;
          region.setAttribute("data-updated", String(Date.now()));
          document.dispatchEvent(new CustomEvent("foldmold:region", { detail: region }));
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
    if (s < 60) return s + " s";
    var m = Math.floor(s / 60);
    var r = s % 60;
    if (m < 60) return m + " min " + (r < 10 ? "0" : "") + r + " s";
    return Math.floor(m / 60) + " h " + (m % 60) + " min";
  }

  function onProgress(e) {
    var note = null;
    try { note = JSON.parse(e.data); } catch (_) { return; }
    var boxes = document.querySelectorAll('[data-progress-job="' + note.job + '"]');
    var sheetFraction = typeof note.sheet_progress === "number" ? note.sheet_progress : note.progress;
    for (var i = 0; i < boxes.length; i++) {
      var box = boxes[i];
      var bar = box.querySelector("progress");
      var pct = Math.round(Math.max(0, Math.min(1, sheetFraction)) * 100);
      if (bar) {
        bar.value = sheetFraction;
        bar.max = 1;
        bar.textContent = pct + "%";
      }
      var label = box.querySelector(".pct");
      if (label) label.textContent = pct + "%";
      var n = box.querySelector(".sheet-n");
      if (n && typeof note.sheet === "number") n.textContent = String(note.sheet);
      var left = box.querySelector(".left");
      if (left) {
        left.textContent = note.paused ? "paused"
          : (typeof note.seconds_left === "number" ? duration(note.seconds_left) + " left for this sheet" : "");
      }
      var jobPct = box.querySelector(".job-pct");
      var jobLeft = box.querySelector(".job-left");
      if (jobLeft) {
        var overall = Math.round(Math.max(0, Math.min(1, note.progress)) * 100) + "%";
        jobLeft.textContent = "";
        jobLeft.appendChild(document.createTextNode("job "));
        var span = document.createElement("span");
        span.className = "job-pct";
        span.textContent = overall;
        jobLeft.appendChild(span);
        if (!note.paused && typeof note.job_seconds_left === "number") {
          jobLeft.appendChild(document.createTextNode(" · " + duration(note.job_seconds_left) + " left for the job"));
        }
      } else if (jobPct) {
        jobPct.textContent = Math.round(note.progress * 100) + "%";
      }
      box.setAttribute("data-progress", String(note.progress));
      box.classList.remove("stale");
    }
  }

  // The connection: a banner says when it is lost and that it is being restored; live figures are marked stale
  // until it is back, and every live region is fetched again then, so nothing missed stays shown.
  var banner = document.createElement("div");
  banner.id = "connection";
  banner.className = "connection";
  banner.setAttribute("role", "status");
  banner.setAttribute("aria-live", "polite");
  banner.hidden = true;
  document.body.insertBefore(banner, document.body.firstChild);
  var lost = false;
  var lastId = after;
  var source = null;
  var retry = 1000;

  function setLost(yes) {
    if (yes === lost) return;
    lost = yes;
    document.body.setAttribute("data-connection", yes ? "lost" : "live");
    banner.hidden = !yes;
    banner.textContent = yes ? "Connection to the workshop lost \u2014 reconnecting\u2026 What you see may be out of date." : "";
    var boxes = document.querySelectorAll("[data-progress-job]");
    for (var i = 0; i < boxes.length; i++) boxes[i].classList.toggle("stale", yes);
    if (!yes) {
      for (var j = 0; j < regions.length; j++) refresh(regions[j]);
    }
  }

  function track(handler) {
    return function (e) {
      if (e.lastEventId) lastId = e.lastEventId;
      handler(e);
    };
  }

  function connect() {
    source = new EventSource("/dashboard/events?after=" + encodeURIComponent(lastId));
    source.addEventListener("job", track(onStored));
    source.addEventListener("device", track(onStored));
    source.addEventListener("progress", onProgress);
    source.addEventListener("open", function () {
      retry = 1000;
      setLost(false);
      document.body.setAttribute("data-live-ready", "1");
    });
    source.addEventListener("error", function () {
      setLost(true);
      if (source.readyState === EventSource.CLOSED) {
        // The browser gave up (the server answered with an error): try again, more slowly each time.
        source.close();
        setTimeout(connect, retry);
        retry = Math.min(retry * 2, 15000);
      }
    });
  }
  connect();
  // Let go of the connection when the page goes away, so streams of pages left behind never hold the browser's
  // few connections to this host.
  window.addEventListener("pagehide", function () { if (source) source.close(); });
})();
