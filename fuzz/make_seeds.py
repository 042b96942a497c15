#!/usr/bin/env python3
"""Writes the small hand-made seed inputs of fuzz/seeds/ (the meshes of /work/shared/meshes and examples/ are
added to the corpus by run.sh). Run it again after changing it; the output is deterministic."""
import json, os, struct

here = os.path.dirname(os.path.abspath(__file__))

def put(target, name, data):
    d = os.path.join(here, "seeds", target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())

cube_v = [(0,0,0),(40,0,0),(40,40,0),(0,40,0),(0,0,40),(40,0,40),(40,40,40),(0,40,40)]
cube_f = [(1,4,3,2),(5,6,7,8),(1,2,6,5),(2,3,7,6),(3,4,8,7),(4,1,5,8)]
obj = "".join(f"v {x} {y} {z}\n" for x,y,z in cube_v) + "".join("f " + " ".join(map(str,f)) + "\n" for f in cube_f)
put("mesh_obj", "cube.obj", obj)
put("mesh_obj", "groups.obj", "o a\ng top\nusemtl red\n" + obj.replace("f 5 6 7 8", "f -4/1/1 -3//2 -2/3 -1"))
put("mesh_obj", "fan.obj", "v 0 0 0\nv 0 0 40\nv 40 0 0\nv 0 40 0\nv -40 -40 0\nf 1 2 3\nf 2 1 4\nf 1 2 5\n")
put("mesh_obj", "concave.obj", "v 0 0 0\nv 40 0 0\nv 40 40 0\nv 20 10 0\nv 0 40 0\nf 1 2 3 4 5\n")

tris = []
for a,b,c,d in cube_f:
    tris += [(a,b,c),(a,c,d)]
def binstl(header, tris, count=None):
    out = header.ljust(80, b" ")[:80] + struct.pack("<I", len(tris) if count is None else count)
    for t in tris:
        out += struct.pack("<3f", 0, 0, 0)
        for i in t:
            out += struct.pack("<3f", *cube_v[i-1])
        out += b"\0\0"
    return out
put("mesh_stl", "cube.stl", binstl(b"binary cube", tris))
put("mesh_stl", "solid-header.stl", binstl(b"solid but binary", tris[:2]))
ascii = "solid cube\n" + "".join(
    "facet normal 0 0 0\nouter loop\n" + "".join("vertex %g %g %g\n" % cube_v[i-1] for i in t) + "endloop\nendfacet\n"
    for t in tris) + "endsolid cube\n"
put("mesh_stl", "cube-ascii.stl", ascii)

put("mesh_ply", "cube-ascii.ply",
    "ply\nformat ascii 1.0\ncomment seed\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n"
    "element face 6\nproperty list uchar int vertex_indices\nend_header\n"
    + "".join(f"{x} {y} {z}\n" for x,y,z in cube_v) + "".join("4 " + " ".join(str(i-1) for i in f) + "\n" for f in cube_f))
for endian, fmt in [("little", "<"), ("big", ">")]:
    body = b"".join(struct.pack(fmt + "3f", *v) for v in cube_v)
    body += b"".join(struct.pack(fmt + "B4i", 4, *[i-1 for i in f]) for f in cube_f)
    put("mesh_ply", f"cube-{endian}.ply",
        f"ply\nformat binary_{endian}_endian 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n"
        "element face 6\nproperty list uchar int vertex_indices\nend_header\n".encode() + body)

for name, s in {
    "empty.json": {},
    "fit.json": {"fit_size": 150, "sheet": "a4", "material": "chipboard", "open_faces": "top"},
    "many.json": {"units": "cm", "scale": 2.5, "sheet": "300x200", "margin": 8, "spacing": 3, "tab_height": 6,
                  "seam_angle": 60, "cut_edges": [[0, 1]], "keep_edges": [[1, 2]], "group": "sheet",
                  "faces": 500, "labels": False, "joint": "glue_tab", "joint_every": 2, "score_density": 3,
                  "score_axis": "z", "ribs": [1, 2, 0], "rib_planes": [{"axis": "x", "offset": 4, "rotation": 10}],
                  "group_materials": {"lid": "chipboard"}, "wax_coat": 0.2, "thickness": 0.5},
    "bad.json": {"fit_size": -3, "colour": "red"},
}.items():
    put("settings_json", name, json.dumps(s))

