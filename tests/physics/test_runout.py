"""Run-out to rest: closed-form answers, identities, reference comparison, convergence."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import runout_cases
from hypothesis import HealthCheck, example, given, reject, settings
from hypothesis import strategies as st
from runout_cases import (
    LOCKED,
    MIDWAY,
    MIXED,
    ONE_LOCKED,
    SEDAN,
    batch,
    interpreted_compiled_kernel,
    pose_errors,
)

from crashfit.physics import runout, tires
from crashfit.physics.runout import (
    GRAVITY,
    RunoutConditions,
    body_forces,
    check_runout_inputs,
    numpy_kernel,
    separation_velocity_from_rest,
    simulate_runout,
    simulate_runout_reference,
    static_wheel_loads,
    wheel_loads,
    wheel_positions,
)
from crashfit.physics.runout.control import (
    REST_TIME_RESOLUTION,
    error_norm,
    rest_clock,
    rest_measure,
)
from crashfit.physics.runout.dynamics import turn_by_series
from crashfit.physics.runout.model import prepare
from crashfit.physics.vehicle import Vehicle

FAST = settings(max_examples=8, deadline=None,
                suppress_health_check=[HealthCheck.too_slow])


# ------------------------------------------------------------------------- wheel forces


@settings(max_examples=30, deadline=None)
@given(u=st.floats(-30, 30), v=st.floats(-30, 30), r=st.floats(-6, 6),
       states=st.lists(st.sampled_from(runout.WHEEL_STATES), min_size=4, max_size=4),
       steer=st.floats(-0.4, 0.4))
def test_body_resultant_is_the_sum_of_wheel_forces(u, v, r, states, steer):
    """Independent per-wheel assembly with tires.py: force, yaw moment and power."""
    conditions = RunoutConditions(friction=0.8, wheel_states=tuple(states),
                                  brake_fraction=[0.4 if s == "braked" else 0.0 for s in states],
                                  steer=(steer, steer, 0.0, 0.0),
                                  friction_factor=(1.0, 0.5, 1.0, 1.0))
    a, b = wheel_positions(SEDAN)
    loads = static_wheel_loads(SEDAN)
    stiffness = tires.CORNERING_COEFFICIENT_PER_RAD * loads
    steers = (steer, steer, 0.0, 0.0)
    mus = 0.8 * np.array([1.0, 0.5, 1.0, 1.0])
    eps = conditions.slip_speed_width
    fx_sum = fy_sum = mz_sum = power = 0.0
    for i in range(4):
        wx, wy = u - r * b[i], v + r * a[i]
        if states[i] == "locked":
            fx, fy, _, _, _, _, _ = tires.locked_force(wx, wy, mus[i] * loads[i], eps**2)
        else:
            brake = 0.4 if states[i] == "braked" else 0.0
            mu_l, mu_s = tires.friction_circle_split(mus[i], brake, 0.015)
            c, s = math.cos(steers[i]), math.sin(steers[i])
            fl, fs, _, _, _, _, _ = tires.rolling_force(
                c * wx + s * wy, c * wy - s * wx, mu_l * loads[i], mu_s * loads[i],
                (mu_s * loads[i] / stiffness[i]) ** 2, (mu_l * loads[i] / stiffness[i]) ** 2,
                eps**2)
            fx, fy = c * fl - s * fs, s * fl + c * fs
        fx_sum += fx
        fy_sum += fy
        mz_sum += a[i] * fy - b[i] * fx
        power -= fx * wx + fy * wy
    got = body_forces(SEDAN, conditions, [[u, v]], [r])
    scale = SEDAN.mass * GRAVITY
    assert np.allclose([g[0] for g in got], [fx_sum, fy_sum, mz_sum, power],
                       rtol=1e-9, atol=1e-9 * scale)


@settings(max_examples=40, deadline=None)
@given(ax=st.floats(-8, 8), ay=st.floats(-8, 8), height=st.floats(0.3, 0.8))
def test_load_transfer_balances_pitch_and_roll(ax, ay, height):
    loads = wheel_loads(SEDAN, ax, ay, cg_height=height)
    a, b = wheel_positions(SEDAN)
    weight = SEDAN.mass * GRAVITY
    if np.all(loads > 0):  # no wheel lift: exact moment balance about the CG
        assert loads.sum() == pytest.approx(weight)
        assert np.dot(loads, a) == pytest.approx(-height * SEDAN.mass * ax, abs=1e-6 * weight)
        assert np.dot(loads, b) == pytest.approx(-height * SEDAN.mass * ay, abs=1e-6 * weight)
    static = static_wheel_loads(SEDAN)
    assert static.sum() == pytest.approx(weight) and abs(np.dot(static, a)) < 1e-9 * weight
    if ax < -0.1 and np.all(loads > 0):  # braking loads the front axle
        assert loads[0] + loads[1] > static[0] + static[1]
    if ay > 0.1 and np.all(loads > 0):  # turning left loads the right wheels
        assert loads[1] + loads[3] > static[1] + static[3]


@settings(max_examples=40, deadline=None)
@given(u=st.floats(-30, 30), v=st.floats(-30, 30), r=st.floats(-6, 6),
       height=st.floats(0.3, 0.8), mu=st.floats(0.2, 1.1))
def test_transferred_loads_are_consistent_with_the_acceleration_they_produce(u, v, r, height,
                                                                            mu):
    """Pitch and roll balance about the CG at the acceleration the loads themselves produce."""
    conditions = dataclasses.replace(MIXED, friction=mu, cg_height=height)
    try:
        runout.check_runout_inputs(SEDAN, [0.0, 0.0, 0.0], [u, v], r, conditions)
    except ValueError:  # a wheel could lift: refused (the next test)
        reject()
    model = prepare(SEDAN, conditions)
    gx, gy, _, _ = numpy_kernel.unit_wheel_forces(np.array([u]), np.array([v]), np.array([r]),
                                                  *numpy_kernel.wheel_groups(model), False)
    load = numpy_kernel.consistent_loads(gx, gy, model)[:, 0]
    ax = np.dot(load, gx[:, 0]) / SEDAN.mass
    ay = np.dot(load, gy[:, 0]) / SEDAN.mass
    a, b = wheel_positions(SEDAN)
    weight = SEDAN.mass * GRAVITY
    assert np.all(load > 0)
    assert load.sum() == pytest.approx(weight)
    assert np.dot(load, a) == pytest.approx(-height * SEDAN.mass * ax, abs=1e-9 * weight)
    assert np.dot(load, b) == pytest.approx(-height * SEDAN.mass * ay, abs=1e-9 * weight)


def test_load_transfer_that_could_lift_a_wheel_is_refused():
    # the sedan's rear wheels stay loaded up to mu = 1.18 at h = 0.55 m (static stability factor
    # T / 2h = 1.41); a 1.4 m CG could tip it
    args = (SEDAN, [0.0, 0.0, 0.0], [10.0, 0.0], 0.0)
    runout.check_runout_inputs(*args, dataclasses.replace(MIXED, friction=1.15))
    with pytest.raises(ValueError, match=r"^vehicle\.cg_height: .*can lift the LR wheel"):
        runout.check_runout_inputs(*args, dataclasses.replace(MIXED, friction=1.2))
    with pytest.raises(ValueError, match=r"^conditions\.cg_height: .*1\.4 m"):
        runout.check_runout_inputs(*args, dataclasses.replace(MIXED, cg_height=1.4))
    runout.check_runout_inputs(*args, dataclasses.replace(MIXED, cg_height=1.4,
                                                          load_transfer=False))


def test_cornering_stiffness_scales_with_the_wheel_load():
    """Per newton of load, every rolling wheel has cornering coefficient C / N_static."""
    conditions = RunoutConditions(friction=0.8, wheel_states="rolling",
                                  cornering_stiffness=(40e3, 36e3, 30e3, 28e3))
    wheels, sample = numpy_kernel.wheel_groups(prepare(SEDAN, conditions))
    slip = 1e-3  # rad, at 20 m/s forward and no yaw
    u, v = np.array([20.0]), np.array([20.0 * math.tan(slip)])
    _, gy, _, _ = numpy_kernel.unit_wheel_forces(u, v, np.array([0.0]), wheels, sample, False)
    expected = -np.array([40e3, 36e3, 30e3, 28e3]) / static_wheel_loads(SEDAN) * math.tan(slip)
    assert np.allclose(gy[:, 0], expected, rtol=2e-3)


def test_velocity_jacobian_matches_finite_differences():
    """The analytic Jacobian of the velocity block (load transfer is left out of it)."""
    conditions = dataclasses.replace(MIXED, load_transfer=False)
    wheels, sample = numpy_kernel.wheel_groups(prepare(SEDAN, conditions))
    rng = np.random.default_rng(3)
    for _ in range(20):
        state = [np.array([x]) for x in np.concatenate(
            [rng.uniform(-10, 10, 2), rng.uniform(-3, 3, 1), rng.uniform(-3, 3, 1),
             np.zeros(4)])]
        _, jac = numpy_kernel.derivatives(state, wheels, sample, jac=True)
        numeric = np.zeros((3, 3))
        for k in range(3):
            plus = [s.copy() for s in state]
            minus = [s.copy() for s in state]
            plus[k] += 1e-6
            minus[k] -= 1e-6
            fp, _ = numpy_kernel.derivatives(plus, wheels, sample)
            fm, _ = numpy_kernel.derivatives(minus, wheels, sample)
            numeric[:, k] = [(fp[i][0] - fm[i][0]) / 2e-6 for i in range(3)]
        analytic = np.array([j[0] for j in jac]).reshape(3, 3)
        assert np.allclose(analytic, numeric, rtol=1e-5, atol=1e-6 * np.abs(numeric).max())


# ------------------------------------------------------------------------- known answers


def sliding_rest(speed, decel, conditions):
    """Rest time and distance of a straight slide under the regularised law
    dv/dt = -a v / sqrt(v^2 + eps^2) (every wheel's force along the slip, loads summing to
    m g), from ``speed`` down to the rest speed v_r:
    t = [sqrt(v^2 + eps^2) - eps ln((eps + sqrt(v^2 + eps^2)) / v)]_{v_r}^{v_0} / a and
    d = [v sqrt(v^2 + eps^2) + eps^2 ln(v + sqrt(v^2 + eps^2))]_{v_r}^{v_0} / (2 a).
    As eps -> 0 they are Coulomb's v_0 / a and v_0^2 / (2 a)."""
    eps, rest = conditions.slip_speed_width, conditions.rest_speed

    def time(v):
        root = math.hypot(v, eps)
        return root - eps * math.log((eps + root) / v)

    def distance(v):
        root = math.hypot(v, eps)
        return 0.5 * (v * root + eps * eps * math.log(v + root))

    return (time(speed) - time(rest)) / decel, (distance(speed) - distance(rest)) / decel


