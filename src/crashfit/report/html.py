"""The uncertainty report: one self-contained HTML file rendered from a saved Result.

Rendered through Jinja2 with autoescaping (case names, labels and sources are user text).
Figures are embedded as base64 PNG, the stylesheet is inline, and nothing is fetched from a
network, so the file opens anywhere and prints to PDF from a browser.
"""

from __future__ import annotations

import base64
import io
import json
import math
import os
import shlex
from pathlib import Path

from crashfit import quantities
from crashfit.errors import visible_controls
from crashfit.inference.result import Result, add_to_manifest, atomic_write_text
from crashfit.physics.frames import clock_direction
from crashfit.report import figures as figure_module
from crashfit.report.tables import (
    baseline_rows,
    collision_types,
    derived_rows,
    discrepancy_share,
    display_of,
    evidence_rows,
    parameter_rows,
    recentre_degrees,
    result_attrs,
    result_summary,
)

__all__ = ["write_report", "render_report", "report_context", "render_figures", "report_units",
           "format_number", "fixed", "CAPTIONS"]

TEMPLATE = "report.html"

#: Figure captions (plain text, escaped by the template).
CAPTIONS = {
    "evidence": "Residual of every evidence component in sd units. Dot: posterior-predictive "
                "mean; band: 90 % of the per-draw residuals; cross: least-squares best fit. "
                "Green: within 2 sd.",
    "delta_v": "Posterior of each vehicle's delta-V (histogram, median and 90 % HDI) with, on "
               "the same axes: Ishikawa's Eq. 8 bounds (energy and restitution only), the Eq. 9 "
               "energy-only estimate, the CRASH3 damage-only delta-V, the convex momentum bounds "
               "(an arrow to the edge means no finite upper bound), 360-degree momentum and the "
               "measured value of the staged test when the case has one. Top axis: m/s.",
    "impact": "Left: PDOF of both vehicles on a clock face in each vehicle's own frame. Middle: "
              "posterior draws of E_L/E_L,max against GIR, coloured by collision type (the "
              "paper's Fig. 5). Right: posterior probability of each collision type.",
    "scene": "Top view in the case's global frame. Left: both vehicles at impact (best fit) "
             "with the impact centre C and the normal n from vehicle 1 into vehicle 2. Right: "
             "run-out paths and predicted rest outlines (bold: best fit; faint: posterior "
             "draws) and, where the case has rest evidence, the measured rest poses with their "
             "95 % position region and a ±2 sd heading wedge.",
    "impulse": "Impulse plane in the impact frame (P on vehicle 1). Bold: the Eq. 7 conic at "
               "the posterior medians; dashed: the standardised conic (e_n = e_t = 0) at the "
               "same energy loss; faint: conics of posterior draws; grey: posterior impulses; "
               "arrow: the posterior-median impulse. In the style of Ishikawa's Fig. 9.",
    "corner": "Pairwise posterior of the unknowns in display units; diagonal: marginals. Black "
              "lines: measured values from the case's [truth] table.",
    "trace": "Trace of every unknown per chain (left) and rank histograms (right): ranks of "
             "all draws pooled and counted per chain. Well-mixed chains give flat histograms "
             "inside the green band expected for uniform ranks.",
}
#: resolution of the embedded figures (dots per inch)
FIGURE_DPI = 130


def format_number(value, digits: int = 3) -> str:
    """A number with ``digits`` significant figures for a table; ``-`` for None or NaN."""
    if value is None:
        return "–"
    if isinstance(value, int) and not isinstance(value, bool):
        return f"{value:,d}".replace(",", "\u2009").replace("-", "−")
    try:
        value = float(value)
    except (TypeError, ValueError):
        return str(value)
    if math.isnan(value):
        return "–"
    if math.isinf(value):
        return "∞" if value > 0 else "−∞"
    if value == 0:
        return "0"
    magnitude = math.floor(math.log10(abs(value)))
    if magnitude >= 6 or magnitude < -3:
        return f"{value:.{digits - 1}e}".replace("-", "−")
    decimals = max(digits - 1 - magnitude, 0)
    return f"{value:,.{decimals}f}".replace(",", "\u2009").replace("-", "−")


def fixed(value, decimals: int = 3) -> str:
    """A number with a fixed count of decimals (thin-space thousands); ``-`` for None/NaN."""
    if value is None:
        return "–"
    value = float(value)
    if math.isnan(value):
        return "–"
    if math.isinf(value):
        return "∞" if value > 0 else "−∞"
    text = f"{value:,.{int(decimals)}f}".replace(",", "\u2009")
    if float(text.replace("\u2009", "")) == 0:
        text = text.lstrip("-")
    return text.replace("-", "−")


