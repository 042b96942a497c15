#!/usr/bin/env python3
"""The daemon under the hostile corpus: its peak RSS, and the time from `generation_seconds` to the worker free.

Runs `foldmold serve` (FOLDMOLD_BIN, default target/release/foldmold) on a free port with a temporary data
directory, sends the inputs of tests/tests/hostile.rs (made here) with curl, and prints the daemon's peak RSS
(VmHWM; its generation children are separate processes, bounded by generation_memory_mib) and, for a job stopped
at generation_seconds = 5, the seconds from its limit to the next job's generation starting.

    python3 bench/hostile.py
"""
import json, math, os, socket, subprocess, sys, tempfile, time, urllib.request
from datetime import datetime

BIN = os.environ.get("FOLDMOLD_BIN", "target/release/foldmold")


def grid(n):
    out = []
    for y in range(n + 1):
        for x in range(n + 1):
            out.append(f"v {x * 2} {y * 2} {((x * 7 + y * 3) % 5) * 0.1}")
    at = lambda x, y: y * (n + 1) + x + 1
    for y in range(n):
        for x in range(n):
            out.append(f"f {at(x, y)} {at(x + 1, y)} {at(x + 1, y + 1)}")
            out.append(f"f {at(x, y)} {at(x + 1, y + 1)} {at(x, y + 1)}")
    return "\n".join(out).encode() + b"\n"


def box():
    return b"v 0 0 0\nv 40 0 0\nv 40 30 0\nv 0 30 0\nv 0 0 20\nv 40 0 20\nv 40 30 20\nv 0 30 20\n" \
           b"f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n"


def main():
    d = tempfile.mkdtemp()
    port = socket.socket(); port.bind(("127.0.0.1", 0)); p = port.getsockname()[1]; port.close()
    with open(f"{d}/c.toml", "w") as f:
        f.write(f'listen = "127.0.0.1:{p}"\ndata_dir = "{d}/data"\n[[devices]]\nkind = "sim"\nid = "sim"\n'
                "[limits]\ngeneration_seconds = 5\ngeneration_memory_mib = 1024\nmax_queued_jobs = 100\n"
                "max_failed_jobs = 100\n")
    tok = subprocess.run([BIN, "token", "create", "--name", "ana", "--role", "maker", "--data-dir", f"{d}/data"],
                         capture_output=True, text=True, check=True).stdout.strip().splitlines()[-1]
    daemon = subprocess.Popen([BIN, "serve", "--config", f"{d}/c.toml"], stderr=subprocess.DEVNULL)
    base = f"http://127.0.0.1:{p}"
    for _ in range(200):
        try:
            urllib.request.urlopen(base + "/healthz"); break
        except Exception:
            time.sleep(0.05)

    def curl(*args):
        r = subprocess.run(["curl", "-s", "-o", "-", "-w", "\n%{http_code}", "-H", f"Authorization: Bearer {tok}",
                            *args], capture_output=True)
        body, _, code = r.stdout.rpartition(b"\n")
        return int(code), body

    def mesh(name, data, settings="{}"):
        path = f"{d}/{name}"
        open(path, "wb").write(data)
        open(f"{d}/settings.json", "w").write(settings)
        return curl("-F", f"mesh=@{path};filename={name}", "-F", f"settings=<{d}/settings.json",
                    base + "/api/v1/jobs")

    def pattern(doc):
        open(f"{d}/p.json", "w").write(json.dumps({"pattern": doc}))
        return curl("-H", "content-type: application/json", "--data-binary", f"@{d}/p.json", base + "/api/v1/jobs")

    def job(i):
        return json.loads(curl(base + f"/api/v1/jobs/{i}")[1])

    square = {"schema": "foldmold.pattern/1", "units": "mm",
              "mesh": {"file": "s", "vertices": 0, "faces": 0, "scale": 1.0, "offset": 0.0},
              "sheet": {"name": "cameo-12x12", "width": 304.8, "height": 304.8, "margin": 5.0},
              "material": {"name": "chipboard", "thickness": 0.6}, "pages": 3,
              "pieces": [{"id": "P0", "kind": "island", "page": 0, "outline": [[20, 20], [60, 20], [60, 60], [20, 60]],
                          "holes": []}],
              "paths": [{"page": 0, "kind": "cut", "piece": "P0", "closed": True,
                         "points": [[20, 20], [60, 20], [60, 60], [20, 60]]}]}
    results = []
    results.append(("subdivide 4 of 2,000 faces", mesh("grid.obj", grid(32), '{"subdivide": 4}')[0]))
    disc = "".join(f"v {50 * math.cos(i / 1e5 * 6.2832)} {50 * math.sin(i / 1e5 * 6.2832)} 0\n" for i in range(100000))
    disc += "f " + " ".join(str(i) for i in range(1, 100001)) + "\n"
    results.append(("one face of 100,000 corners", mesh("disc.obj", disc.encode())[0]))
    results.append(("a 20 MB number", mesh("big.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 " + b"9" * (20 << 20) + b"\nf 1 2 3\n")[0]))
    results.append(("14 MB of settings", mesh("box.obj", box(), json.dumps({"sheet": "a" * (14 << 20)}))[0]))
    many = dict(square, paths=[dict(square["paths"][0])] * 300000)
    results.append(("300,000 paths", pattern(many)[0]))
    one = dict(square, paths=[dict(square["paths"][0], closed=False,
                                   points=[[30 + (i % 100) * 0.1, 30 + (i // 10000) * 0.1] for i in range(1000000)])])
    results.append(("one path of 1,000,000 points", pattern(one)[0]))
    code, body = pattern(square)
    sq = json.loads(body)["id"]
    results.append(("PNG of 3 sheets at 1200 dpi", curl(base + f"/api/v1/jobs/{sq}/pattern.png?dpi=1200")[0]))
    results.append(("PNG of 1 sheet at 600 dpi (drawn)", curl("-o", "/dev/null", base + f"/api/v1/jobs/{sq}/pattern.png?dpi=600&page=0")[0]))
    # 204,800 faces, within max_faces: stopped at generation_seconds.
    code, body = mesh("slow.obj", grid(80), '{"subdivide": 2}')
    slow = json.loads(body)["id"]
    code, body = mesh("next.obj", box())
    nxt = json.loads(body)["id"]
    while job(nxt)["timings"]["generation_started_at"] is None or job(slow)["state"] == "generating":
        time.sleep(0.05)
    s, n = job(slow), job(nxt)
    ts = lambda t: datetime.fromisoformat(t.replace("Z", "+00:00")).timestamp()
    freed = ts(n["timings"]["generation_started_at"]) - (ts(s["timings"]["generation_started_at"]) + 5)
    status = open(f"/proc/{daemon.pid}/status").read()
    hwm = [l for l in status.splitlines() if l.startswith("VmHWM")][0]
    healthy = urllib.request.urlopen(base + "/healthz").status
    daemon.terminate(); daemon.wait(60)
    for what, code in results:
        print(f"{code}  {what}")
    print(f"slow job: {s['state']}: {s['error']}")
    print(f"worker free {freed:.2f} s after generation_seconds; /healthz {healthy}; daemon {hwm}")


if __name__ == "__main__":
    sys.exit(main())