def rest_time_bound(tolerance, decel, conditions):
    """How late or early a kernel may put the rest time of a straight slide (s).

    The crossing itself is located to ``REST_TIME_RESOLUTION``; what is left is the velocity
    error the integrator carries to it. The error norm admits a velocity error of tolerance /
    0.25 s in a step (its floor on the time still to run), and at the crossing the slide
    decelerates at a v_r / sqrt(v_r^2 + eps^2) (a / sqrt(5) at the defaults), so one step's
    admitted error moves the crossing by tolerance sqrt(5) / (0.25 s a). At the compiled
    kernel's default that is 0.18-0.61 ms for mu from 1 to 0.3 (measured: at most 0.04 ms);
    a rest time interpolated linearly in the step that reached rest was up to 8 ms late."""
    eps, rest = conditions.slip_speed_width, conditions.rest_speed
    slowing = decel * rest / math.hypot(rest, eps)
    return (tolerance / 0.25) / slowing + REST_TIME_RESOLUTION


@FAST
@given(speed=st.floats(3.0, 30.0), direction=st.floats(-math.pi, math.pi),
       heading=st.floats(-math.pi, math.pi), mu=st.floats(0.3, 1.0))
def test_all_locked_straight_skid_distance_and_time(speed, direction, heading, mu):
    conditions = RunoutConditions(friction=mu)
    vel = speed * np.array([math.cos(direction), math.sin(direction)])
    res = simulate_runout(SEDAN, np.array([1.0, -2.0, heading]), vel, 0.0, conditions)
    distance = speed**2 / (2 * mu * GRAVITY)
    assert res.reached_rest
    assert res.distance == pytest.approx(distance, rel=5e-3)
    # Coulomb friction never stops a car sooner than v/(mu g); the regularised law stops it
    # later by at most 0.0065 / (mu g) s (sliding_rest), located to rest_time_bound
    stop_time, _ = sliding_rest(speed, mu * GRAVITY, conditions)
    bound = rest_time_bound(runout.default_tolerance(), mu * GRAVITY, conditions)
    assert speed / (mu * GRAVITY) <= stop_time <= (speed + 0.0066) / (mu * GRAVITY)
    assert abs(res.time_to_rest - stop_time) <= bound
    travelled = res.rest_pose[:2] - np.array([1.0, -2.0])
    assert np.linalg.norm(travelled) == pytest.approx(distance, rel=5e-3)
    # along the initial velocity, without turning
    assert abs(travelled[0] * vel[1] - travelled[1] * vel[0]) / speed < 1e-3
    assert abs(res.rotation) < 1e-6


