"""Vehicles, tyre conditions and separation states shared by the run-out tests."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from crashfit.physics.runout import RunoutConditions
from crashfit.physics.vehicle import Vehicle

SEDAN = Vehicle(mass=1500.0, yaw_inertia=2500.0, length=4.7, width=1.8, cg_to_front=2.0,
                wheelbase=2.7, cg_to_front_axle=1.2, track=1.55, cg_height=0.55)
# CG midway between the axles, for the pure-spin answer
MIDWAY = dataclasses.replace(SEDAN, cg_to_front_axle=1.35)

LOCKED = RunoutConditions(friction=0.7)
ONE_LOCKED = RunoutConditions(friction=0.7, wheel_states=("rolling", "locked", "rolling",
                                                          "rolling"))
MIXED = RunoutConditions(friction=0.75, wheel_states=("braked", "braked", "rolling", "locked"),
                         brake_fraction=(0.3, 0.3, 0.0, 0.0), steer=(0.15, 0.15, 0.0, 0.0),
                         friction_factor=(1.0, 1.0, 0.6, 1.0), load_transfer=True)

def batch(n, seed=0, speed_max=30.0, yaw_max=6.0):
    rng = np.random.default_rng(seed)
    speed = rng.uniform(0.5, speed_max, n)
    direction = rng.uniform(-np.pi, np.pi, n)
    pose = np.column_stack([rng.uniform(-5, 5, n), rng.uniform(-5, 5, n),
                            direction + rng.normal(0, 0.6, n)])
    vel = np.column_stack([speed * np.cos(direction), speed * np.sin(direction)])
    return pose, vel, rng.uniform(-yaw_max, yaw_max, n)


def pose_errors(a, b):
    return np.hypot(a[..., 0] - b[..., 0], a[..., 1] - b[..., 1]), np.abs(a[..., 2] - b[..., 2])


_INTERPRETED_KERNEL = """
import json
import sys

import numpy as np

import runout_cases
from crashfit.physics.runout import compiled_kernel, lane_rest, simulate
from crashfit.physics.runout.model import prepare

request = json.load(sys.stdin)
for name, value in request["patch"].items():
    for module in (compiled_kernel, lane_rest):
        if hasattr(module, name):
            setattr(module, name, value)
if request["linear_first_guess"]:
    lane_rest.first_rest_fraction = lambda clock0, rate0, clock_rest, span, linear: linear
conditions = getattr(runout_cases, request["conditions"])
y0 = [np.array(row) for row in request["y0"]]
args, _ = simulate.compiled_arguments([(prepare(runout_cases.SEDAN, conditions), y0,
                                        conditions)], request["tolerance"], 4000, 2.0,
                                      serial=True)
states, times, rest = compiled_kernel.batch_kernel_serial(*args)
json.dump({"states": states.T.tolist(), "times": times.tolist(), "rest": rest.tolist()},
          sys.stdout)
"""


def interpreted_compiled_kernel(conditions, y0, tolerance, patch=None,
                                linear_first_guess=False):
    """The compiled kernel's code run by the interpreter (numba's ``NUMBA_DISABLE_JIT``, in a
    child process) on SEDAN under the conditions named ``conditions`` (a name in this
    module), from the kernel's initial state y0 (8 arrays (n,)): (final states (8, n), times,
    at rest). ``patch`` sets module constants of ``compiled_kernel`` and ``lane_rest`` (where
    the rest crossing is located) first, which compiled code takes as constants at compile
    time; ``linear_first_guess`` makes the rest location
    start from the rest measure's linear interpolation instead of the Newton step."""
    request = {"conditions": conditions, "y0": [np.asarray(row).tolist() for row in y0],
               "tolerance": tolerance, "patch": patch or {},
               "linear_first_guess": linear_first_guess}
    here = str(Path(__file__).parent)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1",
               PYTHONPATH=os.pathsep.join(filter(None, [here, os.environ.get("PYTHONPATH")])))
    done = subprocess.run([sys.executable, "-c", _INTERPRETED_KERNEL], input=json.dumps(request),
                          capture_output=True, text=True, env=env, check=False, timeout=600)
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    return np.array(out["states"]), np.array(out["times"]), np.array(out["rest"])
