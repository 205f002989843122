#!/usr/bin/env python3
"""Python peer of `robotsmith bench geometry`: the paper's Python geometry stack.

Usage: geometry_python.py PLAN_DIR [--pad]

Reads PLAN_DIR/plan.json (written by `robotsmith bench geometry --export PLAN_DIR`),
replays its CSG steps on one boolean occupancy grid with trimesh + libigl +
scikit-image + Open3D, single-threaded, and prints per-stage timings. The last
stdout line is one JSON object:
  {"peer": "python (trimesh+libigl+skimage+open3d)",
   "stages": {"load_s", "voxelise_s", "extract_s", "simplify_s", "total_s"},
   "faces": N, "volume": V}

What this follows, and from where
---------------------------------
The reference release's implementation is `utils/api_tool_design.py` in
github.com/UMass-Embodied-AGI/RobotSmith (read at commit fc8f074, "release").
Its grid API does the following, and this peer does the same (own code, not a copy):

* empty_grid(): np.zeros((256, 256, 256), bool), indexed [i, j, k] = [x, y, z].
* add_mesh / sub_mesh: for EVERY step, build the float64 positions of ALL res^3
  samples (np.meshgrid(..., indexing="ij") then column_stack; rebuilt inside each
  call), run `igl.signed_distance(points, V, F)` with libigl's default sign type on
  all of them (no restriction to the mesh's bounding box), occupied where the
  distance is < 0; add ORs that into the grid, sub sets those samples False.
* grid_to_mesh(): volume = grid.astype(float32); `skimage.measure.marching_cubes(
  volume, level=0.5)` on the grid as it is (the reference does NOT pad it);
  vertices scaled and offset to world; faces reversed (`faces[:, ::-1]`) so
  normals point outwards; a trimesh.Trimesh is built; then an Open3D TriangleMesh
  gets the vertices/triangles, `compute_vertex_normals()`, and
  `simplify_quadric_decimation(target_number_of_triangles=3000)`; the result goes
  back into a trimesh.Trimesh. Volume in the reference is `mesh.volume`.

Deliberate differences, so that both peers build the same thing:
* Sample positions come from the plan (origin + (i, j, k) * spacing) instead of
  the reference's fixed [-0.2, 0.2]^3 cell-centre lattice, and marching-cubes
  vertices map back with the same formula (the reference maps with
  `verts * box/res + min_bound`, half a cell off its own sample positions).
* target_number_of_triangles is the plan's `target_faces` (3000 in the paper).
* libigl >= 2.6 returns (S, I, C, N) where the reference's 2.5-era binding
  returned (S, I, C); only S is used.
* `--pad` (off by default, as in the reference) pads the grid by one empty
  sample before marching cubes; without it a design touching the lattice
  boundary gives an open mesh, which is reported on stderr.

Threads: everything is meant to run on one core. The threading knobs are set
below before numpy/libigl/Open3D are imported (setdefault, so the caller's
values win); bench/geometry.sh also sets them and pins the process with taskset.
libigl's C++ code parallelises with its own igl::parallel_for on std::thread
(not OpenMP); the pool size is igl::default_num_threads(), which reads the
IGL_NUM_THREADS environment variable once, on first use, else falls back to
std::thread::hardware_concurrency() (include/igl/default_num_threads.cpp; the
string IGL_NUM_THREADS is present in the wheel's pyigl_core*.so).
"""

import os

for _knob in (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "NUMBA_NUM_THREADS",
    "IGL_NUM_THREADS",
):
    os.environ.setdefault(_knob, "1")

import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import igl  # noqa: E402
import numpy as np  # noqa: E402
import open3d as o3d  # noqa: E402
import trimesh  # noqa: E402
from skimage import measure  # noqa: E402

PEER = "python (trimesh+libigl+skimage+open3d)"


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def read_plan(plan_dir):
    with open(os.path.join(plan_dir, "plan.json")) as f:
        plan = json.load(f)
    res = plan["resolution"]
    res = tuple(int(r) for r in (res if isinstance(res, (list, tuple)) else (res,) * 3))
    origin = np.asarray(plan["origin"], dtype=np.float64).reshape(3)
    spacing = np.broadcast_to(np.asarray(plan["spacing"], dtype=np.float64), (3,)).copy()
    target = int(plan.get("target_faces", 3000))
    steps = []
    for s in plan["steps"]:
        if s["op"] not in ("add", "sub"):
            raise SystemExit(f"unknown op {s['op']!r} in plan.json (want add or sub)")
        steps.append((s["op"], os.path.join(plan_dir, s["mesh"])))
    return plan, res, origin, spacing, target, steps


