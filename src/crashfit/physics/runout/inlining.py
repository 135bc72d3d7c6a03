"""The compiled kernel's numba options, and the shared plain-arithmetic functions it inlines.

The tyre law, the rigid-body equations, the error norm, the rest test and the load solve are
written once, as plain arithmetic that numpy runs on arrays (:mod:`.numpy_kernel`). Here they
are registered with numba to be inlined on scalars wherever the compiled kernel calls them, and
the three array helpers of :mod:`.control` get their scalar forms. Every compiled module of the
kernel imports this one first.
"""

from __future__ import annotations

from numba.extending import overload, register_jitable

from crashfit.physics import tires
from crashfit.physics.runout import control, dynamics, loads

# error_model="numpy": IEEE division without a zero check, which would stop the lane loops from
# vectorising; FMA contraction is the only fast-math assumption
OPTIONS = dict(error_model="numpy", fastmath={"contract"})
INLINE = dict(OPTIONS, inline="always")

# the shared plain-arithmetic functions, inlined wherever the kernel calls them
for _function in (tires.locked_force, tires.rolling_force, tires.rolling_wheel_force,
                  tires.to_wheel_frame, tires.to_body_frame, control.error_norm,
                  control.rest_measure, control.rest_measure_rate, control.rest_clock,
                  control.rest_clock_rate, control.first_rest_fraction,
                  control.next_rest_fraction, control.rest_step_limit,
                  dynamics.body_velocity, dynamics.contact_slip,
                  dynamics.accelerations, dynamics.contact_jacobian, dynamics.global_jacobian,
                  dynamics.implicit_inverse, dynamics.turn_by_series,
                  loads.consistent_acceleration):
    register_jitable(inline="always")(_function)


@overload(control.larger, inline="always")
def _larger(a, b):
    """``control.larger`` on scalars in compiled code: the builtin max."""
    return lambda a, b: max(a, b)


@overload(control.smaller, inline="always")
def _smaller(a, b):
    """``control.smaller`` on scalars in compiled code: the builtin min."""
    return lambda a, b: min(a, b)


@overload(control.choose, inline="always")
def _choose(condition, a, b):
    """``control.choose`` on scalars in compiled code: the conditional expression."""
    return lambda condition, a, b: a if condition else b

