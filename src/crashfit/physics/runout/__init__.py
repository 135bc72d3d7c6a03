"""Post-impact run-out: a planar rigid vehicle on four tyres, from separation to rest.

Model (see ``docs/runout.md``): body-frame velocities (u, v, r) obey

    m (du/dt - v r) = sum F_x,   m (dv/dt + u r) = sum F_y,   I dr/dt = sum (a_i F_y,i - b_i F_x,i)

with the tyre forces of :mod:`crashfit.physics.tires` acting at the wheel positions (a_i, b_i)
(LF, RF, LR, RR; a forward of the CG, b to the left). The pose (x, y, heading) follows by
kinematics. Normal loads are static, optionally with quasi-static longitudinal and lateral load
transfer from the CG height. The vehicle is at rest, exactly and for good, once the CG speed and
the yaw rate are both below the rest thresholds.

:func:`simulate_runout` is the one entry point (:func:`simulate_runouts` for several vehicles
in one kernel call): it validates once and then runs a batch kernel with no checks. Modules:

- ``conditions``: :class:`RunoutConditions` and :func:`check_runout_inputs`;
- ``loads``: wheel positions, static loads, load transfer and the consistent-load solve;
- ``model``: the conditions as the arrays the kernels read;
- ``dynamics``, ``control``, ``tableaux``: the rigid-body equations, the error norm and rest
  test, and the schemes' coefficients, shared by both kernels (the tyre law is
  :mod:`crashfit.physics.tires`);
- ``numpy_kernel``: Rosenbrock-W (ROS34PW2) throughout, vectorised over trajectories;
- ``compiled_kernel``: numba, Dormand-Prince 5(4) above ``SWITCH_SPEED`` and the Rosenbrock
  scheme below, trajectories in lock step; ``kernel_cache`` keeps it compiled on disk;
- ``simulate``: the entry point; ``reference``: ``scipy.integrate.solve_ivp`` on one trajectory;
  ``inverse``: the separation velocity from a measured rest pose.
"""

from crashfit.physics.runout.conditions import (
    WHEEL_NAMES,
    WHEEL_STATES,
    RunoutConditions,
    check_runout_inputs,
)
from crashfit.physics.runout.control import CORNERING_TOLERANCE_SCALE, MIN_DECELERATION
from crashfit.physics.runout.dynamics import SERIES_TURN_LIMIT
from crashfit.physics.runout.inverse import (
    DEFAULT_REST_SD,
    REACH_THRESHOLD,
    separation_velocity_from_rest,
)
from crashfit.physics.runout.loads import (
    GRAVITY,
    static_wheel_loads,
    wheel_loads,
    wheel_positions,
)
from crashfit.physics.runout.numpy_kernel import body_forces
from crashfit.physics.runout.reference import simulate_runout_reference
from crashfit.physics.runout.results import InverseRunoutResult, RunoutPath, RunoutResult
from crashfit.physics.runout.simulate import (
    DEFAULT_MAX_STEP,
    DEFAULT_MAX_STEPS,
    DEFAULT_TOLERANCE,
    DEFAULT_TOLERANCE_NUMPY,
    EXPLICIT_TOLERANCE_FACTOR,
    HAVE_NUMBA,
    LANES,
    SWITCH_SPEED,
    default_tolerance,
    simulate_runout,
    simulate_runouts,
)

__all__ = [
    "GRAVITY",
    "WHEEL_NAMES",
    "WHEEL_STATES",
    "RunoutConditions",
    "RunoutPath",
    "RunoutResult",
    "InverseRunoutResult",
    "check_runout_inputs",
    "simulate_runout",
    "simulate_runouts",
    "simulate_runout_reference",
    "separation_velocity_from_rest",
    "wheel_positions",
    "default_tolerance",
    "DEFAULT_TOLERANCE",
    "DEFAULT_TOLERANCE_NUMPY",
    "static_wheel_loads",
    "wheel_loads",
    "body_forces",
    "MIN_DECELERATION",
    "DEFAULT_REST_SD",
    "REACH_THRESHOLD",
    "DEFAULT_MAX_STEP",
    "DEFAULT_MAX_STEPS",
    "EXPLICIT_TOLERANCE_FACTOR",
    "CORNERING_TOLERANCE_SCALE",
    "HAVE_NUMBA",
    "LANES",
    "SERIES_TURN_LIMIT",
    "SWITCH_SPEED",
]
