"""Benchmark: where the compiled run-out kernel's explicit steps go, traced step by step.

The compiled kernel's explicit phase (Dormand-Prince 5(4) above ``SWITCH_SPEED``, its error
norm at ``EXPLICIT_TOLERANCE_FACTOR`` of the tolerance, its PI step control) is re-run here in
numpy on the same derivative (``numpy_kernel.derivatives``), vectorised over trajectories,
recording every attempt: time, step size, acceptance, speed, yaw rate, which term of the error
norm was the largest, and the state of each free-rolling wheel (its slip angle against the
band of its rolling-resistance reversal, lambda, and against its cornering band, kappa). The
kernel's own tallies of the same trajectories are printed beside it, to show that the mirror
takes the kernel's steps. Nothing here runs in the kernel's hot path.

States: the run-outs (both cars) of the RICSAC 6 and 10 rest posteriors at draws around their
least-squares modes and at prior draws (as ``bench_runout_cost.py`` builds them), and the
benchmark's RF-locked scenario.

    python benchmarks/runout_step_trace.py [--n 300] [--sets ricsac-06,ricsac-10,rolling]
                                           [--tolerance-factor F] [--cornering-scale S]
                                           [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_runout import SCENARIOS, VEHICLE, separation_states  # noqa: E402
from bench_runout_cost import CASES, posterior_runs, tallies  # noqa: E402

from crashfit.physics import tires  # noqa: E402
from crashfit.physics.runout import numpy_kernel, simulate  # noqa: E402
from crashfit.physics.runout.control import (  # noqa: E402
    CORNERING_TOLERANCE_SCALE,
    rest_measure,
)
from crashfit.physics.runout.dynamics import body_velocity, contact_slip  # noqa: E402
from crashfit.physics.runout.model import prepare  # noqa: E402
from crashfit.physics.runout.tableaux import DP_A, DP_E  # noqa: E402

#: The error norm's four terms, in the order of ``control.error_norm``.
TERMS = ("position", "heading x distance", "velocity x duration", "yaw rate x distance/4")


def error_terms(e, speed, inv_decel):
    """The four terms of ``control.error_norm`` (4, n) for the error components e (6, n)."""
    duration = speed * inv_decel
    distance = np.maximum(0.5 * speed * duration, 1.0)
    duration = np.maximum(duration, 0.25)
    return np.stack([np.hypot(e[4], e[5]), distance * np.abs(e[3]),
                     duration * np.hypot(e[0], e[1]), 0.25 * distance * np.abs(e[2])])


def wheel_slips(y, wheels, sample):
    """Each free-rolling wheel's slip in its own frame (v_l, v_s), (rolling wheels, n)."""
    c, s = np.cos(y[3]), np.sin(y[3])
    u, v = body_velocity(y[0], y[1], c, s)
    wx, wy = contact_slip(u[None, :], v[None, :], y[2][None, :], wheels.a_rolling,
                          wheels.b_rolling)
    return tires.to_wheel_frame(wx, wy, sample["cos_steer"], sample["sin_steer"])


def subset(sample, keep):
    return {key: (arr[:, keep] if arr.shape[-1] > 1 else arr) for key, arr in sample.items()}


