"""On which whole turn each vehicle reaches its measured rest heading.

A scene gives a rest heading modulo 360 degrees, and the likelihood compares it wrapped
(``crashfit.physics.frames.wrap_angle``), so a posterior can reach the measured heading after
one spin more or one less: separate modes of the rest posterior, which no least-squares start
need find. A draw's turn is the k in

    psi_model - psi_measured = wrap(psi_model - psi_measured) + 2 pi k,

k = floor((psi_model - psi_measured + pi) / (2 pi)), the same rule as the residual's wrap:
k = 0 is the turn nearest the measured heading's reading, k = +1 one more counter-clockwise
turn, k = -1 one more clockwise turn (k counts from the measured heading's reading, so which
turn is 0 depends on how the heading was written; the rotation of each turn's draws, from the
start of the run-out to rest, does not). The share of the draws on each turn is the posterior
mass of that mode.
"""

from __future__ import annotations

import numpy as np

__all__ = ["heading_turns", "turn_shares", "turn_warnings", "SHARE_TO_WARN"]

#: a second turn holding at least this share of the draws is reported as a warning
SHARE_TO_WARN = 0.05


def heading_turns(predicted, measured: float) -> np.ndarray:
    """Whole turns k (int, per draw) between predicted rest headings (rad, unwrapped, as the
    run-out turns them) and the measured one."""
    difference = np.asarray(predicted, dtype=float) - float(measured)
    return np.floor((difference + np.pi) / (2.0 * np.pi)).astype(int)


def turn_shares(evidence, predictions: dict) -> dict[str, list[dict]]:
    """For each rest item with a measured heading, keyed by its name (e.g. ``rest_1``): one
    entry per turn the feasible draws reach, largest share first, with the turn k, its share
    of the draws and the median rotation (deg) of its draws from the start of the run-out to
    rest. ``predictions`` are the forward model's on the posterior draws."""
    feasible = np.asarray(predictions["feasible"], dtype=bool)
    out = {}
    for item in evidence:
        if item.kind != "rest_pose" or len(item.value) < 3 or np.isnan(item.value[2]):
            continue
        predicted = np.reshape(predictions[item.name], (feasible.size, -1))[feasible, 2]
        if not predicted.size:
            continue
        rotation = predicted - np.asarray(
            predictions[f"runout_start_heading_{item.vehicle}"], dtype=float)[feasible]
        turns = heading_turns(predicted, item.value[2])
        entries = [{"turn": int(k), "share": float(np.mean(turns == k)),
                    "rotation_deg": float(np.degrees(np.median(rotation[turns == k])))}
                   for k in np.unique(turns)]
        out[item.name] = sorted(entries, key=lambda entry: -entry["share"])
    return out


def turn_warnings(shares: dict[str, list[dict]], threshold: float = SHARE_TO_WARN) -> list[str]:
    """A plain-words warning for each rest item whose draws reach its heading on more than one
    turn, each holding at least ``threshold`` of them."""
    warnings = []
    for name, entries in shares.items():
        held = [entry for entry in entries if entry["share"] >= threshold]
        if len(held) > 1:
            parts = ", ".join(f"turning {entry['rotation_deg']:.0f} deg in {entry['share']:.0%}"
                              for entry in held)
            warnings.append(f"{name}: the rest heading is reached on several turns ({parts} of "
                            f"the draws, from the start of the run-out to rest): a rest "
                            f"heading is known only modulo 360 deg, so these are separate "
                            f"modes; the intervals span them")
    return warnings
