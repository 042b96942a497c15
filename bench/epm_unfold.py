"""Unfold one mesh with Blender's Export Paper Model add-on, headless, and print one line of JSON.

    blender --background --factory-startup --python bench/epm_unfold.py -- MESH OUT.pdf [--fit-size MM]

The mesh is imported with Blender's own importer for its extension, scaled so that its largest dimension is
`--fit-size` mm (default 150), and exported by the add-on's operator `export_mesh.paper_model` on A4 portrait
(210 x 297 mm, 5 mm margin, tabs on, no texture) with islands limited so that they fit the printable area with their tabs and titles. The time reported
is the operator's run (the add-on's unfold, tabs, page layout and writing the PDF) measured here, so Blender's
start-up and the import are not in it; the import is reported on its own.

The add-on is only called, through its operator; its island and page counts are read from the `Unfolder` object
the operator makes, by wrapping `Unfolder.save` for the duration of the call.
"""

import json
import sys
import time

import addon_utils
import bpy

ADDON = "io_export_paper_model"
A4 = (0.210, 0.297)  # metres: Blender lengths are metres, the add-on writes millimetres
MARGIN = 0.005
TAB = 0.005  # the add-on's tab width and text size (its default)
# The model is built this many times larger than the pattern and the add-on's "Scale" (a divisor of all dimensions
# on export) is set to it, as one would in Blender: the add-on's checks use absolute tolerances (a face under
# 1e-6 square units is "zero-area"), which small triangles of a 150 mm model would trip.
MODEL_SCALE = 10.0


def parse_args(argv):
    args = argv[argv.index("--") + 1:] if "--" in argv else []
    if len(args) < 2:
        raise SystemExit("usage: blender --background --python epm_unfold.py -- MESH OUT.pdf [--fit-size MM]")
    mesh, out, fit = args[0], args[1], 150.0
    if "--fit-size" in args:
        fit = float(args[args.index("--fit-size") + 1])
    return mesh, out, fit


def import_mesh(path):
    """Imports the mesh as the only object of an empty scene and makes it active."""
    for ob in list(bpy.data.objects):
        bpy.data.objects.remove(ob, do_unlink=True)
    lower = path.lower()
    if lower.endswith(".obj"):
        bpy.ops.wm.obj_import(filepath=path)
    elif lower.endswith(".stl"):
        bpy.ops.import_mesh.stl(filepath=path)
    elif lower.endswith(".ply"):
        bpy.ops.import_mesh.ply(filepath=path)
    else:
        raise SystemExit(f"{path}: not an .obj, .stl or .ply file")
    meshes = [ob for ob in bpy.context.scene.objects if ob.type == "MESH"]
    if len(meshes) != 1:
        raise SystemExit(f"{path}: expected one mesh object after import, got {len(meshes)}")
    ob = meshes[0]
    bpy.context.view_layer.objects.active = ob
    ob.select_set(True)
    return ob


def fit_to_size(ob, size_m):
    """Scales the object about its origin so that its largest bounding-box dimension is `size_m`, and applies it."""
    bpy.ops.object.transform_apply(location=False, rotation=True, scale=True)
    co = [v.co for v in ob.data.vertices]
    extent = max(max(c[i] for c in co) - min(c[i] for c in co) for i in range(3))
    if extent <= 0:
        raise SystemExit("the mesh has no extent")
    f = size_m / extent
    ob.scale = (f, f, f)
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)


def short_error(text):
    """The add-on's own message (an UnfoldError's first argument) out of a long traceback text."""
    marker = "UnfoldError: ('"
    if marker in text:
        text = text[text.index(marker) + len(marker):]
        text = text.split("', ")[0]
    else:
        text = text.strip().splitlines()[-1] if text.strip() else "RuntimeError"
    return " ".join(text.replace("\\n", " ").split())[:120]


def main():
    mesh_path, out_path, fit_mm = parse_args(sys.argv)
    addon_utils.enable(ADDON, default_set=True)
    module = sys.modules[ADDON]

    t0 = time.perf_counter()
    ob = import_mesh(mesh_path)
    fit_to_size(ob, MODEL_SCALE * fit_mm / 1000.0)
    import_s = time.perf_counter() - t0

    scene = bpy.context.scene
    scene.unit_settings.scale_length = 1.0
    settings = scene.paper_model
    settings.use_auto_scale = False
    settings.scale = MODEL_SCALE
    settings.limit_by_page = True
    # Largest island allowed. The add-on checks this limit before it adds the tabs (TAB wide) and the island's
    # title line (1.2 TAB high), and its page layout then refuses any island that no longer fits the printable
    # area ("An island is too big to fit onto page"). So the limit is the printable area less room for both,
    # the largest limit with which every export here succeeds.
    settings.output_size_x = A4[0] - 2 * (MARGIN + TAB)
    settings.output_size_y = A4[1] - 2 * (MARGIN + TAB) - 1.2 * TAB

    seen = {}
    original_save = module.Unfolder.save

    def counting_save(self, properties):
        seen["islands"] = len(self.mesh.islands)
        try:
            return original_save(self, properties)
        finally:
            seen["pages"] = len(self.mesh.pages)

    module.Unfolder.save = counting_save
    t1, c1 = time.perf_counter(), time.process_time()
    try:
        result = bpy.ops.export_mesh.paper_model(
            filepath=out_path,
            file_format="PDF",
            page_size_preset="A4",
            output_size_x=A4[0],
            output_size_y=A4[1],
            output_margin=MARGIN,
            sticker_width=TAB,
            output_type="NONE",
            do_create_stickers=True,
            do_create_numbers=True,
            scale=MODEL_SCALE,
        )
        error = None if "FINISHED" in result else f"operator returned {sorted(result)}"
    except RuntimeError as e:  # the operator's errors come back as RuntimeError in background mode
        error = short_error(str(e))
    unfold_s, unfold_cpu_s = time.perf_counter() - t1, time.process_time() - c1
    module.Unfolder.save = original_save

    print("EPM_RESULT " + json.dumps({
        "mesh": mesh_path,
        "faces": len(ob.data.polygons),
        "islands": seen.get("islands"),
        "pages": seen.get("pages") if error is None else None,
        "unfold_s": round(unfold_s, 4),
        "unfold_cpu_s": round(unfold_cpu_s, 4),
        "import_s": round(import_s, 4),
        "error": error,
        "blender": bpy.app.version_string,
        "addon": ".".join(str(v) for v in module.bl_info["version"]),
    }), flush=True)


main()