def trace_explicit(model, y0, tol, max_step=simulate.DEFAULT_MAX_STEP,
                   switch_speed=simulate.SWITCH_SPEED,
                   factor=simulate.EXPLICIT_TOLERANCE_FACTOR, max_steps=4000,
                   rolling_scale=CORNERING_TOLERANCE_SCALE):
    """Every explicit attempt of the trajectories y0 (8, n) under ``model``, as the compiled
    kernel takes them: a dict of 1-D arrays, one entry per attempt, and (``"y"``) the states
    at the switch to the Rosenbrock scheme. ``rolling_scale`` multiplies the tolerance of the
    steps that start with every free-rolling wheel in its cornering range, as
    ``control.CORNERING_TOLERANCE_SCALE`` does in the kernel (1 traces the kernel without it).
    """
    wheels, sample_all = numpy_kernel.wheel_groups(model)
    n = y0.shape[1]
    y = y0.copy()
    t = np.zeros(n)
    h = np.full(n, min(0.02, max_step))
    log_previous = np.zeros(n)
    steps = np.zeros(n, dtype=np.int64)
    last_flip = np.full(n, -np.inf)  # end of the last accepted step with a slip reversal
    rest_speed, rest_yaw = 0.01, 0.01
    inv_tol = 1.0 / (tol * factor)
    records = []
    active = np.flatnonzero(np.hypot(y[0], y[1]) > switch_speed)
    while active.size:
        ya = y[:, active]
        ha = h[active]
        sample = subset(sample_all, active)
        k = np.empty((7,) + ya.shape)
        deriv, jac = numpy_kernel.derivatives(ya, wheels, sample, jac=True)
        k[0] = np.array(deriv)
        # the velocity Jacobian's spectral radius: h times it against Dormand-Prince's
        # stability interval on the negative real axis (about 3.3)
        jm = np.moveaxis(np.array(jac).reshape(3, 3, -1), -1, 0)
        radius = np.abs(np.linalg.eigvals(jm)).max(axis=1)
        for st in range(1, 7):
            point = ya + ha * np.tensordot(DP_A[st, :st], k[:st], axes=1)
            k[st] = np.array(numpy_kernel.derivatives(point, wheels, sample)[0])
        y_new = point
        e = ha * np.tensordot(DP_E, k, axes=1)[:6]
        speed = np.hypot(ya[0], ya[1])
        terms = error_terms(e, speed, sample["inv_decel"][0])
        ratio = terms.max(axis=0) * inv_tol
        accept = ratio <= 1.0
        pending_scale = rolling_scale != 1.0
        g1 = rest_measure(y_new[0], y_new[1], y_new[2], 1 / rest_speed, 1 / rest_yaw)
        v_l, v_s = wheel_slips(ya, wheels, sample)
        v_l1, v_s1 = wheel_slips(y_new, wheels, sample)
        lam = np.sqrt(sample["lambda2"])
        kap = np.sqrt(sample["kappa2"])
        # slip angle's distance from 90 deg over lambda (the rolling-resistance reversal band),
        # and |tan alpha| over kappa (below 1: the side force in its linear, cornering range)
        reversal = np.abs(v_l) / np.maximum(lam * np.abs(v_s), 1e-300)
        cornering = np.abs(v_s) / np.maximum(kap * np.abs(v_l), 1e-300)
        if pending_scale and cornering.size:
            ratio = np.where(cornering.max(axis=0) < 1.0, ratio / rolling_scale, ratio)
            accept = ratio <= 1.0
        records.append({
            "id": active.copy(), "t": t[active].copy(), "h": ha.copy(), "accept": accept,
            "ratio": ratio, "speed": speed, "yaw_rate": np.abs(ya[2]),
            "h_radius": ha * radius, "since_flip": t[active] - last_flip[active],
            "term": terms.argmax(axis=0),
            "reversal_min": reversal.min(axis=0) if reversal.size else np.full(speed.size,
                                                                               np.inf),
            "cornering_max": cornering.max(axis=0) if cornering.size else np.zeros(speed.size),
            "cornering_min": cornering.min(axis=0) if cornering.size else np.zeros(speed.size),
            "long_flip": (np.sign(v_l) != np.sign(v_l1)).any(axis=0) if v_l.size
            else np.zeros(speed.size, bool),
            "side_flip": (np.sign(v_s) != np.sign(v_s1)).any(axis=0) if v_s.size
            else np.zeros(speed.size, bool),
            "slip_min": np.min(np.hypot(*contact_slip(*body_velocity(
                ya[0], ya[1], np.cos(ya[3]), np.sin(ya[3])), ya[2], model.a[:, None],
                model.b[:, None])), axis=0) / model.eps,
        })
        # the kernel's control (compiled_kernel / lane_steps.next_step)
        finite = np.isfinite(ratio)
        log_ratio = np.log(np.maximum(ratio, 1e-10))
        grow = np.clip(0.9 * np.exp((-0.7 * log_ratio + 0.4 * log_previous[active]) / 5.0),
                       0.2, 4.0)
        with np.errstate(divide="ignore", over="ignore"):
            shrink = np.maximum(0.9 * ratio ** (-1.0 / 5.0), 0.2)
        new_h = np.where(accept, grow, shrink)
        new_h = np.where(finite, new_h, 0.2) * ha
        at_rest = accept & (g1 <= 0.0)
        take = accept & ~at_rest
        flipped = take & records[-1]["long_flip"]
        last_flip[active[flipped]] = t[active[flipped]] + ha[flipped]
        y[:, active[take]] = y_new[:, take]
        t[active[take]] += ha[take]
        log_previous[active[take]] = np.maximum(log_ratio[take], np.log(1e-4))
        h[active] = np.minimum(np.where(at_rest, 0.5 * ha, new_h), max_step)
        steps[active] += 1
        moving = (np.hypot(y[0, active], y[1, active]) > switch_speed) & (
            steps[active] < max_steps)
        active = active[moving]
    out = {key: np.concatenate([r[key] for r in records]) for key in records[0]}
    out["t_switch"] = t
    out["y"] = y
    return out


def runs_for(name, n):
    if name in CASES:
        sets = []
        for around in (True, False):
            runs, kept = posterior_runs(CASES[name], n, around)
            label = f"{name} rest, {'around the modes' if around else 'prior draws'}"
            sets.append((label, runs))
        return sets
    if name == "rolling":
        pose, velocity, yaw = separation_states(n)
        return [("RF locked, others rolling (bench_runout)",
                 [(VEHICLE, pose, velocity, yaw, SCENARIOS["RF locked, others rolling"])])]
    raise SystemExit(f"--sets: unknown {name}")


