"""The forward chain, theta -> every predicted evidence quantity and derived quantity.

pre-impact state -> impact (Ishikawa, via ``physics.frames.collide``) -> separation state ->
run-out to rest (only when rest evidence is active) -> predicted evidence. One vectorized call
for a whole batch of samples; infeasible samples are flagged in ``feasible``, never raised.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from crashfit.case.geometry import impact_pose
from crashfit.case.model import REST_KINDS, crush_stiffness
from crashfit.inference.parameters import ParameterRegistry
from crashfit.physics.crush import (
    crush_energy_moments_under_depth_error,
    crush_moments,
    energy_from_moments,
    energy_scale_slope_from_moments,
    pdof_factor,
)
from crashfit.physics.frames import collide, wrap_angle
from crashfit.physics.runout import RunoutConditions, simulate_runout, simulate_runouts

__all__ = ["CAMPBELL_QUANTITIES", "ForwardModel", "DERIVED_QUANTITIES", "face_angle",
           "obstacle_stop", "runout_conditions"]

#: Derived quantities every forward call returns, (N,) arrays each.
DERIVED_QUANTITIES = (
    "speed_1", "speed_2",
    "delta_v_1", "delta_v_2",
    "delta_v_1_longitudinal", "delta_v_1_lateral",
    "delta_v_2_longitudinal", "delta_v_2_lateral",
    "delta_yaw_rate_1", "delta_yaw_rate_2",
    "pdof_1", "pdof_2",
    "energy_loss", "energy_loss_max", "energy_ratio", "gir",
    "impulse_normal", "impulse_tangential", "impulse",
    "collision_type",
    "separation_speed_1", "separation_speed_2",
    "departure_angle_1", "departure_angle_2",
    "separation_yaw_rate_1", "separation_yaw_rate_2",
    "rds0", "rss0",
    "mass_normal", "mass_tangential", "mass_coupling",
)

#: Derived quantities of a profile with a Campbell stiffness prior (only for such a vehicle).
CAMPBELL_QUANTITIES = ("campbell_b1_1", "campbell_b1_2", "crush_stiffness_a_1",
                       "crush_stiffness_a_2", "crush_stiffness_b_1", "crush_stiffness_b_2")

#: Outward normal of each damaged side, in the body frame (rad, CCW from forward).
_FACE_DIRECTION = {"front": 0.0, "left": np.pi / 2, "rear": np.pi, "right": -np.pi / 2}


def face_angle(side: str) -> float:
    """Body-frame direction of a damaged side's outward normal (rad)."""
    return _FACE_DIRECTION[side]


def runout_conditions(spec, values, i: int, n: int) -> RunoutConditions:
    """Run-out conditions of vehicle ``i``: its wheel states, this batch's friction and, when
    the case gives them, its rolling resistance (``rolling_resistance_i``) and the steer of
    its front wheels (``front_steer_i``, added to the fixed per-wheel steer), per sample."""
    extra = {}
    if f"rolling_resistance_{i}" in values:
        resistance = np.asarray(values[f"rolling_resistance_{i}"], dtype=float)
        extra["rolling_resistance"] = np.broadcast_to(resistance, (n,))
    steer = spec.steer_angle
    if f"front_steer_{i}" in values:
        front = np.broadcast_to(np.asarray(values[f"front_steer_{i}"], dtype=float), (n,))
        steer = np.asarray(spec.steer_angle, dtype=float)[None, :] + (
            front[:, None] * np.array([1.0, 1.0, 0.0, 0.0]))
    return RunoutConditions(friction=np.broadcast_to(values[f"friction_{i}"], (n,)),
                            wheel_states=spec.wheel_states, brake_fraction=spec.brake_fraction,
                            steer=steer, friction_factor=spec.friction_factor, **extra)