def square_pattern(pages):
    pieces, paths = [], []
    for p in range(pages):
        a, b = 20.0, 60.0
        o = [[a, a], [b, a], [b, b], [a, b]]
        pieces.append({"id": f"P{p}", "kind": "island", "page": p, "outline": o, "holes": []})
        paths.append({"page": p, "kind": "score", "piece": f"P{p}", "closed": False, "points": [[a, 40], [b, 40]]})
        paths.append({"page": p, "kind": "cut", "piece": f"P{p}", "closed": True, "points": o})
    return {"schema": "foldmold.pattern/1", "units": "mm",
            "mesh": {"file": "squares", "vertices": 0, "faces": 0, "scale": 1.0, "offset": 0.0},
            "sheet": {"name": "cameo-12x12", "width": 304.8, "height": 304.8, "margin": 5.0},
            "material": {"name": "chipboard", "thickness": 0.6},
            "pages": pages, "pieces": pieces, "paths": paths,
            "warnings": [{"code": "seed", "message": "a seed"}]}
put("pattern_json", "squares.json", json.dumps(square_pattern(2)))

for i, line in enumerate([
    "ok", "error:20", "ALARM:2", "Grbl 1.1h ['$' for help]", "[MSG:'$H'|'$X' to unlock]", "[VER:1.1h.20190825:]",
    "[OPT:VZL,15,128]", "[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]", "$32=1", "$30=1000 (max spindle)", ">G21:ok",
    "<Idle|MPos:0.000,0.000,0.000|FS:0,0|WCO:0.000,0.000,0.000>", "<Hold:1|WPos:1.5,2.5,0|Bf:15,128|F:500>",
]):
    put("grbl_line", f"line{i:02}", line)
for i, s in enumerate([
    b"<Idle|MPos:0.000,0.000,0.000|FS:0,0|WCO:0.000,0.000,0.000>",
    b"<Run|WPos:10.5,20.25|Bf:3,60|FS:1200,500|A:S>",
    b"\x01Door:2|MPos:1,2,3,4|F:100",
    b"\x01Alarm|Bf:0,0|WCO:1,1,1",
]):
    put("grbl_status", f"status{i}", s)
for i, r in enumerate([b"\x01\x01\x01\x01\x01\x01\x01\x010\x03", b"\x3f\x3f\x3f\x3f\x3f\x3f\x3f\x3f    100,   200\x03",
                       b"\x03\x03\x03\x03\x03\x03\x03\x03CAMEO 4 V1.10    \x03", b"4\x03"]):
    put("gpgl_reply", f"reply{i}", r)

# unfold: byte 0 → 3 + n % 10 vertices, byte 1 the settings, 3 bytes per vertex (× 4 mm), faces (head odd = quad).
def unfold_seed(verts, faces, knobs):
    out = bytes([len(verts) - 3, knobs]) + bytes(c for v in verts for c in v)
    for f in faces:
        out += bytes([len(f) - 3]) + bytes(i - 1 for i in f)
    return out
grid = [(x // 4, y // 4, z // 4) for x, y, z in cube_v]
put("unfold", "cube", unfold_seed(grid, cube_f, 0))
put("unfold", "cube-open-top", unfold_seed(grid, cube_f, 1 | 2))
put("unfold", "open-box", unfold_seed(grid, cube_f[:1] + cube_f[2:], 8 | 0x30))
put("unfold", "tetra", unfold_seed([(0,0,0),(10,0,0),(0,10,0),(0,0,10)], [(1,3,2),(1,2,4),(2,3,4),(3,1,4)], 4))