BACKENDS = [pytest.param("numba", marks=pytest.mark.skipif(not runout.HAVE_NUMBA,
                                                             reason="numba not installed")),
            "numpy"]


@pytest.mark.parametrize("backend", BACKENDS)
@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(speed=st.floats(0.05, 30.0), mu=st.floats(0.3, 1.0), rolling=st.booleans(),
       direction=st.floats(-math.pi, math.pi))
@example(speed=5.19, mu=0.574, rolling=False, direction=0.3)  # was 6-8 ms late
def test_straight_slide_rest_time_and_distance_match_the_closed_form(backend, speed, mu,
                                                                      rolling, direction):
    """A straight skid on four locked wheels (a = mu g), or a straight coast on four rolling
    ones (a = f_r g; the rolling law along the wheel is the same regularised law): rest time
    and distance of sliding_rest, the time to rest_time_bound, the distance and the rest
    position to the tolerance; the solve_ivp reference gives the same to its own accuracy."""
    f_r = 0.015
    conditions = RunoutConditions(friction=mu, wheel_states="rolling" if rolling else "locked",
                                  rolling_resistance=f_r)
    decel = (f_r if rolling else mu) * GRAVITY
    if rolling and speed > 8.0:
        reject()  # a coast from v runs v^2 / (2 f_r g): keep the reference affordable
    tolerance = runout.default_tolerance(backend)
    heading = direction if rolling else direction + 0.4  # rolling wheels roll along the path
    unit = np.array([math.cos(direction), math.sin(direction)])
    start = np.array([1.0, -2.0, heading])
    res = simulate_runout(SEDAN, start, speed * unit, 0.0, conditions, backend=backend)
    stop_time, distance = sliding_rest(speed, decel, conditions)
    assert res.reached_rest
    assert abs(res.time_to_rest - stop_time) <= rest_time_bound(tolerance, decel, conditions)
    assert res.distance == pytest.approx(distance, abs=tolerance)
    assert np.allclose(res.rest_pose[:2], start[:2] + distance * unit, atol=tolerance)
    assert abs(res.rotation) < 1e-6
    ref = simulate_runout_reference(SEDAN, start, speed * unit, 0.0, conditions)
    assert ref.time_to_rest == pytest.approx(stop_time, abs=1e-6)
    assert ref.distance == pytest.approx(distance, abs=1e-6)
    assert abs(res.time_to_rest - ref.time_to_rest) <= rest_time_bound(tolerance, decel,
                                                                       conditions)
    assert np.allclose(res.rest_pose, ref.rest_pose, atol=tolerance)


#: Rest crossings left unresolved, as a secant that does not settle would leave them: with no
#: resolution ever reached, after all REST_LOCATION_TRIES trials, or after a single trial from
#: the rest measure's linear interpolation (the fallback first guess), often far off.
UNRESOLVED = {"all trials": ({"REST_TIME_RESOLUTION": -1.0}, False),
              "one trial from the linear guess": ({"REST_TIME_RESOLUTION": -1.0,
                                                   "REST_LOCATION_TRIES": 1}, True)}