def _png(figure) -> str:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=FIGURE_DPI, facecolor="white")
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def render_figures(result, units: str = "si") -> list[dict]:
    """Every report figure as ``{key, title, png (base64) | error}``, in system ``units``.

    A figure that cannot be drawn is reported in the page with its error, never dropped
    silently.
    """
    out = []
    for key, title, function in figure_module.FIGURES:
        entry = {"key": key, "title": title, "png": None, "error": None}
        try:
            entry["png"] = _png(function(result, units=units))
        except Exception as error:  # noqa: BLE001 - shown in the report, not swallowed
            entry["error"] = f"{type(error).__name__}: {error}"
        out.append(entry)
    return out


def _reproduce_command(attrs: dict) -> str:
    settings = attrs.get("settings", {}) or {}
    words = ["crashfit", "fit", str(attrs.get("case_path", "CASE.toml"))]
    if settings.get("scenario"):
        words += ["--scenario", str(settings["scenario"])]
    words += ["--method", str(attrs.get("method", settings.get("method", "mcmc")))]
    words += ["--seed", str(attrs.get("seed", settings.get("seed", 0)))]
    if settings.get("walkers") and attrs.get("method") == "mcmc":
        words += ["--walkers", str(settings["walkers"])]
    if settings.get("max_steps") and attrs.get("method") == "mcmc":
        words += ["--steps", str(settings["max_steps"])]
    if settings.get("robust"):
        words.append("--robust")
    return " ".join(shlex.quote(w) for w in words)


def _headline(result, summary: dict, attrs: dict, units: str = "si") -> list[dict]:
    """The key numbers of the front page: medians and 90 % HDIs."""
    items = []

    def add(name, title, extra=""):
        s = summary.get(name)
        if s is None:
            return
        if name.startswith("pdof_"):
            s = recentre_degrees(s)
        _, unit, factor = display_of(name, units=units)
        items.append({"title": title, "value": s["q50"] * factor, "low": s["hdi90_low"] * factor,
                      "high": s["hdi90_high"] * factor, "unit": unit, "extra": extra})

    for i in (1, 2):
        model = summary.get(f"delta_v_{i}")
        real = summary.get(f"delta_v_{i}_with_discrepancy")
        if model is None:
            continue
        extra = f"{format_number(model['q50'])} m/s"
        if real is None:
            add(f"delta_v_{i}", f"ΔV vehicle {i}", extra)
            continue
        share = discrepancy_share(model, real)
        _, unit, factor = display_of(f"delta_v_{i}", units=units)
        items.append({
            "title": f"ΔV vehicle {i}", "value": model["q50"] * factor,
            "low": real["hdi90_low"] * factor, "high": real["hdi90_high"] * factor,
            "unit": unit,
            "extra": (f"{extra}; model alone {format_number(model['hdi90_low'] * factor)} to "
                      f"{format_number(model['hdi90_high'] * factor)}: model discrepancy is "
                      f"{share:.0%} of the interval")})
    for i in (1, 2):
        add(f"speed_{i}", f"impact speed vehicle {i}")
    for i in (1, 2):
        s = summary.get(f"pdof_{i}")
        if s is not None:
            add(f"pdof_{i}", f"PDOF vehicle {i}", f"{clock_direction(s['q50'])} o'clock")
    add("energy_ratio", "E_L / E_L,max")
    add("gir", "GIR")
    return items


def report_units(units: str = "si") -> dict:
    """The report's units of each dimension in system ``units`` ("si" or "us"), for the
    template: ``{dimension: Unit}`` from the quantity registry."""
    return {name: dimension.unit(units, report=True)
            for name, dimension in quantities.DIMENSIONS.items()}