def obstacle_stop(start: np.ndarray, free_rest: np.ndarray, stop: np.ndarray) -> np.ndarray:
    """Where an obstacle at ``stop`` would have stopped a run-out from ``start`` (N, 2 each).

    The path is taken as the straight chord from the run-out start to the free rest pose.
    A stop point (x, y): if the free rest lies at least as far from the start as the stop, the
    point of the chord at the stop's distance (its offset from the stop measures the
    direction); otherwise the free rest (short of the obstacle). One coordinate NaN: the
    obstacle is the line of the other coordinate; a chord that crosses it stops on it.
    """
    chord = free_rest - start
    if not np.isnan(stop).any():
        reach = np.hypot(stop[0] - start[:, 0], stop[1] - start[:, 1])
        length = np.hypot(chord[:, 0], chord[:, 1])
        along = start + chord * (reach / np.where(length > 0, length, 1.0))[:, None]
        return np.where((length >= reach)[:, None], along, free_rest)
    out = np.array(free_rest, dtype=float)
    axis = 0 if np.isfinite(stop[0]) else 1
    line = stop[axis]
    crossed = (free_rest[:, axis] - line) * (start[:, axis] - line) <= 0.0
    out[:, axis] = np.where(crossed, line, free_rest[:, axis])
    return out