def kernel_run(backend, conditions, y0, tolerance, patch, linear_first_guess, monkeypatch):
    """(final states (8, n), times, at rest) of one kernel on SEDAN, with the rest location's
    constants patched. The compiled kernel takes module constants as constants at compile
    time, so its code runs interpreted here (``runout_cases.interpreted_compiled_kernel``)."""
    if backend == "numba":
        return interpreted_compiled_kernel(conditions, y0, tolerance, patch,
                                           linear_first_guess)
    for name, value in patch.items():
        monkeypatch.setattr(numpy_kernel, name, value)
    if linear_first_guess:
        monkeypatch.setattr(numpy_kernel, "first_rest_fraction",
                            lambda clock0, rate0, clock_rest, span, linear: linear)
    model = prepare(SEDAN, getattr(runout_cases, conditions))
    rest_speed = getattr(runout_cases, conditions).rest_speed
    rest_yaw_rate = getattr(runout_cases, conditions).rest_yaw_rate
    states, times, rest, _ = numpy_kernel.run(model, y0, rest_speed, rest_yaw_rate, tolerance,
                                              4000, 2.0, False)
    return states, times, rest


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("forcing", sorted(UNRESOLVED))
def test_an_unresolved_rest_crossing_gives_a_state_at_rest_at_its_own_time(backend, forcing,
                                                                          monkeypatch):
    """Straight skids on four locked wheels whose rest crossing is not resolved: the state
    returned is at rest, and the rest time is that state's time on the closed form (the rest
    clock falls at mu g, sliding_rest), at or after the crossing and within the step that
    reached it. Starts below SWITCH_SPEED: Rosenbrock throughout in both kernels; at a
    tolerance of 1e-6 m the integrator's own error in time is under 0.5 us."""
    patch, linear_first_guess = UNRESOLVED[forcing]
    speeds = np.array([0.05, 0.3, 0.5, 0.8, 1.0, 1.2, 1.7, 1.9])
    zeros = np.zeros_like(speeds)
    y0 = [speeds, zeros, zeros, zeros + 0.4, zeros, zeros, zeros, zeros]
    states, times, rest = kernel_run(backend, "LOCKED", y0, 1e-6, patch, linear_first_guess,
                                     monkeypatch)
    conditions = LOCKED
    eps, decel = conditions.slip_speed_width, conditions.friction * GRAVITY
    assert rest.all()
    assert np.all(rest_measure(states[0], states[1], states[2], 1.0 / conditions.rest_speed,
                               1.0 / conditions.rest_yaw_rate) <= 0.0)

    def clock(v):
        return rest_clock(v / conditions.rest_speed - 1.0, conditions.rest_speed, eps)

    state_time = (clock(speeds) - clock(np.hypot(states[0], states[1]))) / decel
    crossing = np.array([sliding_rest(v, decel, conditions)[0] for v in speeds])
    assert np.all(np.abs(times - state_time) <= 1e-6)
    assert np.all(times >= crossing - 1e-6)
    assert np.all(times <= crossing + 2 * eps / decel)  # the step's length: rest_step_limit
    if linear_first_guess:  # the guess is off: some rest times are the step's end, not the
        assert np.any(times - crossing > 2 * REST_TIME_RESOLUTION)  # crossing