def share(mask, weights=None):
    weights = np.ones(mask.shape) if weights is None else weights
    return weights[mask].sum() / max(weights.sum(), 1e-300)


def summarise(label, traces, kernel_counts, n_traj):
    """Print the step distribution of one set; return its figures."""
    tr = {key: np.concatenate([t[key] for t in traces]) for key in traces[0]
          if key not in ("t_switch", "y")}
    acc = tr["accept"]
    n_att = acc.size
    figures = {"trajectories": n_traj, "attempts": n_att / n_traj,
               "accepted": acc.sum() / n_traj, "rejected": (~acc).sum() / n_traj,
               "kernel_accepted": float(kernel_counts[:, 0].mean()),
               "kernel_rejected": float(kernel_counts[:, 1].mean())}
    print(f"\n{label}: {n_traj} trajectories; explicit attempts a trajectory "
          f"{figures['attempts']:.0f} ({figures['accepted']:.0f} accepted, "
          f"{figures['rejected']:.1f} rejected); the kernel's own tallies: "
          f"{figures['kernel_accepted']:.0f} accepted, {figures['kernel_rejected']:.1f} "
          "rejected")
    h = tr["h"]
    print("  accepted step size (ms): median "
          f"{np.median(h[acc]) * 1e3:.2f}, 10/90 % {np.percentile(h[acc], 10) * 1e3:.2f} / "
          f"{np.percentile(h[acc], 90) * 1e3:.2f}; explicit time a trajectory "
          f"{h[acc].sum() / n_traj:.2f} s")
    # which term of the error norm limits the step (the largest), by attempts
    term_share = [share(tr["term"] == j) for j in range(4)]
    figures["term_share"] = term_share
    print("  largest error-norm term, share of attempts: " + ", ".join(
        f"{name} {s:.1%}" for name, s in zip(TERMS, term_share, strict=True)))
    # by speed
    print("  by speed (m/s): share of accepted steps, median step (ms), rejected share")
    edges = [2, 4, 8, 12, 16, 20, 30, 60]
    speed_rows = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        inside = (tr["speed"] >= lo) & (tr["speed"] < hi)
        if not inside.any():
            continue
        a = inside & acc
        row = (lo, hi, share(a, acc.astype(float)), np.median(h[a]) * 1e3 if a.any() else 0,
               share(inside & ~acc, inside.astype(float)))
        speed_rows.append(row)
        print(f"    {lo:4.0f}-{hi:<4.0f} {row[2]:6.1%}  {row[3]:7.2f}  {row[4]:6.1%}")
    figures["by_speed"] = speed_rows
    # by phase of the free-rolling wheels
    cm = tr["cornering_max"]
    cmin = tr["cornering_min"]
    phases = {
        "all rolling wheels in their cornering range (|tan a| < kappa)": cm < 1.0,
        "some in, some sliding": (cmin < 1.0) & (cm >= 1.0),
        "all rolling wheels sliding (|tan a| >= kappa)": cmin >= 1.0,
    }
    print("  by phase: share of accepted steps, of explicit time, median step (ms), "
          "rejected share")
    figures["by_phase"] = {}
    for name, mask in phases.items():
        a = mask & acc
        row = (share(a, acc.astype(float)), share(a, np.where(acc, h, 0.0)),
               np.median(h[a]) * 1e3 if a.any() else 0.0,
               share(mask & ~acc, mask.astype(float)) if mask.any() else 0.0)
        figures["by_phase"][name] = row
        print(f"    {name:<64s} {row[0]:6.1%} {row[1]:6.1%} {row[2]:7.2f} {row[3]:6.1%}")
    # events within a step: a rolling wheel's longitudinal slip reversing (slip angle crossing
    # 90 deg, the rolling-resistance reversal), or its side slip reversing (crossing 0)
    rev = tr["reversal_min"]
    events = {
        "within 3 lambda of 90 deg slip angle (rolling-resistance reversal band)": rev < 3.0,
        "a longitudinal slip reversal inside the step": tr["long_flip"],
        "a side slip reversal inside the step": tr["side_flip"],
        "a contact within 10 eps of zero slip (instantaneous centre)": tr["slip_min"] < 10.0,
    }
    print("  steps at events: share of accepted steps, of explicit time, median step (ms), "
          "rejected share")
    figures["events"] = {}
    for name, mask in events.items():
        a = mask & acc
        row = (share(a, acc.astype(float)), share(a, np.where(acc, h, 0.0)),
               np.median(h[a]) * 1e3 if a.any() else 0.0,
               share(mask & ~acc, mask.astype(float)) if mask.any() else 0.0)
        figures["events"][name] = row
        print(f"    {name:<72s} {row[0]:6.1%} {row[1]:6.1%} {row[2]:7.2f} {row[3]:6.1%}")
    since = tr["since_flip"]
    print("  after a longitudinal slip reversal (time since the step that held it): share of "
          "attempts, of accepted steps, rejected share")
    figures["after_reversal"] = {}
    for lo, hi in ((0, 0.01), (0.01, 0.05), (0.05, 0.2), (0.2, np.inf)):
        inside = (since >= lo) & (since < hi)
        row = (share(inside), share(inside & acc, acc.astype(float)),
               share(inside & ~acc, inside.astype(float)) if inside.any() else 0.0)
        figures["after_reversal"][f"{lo}-{hi}"] = row
        print(f"    {lo * 1e3:5.0f}-{hi * 1e3:<6.0f} ms {row[0]:6.1%} {row[1]:6.1%} {row[2]:6.1%}")
    never = ~np.isfinite(since)
    print(f"    no reversal yet: {share(never):.1%} of attempts")
    hr = tr["h_radius"]
    print("  h x spectral radius of the velocity Jacobian (Dormand-Prince is stable to about "
          "3.3 on the negative real axis): share of accepted steps")
    figures["h_radius"] = {}
    for lo, hi in ((0, 0.5), (0.5, 1.5), (1.5, 2.5), (2.5, 3.5), (3.5, np.inf)):
        inside = (hr >= lo) & (hr < hi) & acc
        figures["h_radius"][f"{lo}-{hi}"] = share(inside, acc.astype(float))
        print(f"    {lo:3.1f}-{hi:<4.1f} {figures['h_radius'][f'{lo}-{hi}']:6.1%}  rejected "
              f"among attempts there "
              f"{share((hr >= lo) & (hr < hi) & ~acc, ((hr >= lo) & (hr < hi)).astype(float)):.1%}")
    # yaw rate
    print("  by yaw rate (rad/s): share of accepted steps, median step (ms)")
    yr_rows = []
    for lo, hi in ((0, 0.5), (0.5, 2), (2, 4), (4, 8), (8, 100)):
        inside = (tr["yaw_rate"] >= lo) & (tr["yaw_rate"] < hi) & acc
        if inside.any():
            yr_rows.append((lo, hi, share(inside, acc.astype(float)),
                            np.median(h[inside]) * 1e3))
            print(f"    {lo:4.1f}-{hi:<5.1f} {yr_rows[-1][2]:6.1%} {yr_rows[-1][3]:7.2f}")
    figures["by_yaw_rate"] = yr_rows
    # where along the trajectory: fraction of the explicit phase's duration
    t_end = np.concatenate([t["t_switch"] for t in traces])
    offsets = np.cumsum([0] + [t["t_switch"].size for t in traces[:-1]])
    ids = np.concatenate([t["id"] + off for t, off in zip(traces, offsets, strict=True)])
    frac = tr["t"] / np.maximum(t_end[ids], 1e-300)
    print("  along the explicit phase (tenths of its duration): share of accepted steps")
    hist = np.histogram(frac[acc], bins=10, range=(0, 1))[0] / max(acc.sum(), 1)
    figures["along"] = hist.tolist()
    print("    " + " ".join(f"{v:5.1%}" for v in hist))
    return figures


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=300)
    parser.add_argument("--sets", default="ricsac-06,ricsac-10,rolling")
    parser.add_argument("--tolerance", type=float, default=simulate.DEFAULT_TOLERANCE)
    parser.add_argument("--tolerance-factor", type=float,
                        default=simulate.EXPLICIT_TOLERANCE_FACTOR)
    parser.add_argument("--cornering-scale", type=float, default=CORNERING_TOLERANCE_SCALE,
                        help="the tolerance multiple of steps with every free-rolling wheel in "
                             "its cornering range (1: the kernel without it)")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    print(f"tolerance {args.tolerance:g} m, explicit factor {args.tolerance_factor:g}, "
          f"cornering scale {args.cornering_scale:g}, switch speed {simulate.SWITCH_SPEED:g} m/s")
    results = {}
    for name in args.sets.split(","):
        for label, runs in runs_for(name, args.n):
            traces = []
            n_traj = 0
            for vehicle, pose, velocity, yaw, conditions in runs:
                y0 = np.array(simulate._initial(pose, velocity, yaw))
                traces.append(trace_explicit(prepare(vehicle, conditions), y0, args.tolerance,
                                             factor=args.tolerance_factor,
                                             rolling_scale=args.cornering_scale))
                n_traj += pose.shape[0]
            _, _, counts, _ = tallies(runs)
            results[label] = summarise(label, traces, counts, n_traj)
    if args.json:
        Path(args.json).write_text(json.dumps(results, default=float))


if __name__ == "__main__":
    main()
