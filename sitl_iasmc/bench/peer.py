"""The peer rows of `bench fleet`: crazyflow (JAX) on the same core, at the same physics rate.

crazyflow is an optional extra (`pip install -e '.[peer]'`: it brings JAX and MuJoCo, about 1.3 GB), never
a dependency of running or testing; `--peer-python` points at an interpreter that has it (another venv).
Its method, so that the row can be repeated by hand: `Sim(n_worlds=N, n_drones=1, control=attitude,
freq=1000, attitude_freq=500, device="cpu")`, one attitude command (level, hover thrust), `step(STEPS)` once to compile, then
the best of three `step(STEPS)` with `jax.block_until_ready`, on one core (the process pinned to it, XLA
told to use one thread). Its loop is the dynamics and its attitude controller only: no sensors, noise,
estimator, disturbance or metrics, float32; ours has all of them, in float64.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from typing import Any

NAME = "crazyflow"
STEPS = 500  # physics steps timed per repeat (0.5 s of flight at 1 kHz)
PHYSICS_HZ = 1000
ONE_THREAD = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"

CODE = """
import json, os, sys, time
n, steps, hz, integrator, cpu = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], int(sys.argv[5])
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {cpu})
import jax, jax.numpy as jnp
import crazyflow
from crazyflow.control import Control
from crazyflow.sim import Sim
from crazyflow.sim.integration import Integrator
from importlib.metadata import version
sim = Sim(n_worlds=n, n_drones=1, control=Control.attitude, integrator=Integrator(integrator), freq=hz,
          attitude_freq=hz // 2, device="cpu")
sim.reset()
hover = float(jnp.ravel(sim.data.params.mass)[0]) * 9.81
cmd = jnp.zeros((n, 1, 4)).at[..., 3].set(hover)  # roll, pitch, yaw [rad], collective thrust [N]: hover
sim.attitude_control(cmd)
sim.step(steps)
jax.block_until_ready(sim.data)  # compiled
walls = []
for _ in range(3):
    t = time.perf_counter()
    sim.step(steps)
    jax.block_until_ready(sim.data)
    walls.append(time.perf_counter() - t)
print(json.dumps({"walls": walls, "version": version("crazyflow"), "jax": jax.__version__}))
"""


def python(given: str | None = None) -> str | None:
    """The interpreter to run the peer with: `given`, else this one if it has crazyflow, else None."""
    if given:
        return given
    import importlib.util

    return sys.executable if importlib.util.find_spec(NAME) is not None else None


def row(interpreter: str, n: int, integrator: str = "euler", cpu: int = 0) -> dict[str, Any]:
    """crazyflow's vehicle-seconds per wall-second for `n` vehicles (best of three)."""
    env = {**os.environ, "XLA_FLAGS": ONE_THREAD, "JAX_PLATFORMS": "cpu"}
    argv = [interpreter, "-c", CODE, str(n), str(STEPS), str(PHYSICS_HZ), integrator, str(cpu)]
    try:
        p = subprocess.run(argv, capture_output=True, text=True, env=env)
    except OSError as exc:  # (no such interpreter, or not executable)
        raise RuntimeError(f"{NAME} at {n} vehicles ({interpreter}): {exc.strerror}") from None
    if p.returncode != 0:
        said = (p.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"{NAME} at {n} vehicles ({interpreter}): {said}")
    r = json.loads(p.stdout.strip().splitlines()[-1])
    wall = min(r["walls"])
    return {
        "peer": NAME,
        "version": r["version"],
        "integrator": integrator,
        "vehicles": n,
        "wall_s": wall,
        "vehicle_s_per_wall_s": n * STEPS / PHYSICS_HZ / wall,
    }