@pytest.mark.parametrize("conditions", [ONE_LOCKED, MIXED], ids=["one locked", "mixed"])
def test_locate_rest_left_unresolved_gives_the_earliest_trial_at_rest(conditions,
                                                                      monkeypatch):
    """``numpy_kernel.locate_rest`` on the steps that reached rest in turning run-outs, again
    with no resolution reachable: the fraction is the bracket's upper end, at or after the
    crossing it locates when it can, and the state is the trial step's to that fraction,
    at rest."""
    located = numpy_kernel.locate_rest
    calls = []

    def record(*args):
        out = located(*args)
        calls.append((args, out[0].copy()))
        return out

    monkeypatch.setattr(numpy_kernel, "locate_rest", record)
    pose, vel, yaw = batch(12, seed=7, speed_max=10.0)
    simulate_runout(SEDAN, pose, vel, yaw, conditions, backend="numpy")
    assert sum(len(resolved) for _, resolved in calls) == 12
    monkeypatch.setattr(numpy_kernel, "REST_TIME_RESOLUTION", -1.0)
    for args, resolved in calls:
        y0, _, span, _, _, _, wheels, sample, rest_speed, rest_yaw_rate = args
        fraction, state = located(*args)
        assert np.all(rest_measure(state[0], state[1], state[2], 1.0 / rest_speed,
                                   1.0 / rest_yaw_rate) <= 0.0)
        assert np.all((fraction > 0.0) & (fraction <= 1.0))
        assert np.all(fraction >= resolved - REST_TIME_RESOLUTION / span)
        trial, _ = numpy_kernel.rosenbrock_step(y0, fraction * span, wheels, sample)
        assert np.allclose(state, trial, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("yaw_rate", [-6.0, -2.5, 1.0, 4.0])
def test_all_locked_pure_spin_in_place(yaw_rate):
    mu = 0.7
    res = simulate_runout(MIDWAY, np.array([3.0, 4.0, 0.3]), np.zeros(2), yaw_rate,
                          RunoutConditions(friction=mu))
    a, b = wheel_positions(MIDWAY)
    moment = mu * np.sum(static_wheel_loads(MIDWAY) * np.hypot(a, b))
    rotation = 0.5 * MIDWAY.yaw_inertia * yaw_rate**2 / moment
    assert abs(res.rotation) == pytest.approx(rotation, rel=5e-3)
    assert np.sign(res.rotation) == np.sign(yaw_rate)
    assert np.hypot(res.rest_pose[0] - 3.0, res.rest_pose[1] - 4.0) < 1e-6
    assert res.rest_pose[2] == pytest.approx(0.3 + res.rotation)


@pytest.mark.parametrize("speed", [5.0, 12.0])
def test_free_rolling_coasts_straight_on_rolling_resistance(speed):
    f_r = 0.015
    conditions = RunoutConditions(friction=0.8, wheel_states="rolling", rolling_resistance=f_r)
    heading = 0.7
    vel = speed * np.array([math.cos(heading), math.sin(heading)])
    res = simulate_runout(SEDAN, np.array([0.0, 0.0, heading]), vel, 0.0, conditions)
    distance = speed**2 / (2 * f_r * GRAVITY)
    assert res.reached_rest
    assert res.distance == pytest.approx(distance, rel=5e-3)
    # the regularised tail near zero speed lasts a few eps / (f_r g)
    tail = conditions.slip_speed_width / (f_r * GRAVITY)
    assert abs(res.time_to_rest - speed / (f_r * GRAVITY)) < 2 * tail
    lateral = -math.sin(heading) * res.rest_pose[0] + math.cos(heading) * res.rest_pose[1]
    assert abs(lateral) < 1e-3 and abs(res.rotation) < 1e-6


@pytest.mark.parametrize("state, brake", [("rolling", 0.0), ("braked", 0.5), ("braked", 1.0)])
def test_a_car_sliding_sideways_stops_in_the_sliding_distance(state, brake):
    """Heading at right angles to the velocity, no yaw: no wheel rolls, so every wheel, rolling
    or braked at any fraction, develops mu N against the slide (tires.rolling_force), the
    front and rear side forces balance about the CG (static loads), and the car slides
    straight to rest in v^2 / (2 mu g) without turning."""
    mu, speed = 0.7, 12.0
    conditions = RunoutConditions(friction=mu, wheel_states=state, brake_fraction=brake,
                                  rolling_resistance=0.015)
    res = simulate_runout(SEDAN, np.array([0.0, 0.0, 0.5 * math.pi]), np.array([speed, 0.0]),
                          0.0, conditions)
    assert res.reached_rest
    assert res.distance == pytest.approx(speed**2 / (2 * mu * GRAVITY), rel=5e-3)
    assert abs(res.rotation) < 1e-6 and abs(res.rest_pose[1]) < 1e-6


@pytest.mark.parametrize("conditions", [LOCKED, ONE_LOCKED, MIXED],
                         ids=["locked", "one-locked", "mixed"])
def test_energy_dissipated_equals_separation_kinetic_energy(conditions):
    pose, vel, yaw = batch(20, seed=5)
    res = simulate_runout(SEDAN, pose, vel, yaw, conditions, tolerance=QUICK)
    ke = 0.5 * SEDAN.mass * np.sum(vel**2, axis=1) + 0.5 * SEDAN.yaw_inertia * yaw**2
    assert np.all(res.reached_rest)
    assert np.allclose(res.initial_kinetic_energy, ke)
    assert np.all(np.abs(res.energy_dissipated / ke - 1.0) < 1e-3)


# ------------------------------------------------------------------------------ identities


@pytest.mark.parametrize("conditions", [LOCKED, ONE_LOCKED], ids=["locked", "one-locked"])
def test_mirror_image_runs_out_to_the_mirror_rest_pose(conditions):
    """Reflect about the x axis: y, v_y, heading and yaw rate change sign, LF <-> RF."""
    pose, vel, yaw = batch(8, seed=7)
    states = conditions.states
    mirrored = dataclasses.replace(conditions,
                                   wheel_states=(states[1], states[0], states[3], states[2]))
    res = simulate_runout(SEDAN, pose, vel, yaw, conditions, tolerance=QUICK)
    flip = np.array([1.0, -1.0, -1.0])
    res_m = simulate_runout(SEDAN, pose * flip, vel * flip[:2], -yaw, mirrored, tolerance=QUICK)
    d_pos, d_head = pose_errors(res.rest_pose * flip, res_m.rest_pose)
    assert d_pos.max() < 0.01 and np.degrees(d_head.max()) < 0.1


def test_rotating_the_scene_rotates_the_rest_pose():
    pose, vel, yaw = batch(8, seed=8)
    angle = 1.1
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    res = simulate_runout(SEDAN, pose, vel, yaw, MIXED, tolerance=QUICK)
    pose_r = np.column_stack([pose[:, :2] @ rot.T, pose[:, 2] + angle])
    res_r = simulate_runout(SEDAN, pose_r, vel @ rot.T, yaw, MIXED, tolerance=QUICK)
    expect = np.column_stack([res.rest_pose[:, :2] @ rot.T, res.rest_pose[:, 2] + angle])
    d_pos, d_head = pose_errors(expect, res_r.rest_pose)
    assert d_pos.max() < 0.01 and np.degrees(d_head.max()) < 0.1


def test_exactly_at_rest_and_no_creep():
    pose, vel, yaw = batch(6, seed=9)
    res = simulate_runout(SEDAN, pose, vel, yaw, ONE_LOCKED, record_path=True, tolerance=QUICK)
    path = res.path
    assert path.pose.shape[0] == 6 and path.pose.shape[2] == 3
    for i in range(6):
        after = path.time[i] >= res.time_to_rest[i]
        assert np.all(path.pose[i, after] == res.rest_pose[i])  # frozen, bit for bit
        assert np.all(np.diff(path.time[i]) >= 0)
        assert np.allclose(path.pose[i, 0], pose[i])
    # the recorded path (step capped) ends where the unrecorded run ends
    recorded = simulate_runout(SEDAN, pose, vel, yaw, LOCKED, record_path=True)
    plain = simulate_runout(SEDAN, pose, vel, yaw, LOCKED)
    assert pose_errors(plain.rest_pose, recorded.rest_pose)[0].max() < 0.01
    # starting from rest: nothing moves at all
    still = simulate_runout(SEDAN, pose, np.zeros((6, 2)), np.zeros(6), ONE_LOCKED)
    assert np.all(still.rest_pose == pose) and np.all(still.time_to_rest == 0)
    assert np.all(still.reached_rest) and np.all(still.energy_dissipated == 0)


@FAST
@given(speeds=st.lists(st.floats(2.0, 15.0), min_size=3, max_size=3),
       f_r=st.lists(st.floats(0.008, 0.05), min_size=3, max_size=3),
       heading=st.floats(-math.pi, math.pi),
       backend=st.sampled_from(["numpy", "numba"] if runout.HAVE_NUMBA else ["numpy"]))
def test_per_sample_rolling_resistance_coasts_each_sample_its_own_distance(speeds, f_r,
                                                                           heading, backend):
    """Straight free-rolling coast, zero steer, no slip: each sample decelerates at its own
    f_r g, so it runs v^2 / (2 f_r g); and equals a separate run with that f_r as a scalar."""
    speeds, f_r = np.array(speeds), np.array(f_r)
    n = speeds.size
    pose = np.column_stack([np.zeros(n), np.zeros(n), np.full(n, heading)])
    vel = speeds[:, None] * np.array([math.cos(heading), math.sin(heading)])
    rolling = RunoutConditions(friction=0.8, wheel_states="rolling")
    res = simulate_runout(SEDAN, pose, vel, np.zeros(n),
                          dataclasses.replace(rolling, rolling_resistance=f_r), backend=backend)
    assert np.all(res.reached_rest)
    assert res.distance == pytest.approx(speeds**2 / (2 * f_r * GRAVITY), rel=5e-3)
    for i in range(n):
        one = simulate_runout(SEDAN, pose[i], vel[i], 0.0,
                              dataclasses.replace(rolling, rolling_resistance=float(f_r[i])),
                              backend=backend)
        assert np.allclose(one.rest_pose, res.rest_pose[i], atol=1e-9)
        assert one.time_to_rest == pytest.approx(res.time_to_rest[i], abs=1e-9)


def test_rolling_resistance_per_wheel_and_in_the_reference():
    """Per wheel (1, 4) or (N, 4), like friction: a uniform row equals the scalar, the reference
    takes it too, and a larger f_r on one side pulls the coast towards that side."""
    pose, vel, yaw = batch(3, seed=15, speed_max=12.0, yaw_max=1.0)
    conditions = dataclasses.replace(ONE_LOCKED, rolling_resistance=0.02)
    scalar = simulate_runout(SEDAN, pose, vel, yaw, conditions, tolerance=QUICK)
    for shape in ((1, 4), (3, 4)):
        per_wheel = simulate_runout(
            SEDAN, pose, vel, yaw,
            dataclasses.replace(conditions, rolling_resistance=np.full(shape, 0.02)),
            tolerance=QUICK)
        assert np.array_equal(per_wheel.rest_pose, scalar.rest_pose)
    reference = simulate_runout_reference(
        SEDAN, pose[0], vel[0], yaw[0],
        dataclasses.replace(conditions, rolling_resistance=np.full((1, 4), 0.02)))
    assert pose_errors(reference.rest_pose, scalar.rest_pose[0])[0] < 0.01
    left_heavy = RunoutConditions(friction=0.8, wheel_states="rolling",
                                  rolling_resistance=[[0.05, 0.01, 0.05, 0.01]])
    coast = simulate_runout(SEDAN, np.zeros(3), np.array([10.0, 0.0]), 0.0, left_heavy)
    assert coast.rotation > 0.0 and coast.rest_pose[1] > 0.0  # turns left, towards the drag


def test_bad_rolling_resistance_is_named():
    pose, vel, yaw = np.zeros((2, 3)), np.ones((2, 2)), np.zeros(2)
    for value, message in ((np.array([0.01, 0.02, 0.03]), r"a scalar, shape \(2,\) or \(2, 4\)"),
                           (np.array([0.01, -0.02]), r"in \[0, 1\), got -0\.02"),
                           (np.full((1, 4), np.nan), r"in \[0, 1\), got nan")):
        prefix = r"^conditions\.rolling_resistance: must be "
        with pytest.raises(ValueError, match=prefix + message):
            simulate_runout(SEDAN, pose, vel, yaw, RunoutConditions(rolling_resistance=value))
    with pytest.raises(ValueError, match=r"^conditions\.rolling_resistance: the inverse"):
        separation_velocity_from_rest(SEDAN, np.zeros(3), np.ones(3),
                                      RunoutConditions(rolling_resistance=np.array([0.01])))


def test_per_sample_friction_matches_separate_runs():
    pose, vel, yaw = batch(4, seed=10, speed_max=15.0)
    mu = np.array([0.4, 0.6, 0.8, 0.9])
    res = simulate_runout(SEDAN, pose, vel, yaw, dataclasses.replace(MIXED, friction=mu),
                          tolerance=QUICK)
    for i in range(4):
        one = simulate_runout(SEDAN, pose[i], vel[i], yaw[i],
                              dataclasses.replace(MIXED, friction=float(mu[i])),
                              tolerance=QUICK)
        assert one.rest_pose.shape == (3,) and one.time_to_rest.shape == ()
        assert np.allclose(one.rest_pose, res.rest_pose[i], atol=1e-9)
    # per wheel (1, 4): a uniform row equals the scalar
    row = simulate_runout(SEDAN, pose, vel, yaw, dataclasses.replace(MIXED, friction=[[0.75] * 4]),
                          tolerance=QUICK)
    assert np.allclose(row.rest_pose,
                       simulate_runout(SEDAN, pose, vel, yaw, MIXED, tolerance=QUICK).rest_pose)
    # lower friction, longer skid
    skid = simulate_runout(SEDAN, np.zeros((2, 3)), np.array([[20.0, 0], [20.0, 0]]),
                           np.zeros(2), RunoutConditions(friction=np.array([0.4, 0.8])))
    assert skid.distance[0] == pytest.approx(2 * skid.distance[1], rel=1e-3)


def test_error_norm_weights_errors_by_their_effect_on_the_rest_position():
    def speed(state):
        return np.hypot(state[0], state[1])

    decel = 2.0
    y = np.zeros((8, 1))
    y[0] = 20.0  # 20 m/s: 100 m and 10 s still to run at 2 m/s^2
    cases = {4: 1.0, 3: 100.0, 0: 10.0, 2: 25.0}  # x, heading, V_x, yaw rate -> weight
    for row, weight in cases.items():
        err = np.zeros((6, 1))
        err[row] = 1e-6
        assert error_norm(*err, speed(y), 1.0 / decel)[0] == pytest.approx(weight * 1e-6)
    slow = np.zeros((8, 1))  # near rest the weights bottom out at 1 m and 0.25 s
    err = np.zeros((6, 1))
    err[3], err[1] = 1e-6, 1e-6
    assert error_norm(*err, speed(slow), 1.0 / decel)[0] == pytest.approx(1e-6)


def test_deceleration_scale_of_the_error_norm():
    g = runout.GRAVITY
    assert prepare(SEDAN, LOCKED).decel == pytest.approx([0.7 * g])
    rolling = RunoutConditions(friction=0.7, wheel_states=("rolling",) * 4)
    assert prepare(SEDAN, rolling).decel == pytest.approx([0.015 * g])
    frictionless = dataclasses.replace(rolling, rolling_resistance=0.0)
    assert prepare(SEDAN, frictionless).decel == [runout.MIN_DECELERATION]
    per_sample = dataclasses.replace(LOCKED, friction=np.array([0.5, 0.8]))
    assert prepare(SEDAN, per_sample).decel == pytest.approx([0.5 * g, 0.8 * g])


@settings(max_examples=300, deadline=None)
@given(heading=st.floats(-10.0, 10.0),
       delta=st.floats(-runout.SERIES_TURN_LIMIT, runout.SERIES_TURN_LIMIT,
                       exclude_min=True, exclude_max=True))
def test_stage_heading_series_matches_the_trigonometric_functions(heading, delta):
    # the compiled kernel's stage headings below SERIES_TURN_LIMIT (2e-15: the rounding of
    # heading + delta in the comparison itself, up to 9e-16); the library functions beyond it
    # are checked with the compiled right-hand side
    c, s = turn_by_series(math.cos(heading), math.sin(heading), delta)
    assert c == pytest.approx(math.cos(heading + delta), abs=2e-15)
    assert s == pytest.approx(math.sin(heading + delta), abs=2e-15)
    for edge in (0.25 - 1e-12, -0.25 + 1e-12):  # largest arguments of the series
        c, s = turn_by_series(1.0, 0.0, edge)
        assert (c, s) == (pytest.approx(math.cos(edge), abs=2e-16),
                          pytest.approx(math.sin(edge), abs=2e-16))


def test_step_budget_marks_unfinished_trajectories():
    pose, vel, yaw = batch(4, seed=11)
    res = simulate_runout(SEDAN, pose, vel, yaw, LOCKED, max_steps=5)
    assert not np.any(res.reached_rest)
    assert np.all(np.isfinite(res.rest_pose))


# -------------------------------------------------------- reference and convergence studies


def _compare_with_reference(conditions, speed, direction, heading, yaw_rate):
    vel = speed * np.array([math.cos(direction), math.sin(direction)])
    start = np.array([0.0, 0.0, heading])
    fast = simulate_runout(SEDAN, start, vel, yaw_rate, conditions)  # default tolerance
    ref = simulate_runout_reference(SEDAN, start, vel, yaw_rate, conditions)
    assert fast.reached_rest and ref.reached_rest
    d_pos, d_head = pose_errors(fast.rest_pose, ref.rest_pose)
    assert d_pos < 0.01
    assert np.degrees(d_head) < 0.1
    assert ref.energy_dissipated == pytest.approx(ref.initial_kinetic_energy, rel=1e-6)


STATE = dict(speed=st.floats(0.5, 30.0), direction=st.floats(-math.pi, math.pi),
             heading=st.floats(-math.pi, math.pi), yaw_rate=st.floats(-6.0, 6.0))


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**STATE)
def test_fast_path_matches_solve_ivp_reference_locked(speed, direction, heading, yaw_rate):
    _compare_with_reference(LOCKED, speed, direction, heading, yaw_rate)


