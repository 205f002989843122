"""Genesis (CPU) peer of `robotsmith bench fluid`: the dam break, a cube of water 8.8 cm on a
side (22^3 = 10,648 particles at 4 mm) released in the corner of a 20 cm box. One scene per
process.

    python bench/sph_genesis.py --particle-size 0.004 --min-seconds 10

The scene follows services/robotsmith/src/bench_fluid.rs (the box, the block and its
lattice); the water is the paper's reference settings (shared/design/TASKS.md): WCSPH,
`SPH.Liquid(mu=0.01, sampler='regular')`, 2 ms steps of 10 substeps. Genesis's SPH domain is
the box itself (its bounds are the walls). Prints one line `RESULT {json}` with the particle
substeps and the simulated seconds per wall second of the timed loop (after a warm-up).
"""
import argparse
import json
import os
import time


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--particle-size", type=float, default=0.004)
    p.add_argument("--cube", type=float, default=0.088)
    p.add_argument("--box", type=float, default=0.2)
    p.add_argument("--dt", type=float, default=2e-3)
    p.add_argument("--substeps", type=int, default=10)
    p.add_argument("--solver", default="WCSPH", choices=["WCSPH", "DFSPH"])
    p.add_argument("--warmup", type=int, default=2, help="untimed steps (the first one compiles)")
    p.add_argument("--min-steps", type=int, default=3)
    p.add_argument("--min-seconds", type=float, default=10.0)
    p.add_argument("--max-steps", type=int, default=5000)
    a = p.parse_args()

    import genesis as gs
    import torch

    gs.init(backend=gs.cpu, precision="32", logging_level="warning", seed=0)
    d, box = a.particle_size, a.box
    scene = gs.Scene(
        sim_options=gs.options.SimOptions(dt=a.dt, substeps=a.substeps, gravity=(0, 0, -9.81)),
        sph_options=gs.options.SPHOptions(
            particle_size=d, lower_bound=(0.0, 0.0, 0.0), upper_bound=(box, box, 1.5 * box),
            pressure_solver=a.solver),
        show_viewer=False,
    )
    water = scene.add_entity(
        material=gs.materials.SPH.Liquid(mu=0.01, sampler="regular"),
        morph=gs.morphs.Box(lower=(0.0, 0.0, 0.0), upper=(a.cube, a.cube, a.cube)),
    )
    scene.build()
    n = int(water.n_particles)
    for _ in range(a.warmup):
        scene.step()
    steps, start, cpu = 0, time.perf_counter(), os.times()
    while steps < a.max_steps and (steps < a.min_steps or time.perf_counter() - start < a.min_seconds):
        scene.step()
        steps += 1
    wall = time.perf_counter() - start
    used = os.times()
    cpu_s = (used.user - cpu.user) + (used.system - cpu.system)
    pos = torch.as_tensor(water.get_particles_pos()).reshape(-1, 3)
    rec = dict(
        solver=a.solver, particle_size=d, n_particles=n, dt=a.dt, substeps=a.substeps,
        timed_steps=steps, wall_s=wall,
        m_particle_substeps_per_s=steps * a.substeps * n / wall / 1e6,
        sim_s_per_wall_s=steps * a.dt / wall,
        finite=bool(torch.isfinite(pos).all()),
        self_cores=cpu_s / max(wall, 1e-9),
        genesis_version=gs.__version__,
    )
    print("RESULT " + json.dumps(rec), flush=True)


if __name__ == "__main__":
    main()