@dataclass(frozen=True)
class ForwardModel:
    """The forward chain of one case. Built once; calling it has no side effects."""

    case: object  #: crashfit.case.Case
    registry: ParameterRegistry = field(default=None)

    def __post_init__(self):
        if self.registry is None:
            object.__setattr__(self, "registry", ParameterRegistry.from_case(self.case))
        # the crush profiles are fixed: integrate them once, outside the hot path
        moments, scale_moments = {}, {}
        for i, vehicle in zip((1, 2), self.case.vehicles, strict=True):
            profile = vehicle.crush
            if profile is not None:
                stations = None if profile.stations is None else np.asarray(profile.stations)
                depths = np.asarray(profile.depths, dtype=float)
                moments[i] = (profile.side, crush_moments(depths, profile.width, stations))
                # the profile's scale is taken over its non-negative depths (a case file holds
                # no others; a depth measured below zero is no crush): None when they are all
                # non-negative, and the energy's own moments serve
                scale_moments[i] = None if np.all(depths >= 0) else crush_moments(
                    np.maximum(depths, 0.0), profile.width, stations)
        object.__setattr__(self, "_crush_moments", moments)
        object.__setattr__(self, "_scale_moments", scale_moments)

    @property
    def evidence(self):
        return self.case.evidence

    @property
    def needs_runout(self) -> bool:
        return any(item.kind in REST_KINDS for item in self.case.evidence)

    def __call__(self, theta: np.ndarray, *, runout: bool | None = None) -> dict[str, np.ndarray]:
        """Predictions for theta (N, P): evidence items by name, derived quantities, feasible."""
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        return self.predict(self.registry.values(theta), theta.shape[0],
                            runout=self.needs_runout if runout is None else runout)

    def predict(self, values: Mapping[str, np.ndarray], n: int, *, runout: bool = False):
        case = self.case
        pose = impact_pose(case, values)
        pose = pose._replace(  # every field at its full (n,) or (n, 2) shape
            **{f: np.broadcast_to(getattr(pose, f), (n, 2)) for f in
               ("position_1", "position_2", "impact_centre")},
            **{f: np.broadcast_to(getattr(pose, f), (n,)) for f in
               ("heading_1", "heading_2", "normal_angle")})
        v = {}
        for i in (1, 2):
            direction = values[f"heading_{i}"] + values.get(f"sideslip_{i}", 0.0)
            speed = values[f"speed_{i}"] * np.ones(n)
            v[i] = np.stack([speed * np.cos(direction), speed * np.sin(direction)], axis=-1)
        hit = collide(
            position_1=pose.position_1, heading_1=pose.heading_1, velocity_1=v[1],
            yaw_rate_1=values.get("yaw_rate_1", 0.0), mass_1=values["mass_1"],
            yaw_inertia_1=values["yaw_inertia_1"],
            position_2=pose.position_2, heading_2=pose.heading_2, velocity_2=v[2],
            yaw_rate_2=values.get("yaw_rate_2", 0.0), mass_2=values["mass_2"],
            yaw_inertia_2=values["yaw_inertia_2"],
            impact_centre=pose.impact_centre, normal_angle=pose.normal_angle,
            restitution_normal=values["restitution_normal"],
            restitution_tangential=values["restitution_tangential"],
        )
        impact = hit.impact
        out: dict[str, np.ndarray] = {
            "speed_1": values["speed_1"] * np.ones(n),
            "speed_2": values["speed_2"] * np.ones(n),
            "delta_v_1": hit.delta_v_1_magnitude,
            "delta_v_2": hit.delta_v_2_magnitude,
            "delta_v_1_longitudinal": hit.delta_v_1_body[:, 0],
            "delta_v_1_lateral": hit.delta_v_1_body[:, 1],
            "delta_v_2_longitudinal": hit.delta_v_2_body[:, 0],
            "delta_v_2_lateral": hit.delta_v_2_body[:, 1],
            "delta_yaw_rate_1": hit.delta_yaw_rate_1,
            "delta_yaw_rate_2": hit.delta_yaw_rate_2,
            "pdof_1": hit.pdof_1,
            "pdof_2": hit.pdof_2,
            "energy_loss": impact.energy_loss,
            "energy_loss_max": impact.energy_loss_max,
            "gir": impact.gir,
            "impulse_normal": impact.impulse_normal,
            "impulse_tangential": impact.impulse_tangential,
            "impulse": np.hypot(impact.impulse_normal, impact.impulse_tangential),
            "collision_type": impact.collision_type,
            "rds0": impact.rds0,
            "rss0": impact.rss0,
            "mass_normal": impact.mass_normal,
            "mass_tangential": impact.mass_tangential,
            "mass_coupling": impact.mass_coupling,
        }
        with np.errstate(divide="ignore", invalid="ignore"):
            out["energy_ratio"] = np.where(impact.energy_loss_max > 0,
                                           impact.energy_loss / impact.energy_loss_max, 0.0)
        separation = {1: (hit.velocity_1, hit.yaw_rate_1), 2: (hit.velocity_2, hit.yaw_rate_2)}
        for i, (velocity, yaw_rate) in separation.items():
            out[f"separation_vx_{i}"] = velocity[:, 0]
            out[f"separation_vy_{i}"] = velocity[:, 1]
            out[f"separation_speed_{i}"] = np.hypot(velocity[:, 0], velocity[:, 1])
            out[f"departure_angle_{i}"] = np.arctan2(velocity[:, 1], velocity[:, 0])
            out[f"separation_yaw_rate_{i}"] = yaw_rate
        feasible = hit.approaching & (impact.energy_loss >= 0)

        crush_total = self._crush_energies(values, hit, out, n)
        if crush_total is not None:
            out["crush_energy_total"] = crush_total
            feasible = feasible & np.isfinite(crush_total)  # a Campbell slope <= 0: none
        if runout:
            feasible = feasible & self._runout(values, pose, separation, out, n)
        finite = np.ones(n, dtype=bool)
        for item in case.evidence:
            if item.kind in REST_KINDS and not runout:
                continue  # rest poses are predicted only when the run-out is integrated
            prediction = self._predict_item(item, out)
            finite &= np.all(np.isfinite(prediction), axis=-1)
            # ``speed_N`` and ``energy_loss`` evidence predict the derived quantity of the same
            # name: keep it (N,); every other item is stored (N, components)
            out.setdefault(item.name, prediction)
        out["feasible"] = feasible & finite
        return out

    def scene(self, theta: np.ndarray, *, paths: bool = True) -> dict:
        """Top-view data for plots: impact poses and run-out paths of a few samples (JSON-ready).

        Not the hot path: it records every run-out step of the given samples.
        """
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        n = theta.shape[0]
        values = self.registry.values(theta)
        pose = impact_pose(self.case, values)
        predictions = self.predict(values, n, runout=False)
        vehicles = []
        for i, vehicle_case in zip((1, 2), self.case.vehicles, strict=True):
            vehicle = vehicle_case.vehicle
            position = np.broadcast_to(pose.position_1 if i == 1 else pose.position_2, (n, 2))
            heading = np.broadcast_to(pose.heading_1 if i == 1 else pose.heading_2, (n,))
            entry = {
                "label": vehicle_case.label, "length": vehicle.length, "width": vehicle.width,
                "cg_to_front": vehicle.cg_to_front,
                "impact_pose": [float(position[0, 0]), float(position[0, 1]),
                                float(heading[0])],
            }
            if paths:
                conditions = runout_conditions(vehicle_case.runout, values, i, n)
                velocity = np.column_stack([predictions[f"separation_vx_{i}"],
                                            predictions[f"separation_vy_{i}"]])
                result = simulate_runout(vehicle, np.column_stack([position, heading]),
                                         velocity, predictions[f"separation_yaw_rate_{i}"],
                                         conditions, record_path=True)
                step = max(1, result.path.pose.shape[1] // 200)
                entry["paths"] = np.round(result.path.pose[:, ::step], 4).tolist()
                entry["rest_poses"] = np.round(result.rest_pose, 4).tolist()
            vehicles.append(entry)
        return {
            "vehicles": vehicles,
            "impact_centre": [float(c) for c in np.broadcast_to(pose.impact_centre, (n, 2))[0]],
            "normal_angle": float(np.broadcast_to(pose.normal_angle, (n,))[0]),
        }

    def _crush_energies(self, values, hit, out, n):
        """CRASH3 energy of each profile, with the PDOF factor from this sample's impulse.

        A Campbell stiffness prior gives A and B per sample (``crush_stiffness_a_i``, ...; a
        slope b1 <= 0 is no stiffness: its energy is NaN, so the sample is infeasible). A
        ``depth_sd`` gives the energy's relative sd under independent depth errors (exact
        variance, ``crush_energy_relative_sd_i``; ``crush_energy_total_relative_sd`` of the sum,
        by which the likelihood widens the crush-energy sd). ``crush_energy_total_log_slope`` is
        ``d log E_crush / d log k`` of the total when every measured depth is scaled by one
        factor k: the Jacobian by which the likelihood turns the crush-energy error into the
        density of the profiles' scale (of their non-negative depths, so that it lies in
        [0, 2]; for a case file's depths, which are never negative, the same).
        """
        total = variance_total = slope_total = scale_total = None
        for i, (side, moments) in self._crush_moments.items():
            profile = self.case.vehicles[i - 1].crush
            pdof = hit.pdof_1 if i == 1 else hit.pdof_2
            # CRASH3 alpha: from the damaged face's normal to the direction the force comes
            # from (body frame, CCW); PDOF is clockwise, hence the minus sign.
            alpha = wrap_angle(-np.radians(pdof) - face_angle(side))
            factor = pdof_factor(alpha)
            if profile.campbell is not None:
                stiffness_a, stiffness_b, slope = profile.campbell.stiffness(
                    values[f"campbell_b0_{i}"], values[f"campbell_b1_score_{i}"])
                stiffness_a = np.where(slope > 0, stiffness_a, np.nan)
                out[f"campbell_b1_{i}"] = np.broadcast_to(slope, (n,))
                out[f"crush_stiffness_a_{i}"] = np.broadcast_to(stiffness_a, (n,))
                out[f"crush_stiffness_b_{i}"] = np.broadcast_to(stiffness_b, (n,))
            else:
                stiffness_a, stiffness_b = crush_stiffness(profile, values, i)
            energy = energy_from_moments(moments, stiffness_a, stiffness_b, factor)
            out[f"crush_energy_{i}"] = energy
            total = energy if total is None else total + energy
            scale_moments = self._scale_moments[i]
            if scale_moments is None:
                scale_moments, scale_energy = moments, energy
            else:
                scale_energy = energy_from_moments(scale_moments, stiffness_a, stiffness_b,
                                                   factor)
            slope = energy_scale_slope_from_moments(scale_moments, stiffness_a, stiffness_b,
                                                    factor)
            slope_total = slope if slope_total is None else slope_total + slope
            scale_total = scale_energy if scale_total is None else scale_total + scale_energy
            if profile.depth_sd > 0:
                stations = None if profile.stations is None else np.asarray(profile.stations)
                _, variance = crush_energy_moments_under_depth_error(
                    np.asarray(profile.depths), profile.width, stiffness_a, stiffness_b,
                    profile.depth_sd, stations, factor)
                with np.errstate(divide="ignore", invalid="ignore"):
                    out[f"crush_energy_relative_sd_{i}"] = np.broadcast_to(
                        np.sqrt(variance) / energy, (n,))
                variance_total = variance if variance_total is None else \
                    variance_total + variance
        if total is not None:
            with np.errstate(divide="ignore", invalid="ignore"):
                out["crush_energy_total_log_slope"] = np.broadcast_to(slope_total / scale_total,
                                                                      (n,))
        if variance_total is not None:
            with np.errstate(divide="ignore", invalid="ignore"):
                out["crush_energy_total_relative_sd"] = np.broadcast_to(
                    np.sqrt(variance_total) / total, (n,))
        return total

    def _runout(self, values, pose, separation, out, n):
        """Run-out of both vehicles from the impact pose (taken as the separation pose), in
        one kernel call."""
        starts = {1: (pose.position_1, pose.heading_1), 2: (pose.position_2, pose.heading_2)}
        runs = []
        for i, vehicle in zip((1, 2), self.case.vehicles, strict=True):
            position, heading = starts[i]
            velocity, yaw_rate = separation[i]
            conditions = runout_conditions(vehicle.runout, values, i, n)
            start_pose = np.column_stack([position, np.broadcast_to(heading, (n,))])
            runs.append((vehicle.vehicle, start_pose, velocity, yaw_rate, conditions))
        reached_all = np.ones(n, dtype=bool)
        for i, run, result in zip((1, 2), runs, simulate_runouts(runs), strict=True):
            rest = result.rest_pose
            out[f"rest_x_{i}"], out[f"rest_y_{i}"], out[f"rest_heading_{i}"] = rest.T
            out[f"runout_start_x_{i}"], out[f"runout_start_y_{i}"] = run[1][:, :2].T
            out[f"runout_start_heading_{i}"] = run[1][:, 2]
            out[f"runout_time_{i}"] = result.time_to_rest
            reached_all &= result.reached_rest
        return reached_all

    @staticmethod
    def _predict_item(item, out) -> np.ndarray:
        i = item.vehicle
        kind = item.kind
        if kind == "rest_pose":
            return np.column_stack([out[f"rest_x_{i}"], out[f"rest_y_{i}"],
                                    out[f"rest_heading_{i}"]])
        if kind == "rest_obstacle":
            return obstacle_stop(np.column_stack([out[f"runout_start_x_{i}"],
                                                  out[f"runout_start_y_{i}"]]),
                                 np.column_stack([out[f"rest_x_{i}"], out[f"rest_y_{i}"]]),
                                 np.asarray(item.value, dtype=float))
        if kind == "departure_direction":
            return out[f"departure_angle_{i}"][:, None]
        if kind == "separation_velocity":
            return np.column_stack([out[f"separation_vx_{i}"], out[f"separation_vy_{i}"],
                                    out[f"separation_yaw_rate_{i}"]])
        if kind == "energy_loss":
            return out["energy_loss"][:, None]
        if kind == "crush_energy":
            return out["energy_loss"][:, None]
        if kind == "delta_v":
            if len(item.value) == 1:
                return out[f"delta_v_{i}"][:, None]
            return np.column_stack([out[f"delta_v_{i}_longitudinal"],
                                    out[f"delta_v_{i}_lateral"]])
        if kind == "speed":
            return out[f"speed_{i}"][:, None]
        raise ValueError(f"unknown evidence kind {kind!r}")