def report_context(result, units: str = "si") -> dict:
    """Everything the template shows, computed from the Result alone, in the units of system
    ``units`` ("si": km/h, kJ, N/cm; "us": mph, ft lbf, lbf/in)."""
    attrs = result_attrs(result)
    summary = result_summary(result)
    settings = attrs.get("settings", {}) or {}
    conic = None
    try:
        conic = figure_module.impulse_conic_at_median(result)
    except Exception as error:  # noqa: BLE001 - shown in the report
        conic = {"error": f"{type(error).__name__}: {error}"}
    types = collision_types(result)
    likely = max(types, key=lambda t: t["probability"]) if types else None
    diagnostics = attrs.get("diagnostics", {}) or {}
    sampler_rows = []
    for key, label in (("sampler", "sampler"), ("moves", "moves"),
                       ("walkers", "walkers (chains)"),
                       ("steps", "steps run"), ("burn_in", "burn-in discarded"),
                       ("thin", "thinning"), ("converged_50_tau",
                                          "chain longer than 50 autocorrelation times"),
                       ("acceptance_mean", "mean acceptance"),
                       ("acceptance_min", "lowest walker acceptance"),
                       ("forward_evaluations", "forward-model evaluations"),
                       ("draws", "draws")):
        if key in settings:
            sampler_rows.append((label, settings[key]))
    if "autocorrelation" in settings:
        sampler_rows.append(("integrated autocorrelation times (steps)",
                             ", ".join(format_number(v) for v in settings["autocorrelation"])))
    proposal = settings.get("proposal") or {}
    if proposal:  # the batch sampler's independence proposal
        share = 100 * proposal["importance_ess_share"]
        sampler_rows.append(("independence proposal: importance ESS of its draws",
                             f"{format_number(proposal['importance_ess'])} of "
                             f"{proposal['draws']} ({share:.2f} %)"))
        sampler_rows.append(("independence proposal: Pareto k (below 0.7 is reliable)",
                             proposal["pareto_k"]))
    if "feasible_fraction" in diagnostics:
        sampler_rows.append(("share of posterior draws that are physically feasible",
                             diagnostics["feasible_fraction"]))
    if "max_abs_residual_sd" in diagnostics:
        sampler_rows.append(("largest best-fit residual (sd)",
                             diagnostics["max_abs_residual_sd"]))
    for name, entries in (diagnostics.get("rest_turns") or {}).items():
        sampler_rows.append((f"{name}: rotation from the start of the run-out to rest, per "
                             f"turn on which the draws reach the measured heading",
                             ", ".join(f"{entry['rotation_deg']:.0f} deg: "
                                       f"{100 * entry['share']:.1f} %" for entry in entries)))
    posterior = result.idata.posterior
    first = attrs.get("parameters", [None])[0]
    chains = int(posterior.sizes.get("chain", 0))
    draws = int(posterior.sizes.get("draw", 0))
    published = attrs.get("published", {}) or {}
    return {
        "title": attrs.get("case_name") or "crashfit result",
        "attrs": attrs,
        "case_name": attrs.get("case_name", ""),
        "case_source": attrs.get("case_source", ""),
        "case_path": attrs.get("case_path", ""),
        "case_text": attrs.get("case_text", ""),
        "assumptions": attrs.get("assumptions", []) or [],
        "truth": attrs.get("truth", {}) or {},
        "published": sorted(published.items()),
        "vehicles": (attrs.get("scene") or {}).get("vehicles", []),
        "headline": _headline(result, summary, attrs, units),
        "evidence": evidence_rows(result, units),
        "parameters": parameter_rows(result, units),
        "derived": derived_rows(result, units),
        "baselines": baseline_rows(result),
        "baseline_assumptions": (attrs.get("baselines") or {}).get("assumptions", []),
        "convex": attrs.get("convex", {}) or {},
        "collision_types": types,
        "likely_type": likely,
        "conic": conic,
        "warnings": diagnostics.get("warnings", []) or [],
        "sampler_rows": sampler_rows,
        "method": attrs.get("method", ""),
        "chains": chains,
        "draws": draws,
        "has_parameters": first is not None,
        "settings_json": json.dumps(settings, indent=1, sort_keys=True, default=str),
        "reproduce": _reproduce_command(attrs),
        "lsq_modes": (attrs.get("lsq") or {}).get("modes", []),
        "units": report_units(units),
        "unit_system": units,
    }


def _environment():
    from jinja2 import Environment, PackageLoader, StrictUndefined, select_autoescape

    environment = Environment(loader=PackageLoader("crashfit.report", "templates"),
                              autoescape=select_autoescape(("html",), default=True),
                              undefined=StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    environment.filters["num"] = format_number
    environment.filters["fixed"] = fixed
    environment.filters["pct"] = lambda v: "–" if v is None else f"{100 * float(v):.0f} %"
    return environment


def render_report(result, units: str = "si") -> str:
    """The report as an HTML string, in the units of system ``units`` ("si" or "us"); bidi
    formatting characters from the case (labels, unit strings, the case text) are shown as
    [U+202E] rather than reordering the page."""
    context = report_context(result, units)
    context["figures"] = render_figures(result, units)
    context["captions"] = CAPTIONS
    return visible_controls(_environment().get_template(TEMPLATE).render(**context))


def write_report(result, path, units: str = "si") -> Path:
    """Render ``result`` (a Result or a path to ``result.nc``) to ``path`` in the units of
    system ``units`` ("si" or "us"); returns the path.

    A ``report.html`` beside the result it shows is recorded in that folder's manifest.
    """
    if not isinstance(result, Result):
        result = Result.load(result)
    path = Path(path)
    atomic_write_text(path, render_report(result, units))
    umask = os.umask(0)
    os.umask(umask)
    path.chmod(0o666 & ~umask)  # a report is for reading: not the temporary file's 0600
    if path.name == "report.html":
        add_to_manifest(path.parent, path.name, result.run_id)
    return path