@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**STATE)
def test_fast_path_matches_solve_ivp_reference_rolling(speed, direction, heading, yaw_rate):
    _compare_with_reference(ONE_LOCKED, speed, direction, heading, yaw_rate)


@pytest.mark.slow
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(conditions=st.sampled_from([LOCKED, ONE_LOCKED, MIXED]), **STATE)
def test_fast_path_matches_solve_ivp_reference_sweep(conditions, speed, direction, heading,
                                                     yaw_rate):
    _compare_with_reference(conditions, speed, direction, heading, yaw_rate)


#: Default tolerance of the compiled kernel (docs/runout.md, convergence study).
TIGHT = runout.DEFAULT_TOLERANCE
#: For identities between two runs (mirror, rotation, batch vs single), which hold at any
#: tolerance: a looser one keeps the default suite fast.
QUICK = 1e-3


def test_default_tolerance_follows_the_kernel():
    assert runout.default_tolerance("numpy") == runout.DEFAULT_TOLERANCE_NUMPY
    assert runout.default_tolerance("auto", record_path=True) == runout.DEFAULT_TOLERANCE_NUMPY
    expected = TIGHT if runout.HAVE_NUMBA else runout.DEFAULT_TOLERANCE_NUMPY
    assert runout.default_tolerance("auto") == expected