def load_mesh(path):
    # process=False: keep the OBJ's vertices and faces exactly as written.
    m = trimesh.load(path, file_type="obj", process=False, force="mesh")
    V = np.ascontiguousarray(m.vertices, dtype=np.float64)
    F = np.ascontiguousarray(m.faces, dtype=np.int64)
    return V, F


def sample_points(res, origin, spacing):
    """float64 (N, 3) positions of every lattice sample, i-major like the grid."""
    axes = [origin[a] + np.arange(res[a], dtype=np.float64) * spacing[a] for a in range(3)]
    xx, yy, zz = np.meshgrid(*axes, indexing="ij")
    return np.column_stack([xx.ravel(), yy.ravel(), zz.ravel()])


def inside(res, origin, spacing, V, F):
    # As in the reference: the full lattice is queried for every step.
    points = sample_points(res, origin, spacing)
    sdf = igl.signed_distance(points, V, F)[0]
    return (sdf < 0).reshape(res)


def extract(grid, origin, spacing, pad):
    volume = grid.astype(np.float32)
    shift = 0.0
    if pad:
        volume = np.pad(volume, 1)
        shift = 1.0
    elif grid[0].any() or grid[-1].any() or grid[:, 0].any() or grid[:, -1].any() \
            or grid[:, :, 0].any() or grid[:, :, -1].any():
        log("warning: occupied samples on the lattice boundary; the unpadded mesh is open (try --pad)")
    if not grid.any():
        return trimesh.Trimesh(vertices=np.zeros((0, 3)), faces=np.zeros((0, 3), dtype=np.int64))
    verts, faces, normals, _ = measure.marching_cubes(volume, level=0.5)
    verts_world = (verts.astype(np.float64) - shift) * spacing + origin
    return trimesh.Trimesh(vertices=verts_world, faces=faces[:, ::-1], vertex_normals=normals)


def simplify(mesh, target):
    if len(mesh.faces) == 0:
        return mesh
    om = o3d.geometry.TriangleMesh()
    om.vertices = o3d.utility.Vector3dVector(np.asarray(mesh.vertices, dtype=np.float64))
    om.triangles = o3d.utility.Vector3iVector(np.asarray(mesh.faces, dtype=np.int32))
    om.compute_vertex_normals()
    om = om.simplify_quadric_decimation(target_number_of_triangles=target)
    return trimesh.Trimesh(vertices=np.asarray(om.vertices), faces=np.asarray(om.triangles))


def main(argv):
    args = [a for a in argv[1:] if not a.startswith("--")]
    flags = {a for a in argv[1:] if a.startswith("--")}
    if len(args) != 1 or flags - {"--pad"}:
        raise SystemExit("usage: geometry_python.py PLAN_DIR [--pad]")
    pad = "--pad" in flags

    plan, res, origin, spacing, target, steps = read_plan(args[0])
    log(f"plan {plan.get('design', '?')}: {res[0]}x{res[1]}x{res[2]} samples, "
        f"spacing {spacing[0]:.6g} m, {len(steps)} steps, target {target} faces")

    t0 = time.perf_counter()
    meshes = [(op, *load_mesh(path)) for op, path in steps]
    t1 = time.perf_counter()

    grid = np.zeros(res, dtype=bool)
    for n, (op, V, F) in enumerate(meshes):
        ts = time.perf_counter()
        occ = inside(res, origin, spacing, V, F)
        if op == "add":
            grid |= occ
        else:
            grid[occ] = False
        log(f"  step {n} {op}: {len(F)} triangles, {int(occ.sum())} samples inside, "
            f"{time.perf_counter() - ts:.3f} s")
    t2 = time.perf_counter()

    mesh = extract(grid, origin, spacing, pad)
    t3 = time.perf_counter()
    raw_faces = len(mesh.faces)

    mesh = simplify(mesh, target)
    t4 = time.perf_counter()

    faces = int(len(mesh.faces))
    volume = float(mesh.volume) if faces else 0.0
    log(f"  marching cubes: {raw_faces} faces; simplified: {faces} faces, "
        f"watertight={bool(mesh.is_watertight)}, volume {volume:.6e} m^3 "
        f"(occupied samples x cell volume: {int(grid.sum()) * float(np.prod(spacing)):.6e})")

    stages = {
        "load_s": t1 - t0,
        "voxelise_s": t2 - t1,
        "extract_s": t3 - t2,
        "simplify_s": t4 - t3,
        "total_s": t4 - t0,
    }
    for k, v in stages.items():
        print(f"{k:>12} {v:10.3f}")
    print(json.dumps({"peer": PEER, "stages": stages, "faces": faces, "volume": volume}))


if __name__ == "__main__":
    main(sys.argv)
