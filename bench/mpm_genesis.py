"""Genesis (CPU) peer of `robotsmith bench mpm`: a rigid plate pressing down at 0.1 m/s into a
0.1 m cube of dough or liquid resting on a ground plane. One scene per process.

    python bench/mpm_genesis.py --mat dough --grid-density 109 --per-edge 17 --min-seconds 10
    python bench/mpm_genesis.py table RESULTS.jsonl      # aggregate RESULT lines into a table

The scene follows services/robotsmith/src/bench.rs (domain, cube, plate size and speed, ground)
and the Genesis anchor setup in shared/anchors/genesis (material parameters, grid densities,
substep rule, a PD-driven slide-joint plate, timing), re-written here rather than copied.
Prints one line `RESULT {json}`; the figure is particles x substeps / wall seconds of the timed
loop (after a warm-up), in millions.
"""
import argparse
import json
import math
import os
import sys
import tempfile
import time


def table(paths):
    rows = []
    for path in paths:
        with open(path) as f:
            for line in f:
                line = line.strip()
                if line.startswith("RESULT "):
                    line = line[len("RESULT "):]
                if line.startswith("{"):
                    rows.append(json.loads(line))
    print("genesis %s, CPU, 1 thread: plate pressing a 0.1 m cube at 0.1 m/s"
          % (rows[0]["genesis_version"] if rows else "?"))
    print("  %-8s %9s %6s %8s %8s %14s %6s %7s" % (
        "material", "particles", "grid", "substeps", "steps", "M p-substep/s", "cores", "finite"))
    for r in rows:
        print("  %-8s %9d %6g %8d %8d %14.3f %6.2f %7s" % (
            r["mat"], r["n_particles"], r["grid_density"], r["substeps"], r["timed_steps"],
            r["m_particle_substeps_per_s"], r["self_cores"], r["finite"]))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--mat", choices=["dough", "liquid"], default="dough")
    p.add_argument("--grid-density", type=float, default=109, help="MPM cells per metre")
    p.add_argument("--per-edge", type=int, default=17,
                   help="particles along each cube edge (regular sampler): particle_size = cube / per_edge")
    p.add_argument("--cube", type=float, default=0.1)
    p.add_argument("--dt", type=float, default=2e-3)
    p.add_argument("--substeps", type=int, default=0,
                   help="0: max(10, ceil(dt / (2e-2 dx))), Genesis' suggested substep (as the anchors)")
    p.add_argument("--sampler", default="regular",
                   help="Genesis particle sampler: regular (a lattice, as robotsmith's block) or pbs (the anchors')")
    p.add_argument("--speed", type=float, default=0.1, help="plate speed, m/s downward")
    p.add_argument("--warmup", type=int, default=2, help="untimed steps (the first one compiles)")
    p.add_argument("--min-steps", type=int, default=3)
    p.add_argument("--min-seconds", type=float, default=10.0)
    p.add_argument("--max-steps", type=int, default=5000)
    a = p.parse_args()

    t0 = time.perf_counter()
    import genesis as gs
    import torch

    torch.set_num_threads(1)
    t_import = time.perf_counter() - t0

    gs.init(backend=gs.cpu, precision="32", logging_level="warning", seed=0)

    c = a.cube
    dx = 1.0 / a.grid_density
    substeps = a.substeps or max(10, math.ceil(a.dt / (2e-2 * dx) - 1e-9))
    psize = c / a.per_edge
    # Same box as robotsmith's bench (Genesis pads 3 dx inside it, the ground stays inside).
    scene = gs.Scene(
        sim_options=gs.options.SimOptions(dt=a.dt, substeps=substeps, gravity=(0, 0, -9.8)),
        mpm_options=gs.options.MPMOptions(lower_bound=(-0.12, -0.12, -0.03), upper_bound=(0.12, 0.12, 0.16),
                                          grid_density=a.grid_density, particle_size=psize),
        show_viewer=False,
    )
    scene.add_entity(gs.morphs.Plane())
    if a.mat == "dough":  # robotsmith's Material::dough(); the yield_* args are unused with von Mises
        mat = gs.materials.MPM.ElastoPlastic(E=1e5, nu=0.3, rho=600.0, use_von_mises=True,
                                             von_mises_yield_stress=2000.0, sampler=a.sampler)
    else:  # Genesis' non-viscous liquid, rho = 1000 (defaults otherwise, as the anchors)
        mat = gs.materials.MPM.Liquid(rho=1000.0, sampler=a.sampler)
    # The cube on the ground; the regular sampler puts round(c / psize) = per_edge particles per
    # edge, half a spacing in from the faces.
    body = scene.add_entity(material=mat, morph=gs.morphs.Box(lower=(-0.5 * c, -0.5 * c, 0.0),
                                                               upper=(0.5 * c, 0.5 * c, c)))

    # Plate: 0.2 x 0.2 x 0.02 m box, 1 mm above the cube, on a PD-driven slide joint.
    xml = """<mujoco model="plate"><worldbody>
  <body name="plate" pos="0 0 %.6f">
    <joint name="slide_z" type="slide" axis="0 0 1" range="-1 1"/>
    <geom type="box" size="0.1 0.1 0.01" density="1000"/>
  </body></worldbody>
  <actuator><position joint="slide_z" kp="2000"/></actuator>
</mujoco>""" % (c + 0.011)
    fd, xml_path = tempfile.mkstemp(suffix=".xml")
    with os.fdopen(fd, "w") as f:
        f.write(xml)
    plate = scene.add_entity(gs.morphs.MJCF(file=xml_path), material=gs.materials.Rigid(coup_friction=0.5))

    t0 = time.perf_counter()
    scene.build()
    t_build = time.perf_counter() - t0
    os.unlink(xml_path)
    plate.set_dofs_kp([20000.0])
    plate.set_dofs_kv([400.0])
    n = int(body.n_particles)

    k = [0]

    def step():
        k[0] += 1
        plate.control_dofs_position([-a.speed * a.dt * k[0]])
        scene.step()

    t0 = time.perf_counter()
    for _ in range(a.warmup):
        step()
    t_warm = time.perf_counter() - t0

    steps = 0
    c0 = os.times()
    t0 = time.perf_counter()
    while True:
        step()
        steps += 1
        wall = time.perf_counter() - t0
        if steps >= a.max_steps or (steps >= a.min_steps and wall >= a.min_seconds):
            break
    c1 = os.times()

    pos = torch.as_tensor(body.get_particles_pos()).reshape(-1, 3)
    rec = dict(
        mat=a.mat, sampler=a.sampler, n_particles=n, grid_density=a.grid_density, particle_size=psize,
        grid_res=[int(x) for x in scene.sim.mpm_solver.grid_res], dt=a.dt, substeps=substeps,
        timed_steps=steps, timed_s=round(wall, 4),
        m_particle_substeps_per_s=n * substeps * steps / wall / 1e6,
        self_cores=round((c1.user - c0.user + c1.system - c0.system) / wall, 3),
        t_import=round(t_import, 2), t_build=round(t_build, 2), t_warmup=round(t_warm, 2),
        finite=bool(torch.isfinite(pos).all()), zmax_end=float(pos[:, 2].max()),
        plate_dz_end=float(plate.get_dofs_position()[0]), genesis_version=gs.__version__,
        QD_NUM_THREADS=os.environ.get("QD_NUM_THREADS"),
    )
    print("RESULT " + json.dumps(rec), flush=True)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "table":
        table(sys.argv[2:])
    else:
        main()