@pytest.mark.parametrize("conditions", [LOCKED, ONE_LOCKED, MIXED],
                         ids=["locked", "one-locked", "mixed"])
def test_rest_poses_do_not_move_when_the_step_halves(conditions):
    """Convergence study: halve the error tolerance, or the largest step; results stay put."""
    tolerance = runout.default_tolerance()
    pose, vel, yaw = batch(6, seed=12)
    base = simulate_runout(SEDAN, pose, vel, yaw, conditions, tolerance=tolerance)
    half = simulate_runout(SEDAN, pose, vel, yaw, conditions, tolerance=tolerance / 2)
    step = simulate_runout(SEDAN, pose, vel, yaw, conditions, tolerance=tolerance,
                           max_step=0.1)
    half_step = simulate_runout(SEDAN, pose, vel, yaw, conditions, tolerance=tolerance,
                                max_step=0.05)
    for a, b in ((base, half), (step, half_step), (base, half_step)):
        d_pos, d_head = pose_errors(a.rest_pose, b.rest_pose)
        assert d_pos.max() < 0.01 and np.degrees(d_head.max()) < 0.1


def test_rest_poses_converge_as_the_regularisation_shrinks():
    pose, vel, yaw = batch(12, seed=13, speed_max=15.0, yaw_max=3.0)
    widths = [0.16, 0.08, 0.04, 0.02, 0.01]
    results = [simulate_runout(SEDAN, pose, vel, yaw,
                               dataclasses.replace(ONE_LOCKED, slip_speed_width=w,
                                                   rest_speed=w / 2, rest_yaw_rate=w / 2),
                               tolerance=TIGHT)
               for w in widths]
    changes = [pose_errors(a.rest_pose, b.rest_pose)[0].max()
               for a, b in zip(results[:-1], results[1:], strict=True)]
    assert changes[0] > changes[1] > changes[2]  # shrinking differences
    assert changes[-1] < 0.01  # the default width (0.02 m/s) is converged to 1 cm


# ----------------------------------------------------------------------------- bad input


def test_bad_inputs_are_named():
    pose, vel, yaw = np.zeros(3), np.array([10.0, 0.0]), 0.0
    with pytest.raises(ValueError, match="friction: must be > 0"):
        simulate_runout(SEDAN, pose, vel, yaw, RunoutConditions(friction=0.0))
    with pytest.raises(ValueError, match="friction: must be > 0"):
        simulate_runout(SEDAN, np.zeros((2, 3)), np.zeros((2, 2)), np.zeros(2),
                        RunoutConditions(friction=np.array([0.7, -0.1])))
    with pytest.raises(ValueError, match=r"wheel_states\.RF: must be one of"):
        simulate_runout(SEDAN, pose, vel, yaw,
                        RunoutConditions(wheel_states=("locked", "skidding", "locked",
                                                       "locked")))
    with pytest.raises(ValueError, match="start_velocity: must be finite"):
        simulate_runout(SEDAN, pose, np.array([np.nan, 1.0]), yaw, LOCKED)
    with pytest.raises(ValueError, match="start_yaw_rate: must be finite"):
        simulate_runout(SEDAN, pose, vel, np.inf, LOCKED)
    with pytest.raises(ValueError, match="wheelbase"):
        Vehicle(mass=1500.0, yaw_inertia=2500.0, length=4.7, width=1.8, cg_to_front=2.0,
                wheelbase=-2.7, cg_to_front_axle=1.2, track=1.55)
    broken = dataclasses.replace(SEDAN)
    object.__setattr__(broken, "wheelbase", 0.0)
    with pytest.raises(ValueError, match=r"vehicle\.wheelbase: must be a finite number > 0"):
        check_runout_inputs(broken, pose, vel, yaw, LOCKED)
    with pytest.raises(ValueError, match="start_velocity: must have shape"):
        simulate_runout(SEDAN, np.zeros((3, 3)), np.zeros((2, 2)), np.zeros(3), LOCKED)
    with pytest.raises(ValueError, match="brake_fraction"):
        simulate_runout(SEDAN, pose, vel, yaw, RunoutConditions(brake_fraction=0.5))
    with pytest.raises(ValueError, match="tolerance: must be"):
        simulate_runout(SEDAN, pose, vel, yaw, LOCKED, tolerance=0.0)
    with pytest.raises(ValueError, match="friction_factor"):
        simulate_runout(SEDAN, pose, vel, yaw, RunoutConditions(friction_factor=(1, 1, 0, 1)))


# ---------------------------------------------------------------------------------- inverse


def test_inverse_recovers_a_straight_skid():
    truth = np.array([9.0, 3.0])
    rest = simulate_runout(SEDAN, np.zeros(3), truth, 0.0, LOCKED).rest_pose
    inv = separation_velocity_from_rest(SEDAN, np.zeros(3), rest, LOCKED, n_candidates=400,
                                        n_starts=2, yaw_rate_max=2.0, speed_max=20.0)
    assert inv.reachable
    assert np.allclose(inv.velocity, truth, atol=0.05) and abs(inv.yaw_rate) < 0.05
    assert np.all(np.abs(inv.residual) < 0.1)


@pytest.mark.slow
def test_inverse_recovers_a_spinning_run_out_and_flags_unreachable_rest():
    truth = np.array([12.0, 4.0, 2.0])
    rest = simulate_runout(SEDAN, np.zeros(3), truth[:2], truth[2], LOCKED).rest_pose
    inv = separation_velocity_from_rest(SEDAN, np.zeros(3), rest, LOCKED)
    candidates = np.vstack([np.r_[inv.velocity, inv.yaw_rate], inv.alternatives])
    assert inv.reachable
    assert np.min(np.linalg.norm(candidates - truth, axis=1)) < 0.05
    far = separation_velocity_from_rest(SEDAN, np.zeros(3), np.array([300.0, 0.0, 0.0]),
                                        LOCKED, speed_max=30.0)
    assert not far.reachable


@pytest.mark.slow
def test_inverse_reports_the_spin_direction_ambiguity():
    """CG midway, all locked: spinning either way by half a turn ends at the same pose."""
    yaw = math.sqrt(2 * math.pi * 0.7 * np.sum(
        static_wheel_loads(MIDWAY) * np.hypot(*wheel_positions(MIDWAY))) / MIDWAY.yaw_inertia)
    rest = simulate_runout(MIDWAY, np.zeros(3), np.zeros(2), yaw, LOCKED).rest_pose
    inv = separation_velocity_from_rest(MIDWAY, np.zeros(3), rest, LOCKED, speed_max=5.0,
                                        n_starts=6)
    assert inv.reachable and not inv.unique
    spins = np.r_[inv.yaw_rate, inv.alternatives[:, 2]]
    assert np.any(spins > 0.9 * yaw) and np.any(spins < -0.9 * yaw)
