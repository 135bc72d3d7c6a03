"""``crashfit fit CASE``: infer the unknowns of a case and write result.nc and summary.json."""

from __future__ import annotations

import sys
from pathlib import Path

from crashfit import api
from crashfit.commands import _checks as checks
from crashfit.commands._common import add_units_option, print_json, table
from crashfit.quantities import lookup
from crashfit.report.html import write_report

HELP = "fit a case: convex start, least squares, then MCMC; writes DIR/result.nc, summary.json"

#: quantities shown in the summary table, in this order
HEADLINE = ("speed_1", "speed_2", "delta_v_1", "delta_v_2", "restitution_normal",
            "restitution_tangential", "normal_angle", "pdof_1", "pdof_2", "energy_loss",
            "energy_ratio", "gir")


def add_arguments(parser) -> None:
    parser.add_argument("case", help="case file (TOML)")
    add_fit_options(parser)
    add_units_option(parser)


def add_fit_options(parser) -> None:
    parser.add_argument("-o", "--output", default=None,
                        help="output folder (default: crashfit-out/<case file name>)")
    add_method_options(parser)
    add_sampler_option(parser)
    parser.add_argument("--json", action="store_true", help="print summary.json on stdout")


def add_sampler_option(parser) -> None:
    parser.add_argument("--sampler", choices=api.SAMPLERS, default=None,
                        help="MCMC sampler (default: de; de+tempering runs tempered "
                             "ensembles for posteriors with separate modes, such as a rest "
                             "heading reached on two turns; pmc+independence evaluates its "
                             "proposals in large batches; see docs/inference.md)")


def add_method_options(parser) -> None:
    """The options of how to fit, shared by ``fit`` and ``batch``."""
    parser.add_argument("--scenario", help="fit only the evidence of this named scenario")
    parser.add_argument("--method", choices=("lsq", "mcmc"), default="mcmc")
    parser.add_argument("--seed", type=checks.seed, default=0,
                        help=f"random seed, 0 to {checks.MAX_SEED}")
    parser.add_argument("--walkers", type=checks.walkers, default=None,
                        help="MCMC walkers: even, at least 4 and twice the unknowns "
                             "(default: max(32, 4 x unknowns))")
    parser.add_argument("--steps", type=checks.steps, default=20000,
                        help="MCMC step budget")
    parser.add_argument("--robust", action="store_true",
                        help="Student-t likelihood, robust to one bad measurement")
    parser.add_argument("--no-report", action="store_true", help="do not write report.html")


def print_summary(result, stream=None, units: str = "si") -> None:
    """The headline table to ``stream`` (default: the current ``sys.stdout``), in the units of
    system ``units`` (SI: m/s, J, angles in deg; "us": mph, ft lbf) from the quantity registry."""
    stream = sys.stdout if stream is None else stream
    summary = result.summary_dict()
    rows = []
    for name in HEADLINE:
        s = summary.get(name)
        if s is None:
            continue
        entry = lookup(name)
        shown = entry.unit(units) if entry is not None else None
        factor, unit = (shown.factor, shown.symbol) if shown is not None else (1.0, "")
        if s["mean"] is None or s["sd"] is None:  # no finite draws: summary.json says why
            rows.append((name, unit, "-", "-", "-", "-", "-"))
            continue
        rows.append((name, unit, f"{s['mean'] * factor:.4g}", f"{s['sd'] * factor:.3g}",
                     f"[{s['hdi90_low'] * factor:.4g}, {s['hdi90_high'] * factor:.4g}]",
                     "-" if s["r_hat"] is None else f"{s['r_hat']:.3f}",
                     "-" if s["ess_bulk"] is None else f"{s['ess_bulk']:.0f}"))
    print(table(rows, ("quantity", "unit", "mean", "sd", "90% HDI", "R-hat", "ESS bulk")),
          file=stream)
    for warning in result.attrs.get("diagnostics", {}).get("warnings", []):
        print(f"WARNING: {warning}", file=stream)


def run(args) -> int:
    output = Path(args.output or Path("crashfit-out") / Path(args.case).stem)
    with checks.writing_into(output):
        result = api.fit(args.case, scenario=args.scenario, method=args.method, seed=args.seed,
                         walkers=args.walkers, steps=args.steps, robust=args.robust,
                         sampler=args.sampler)
        nc, summary_path = result.save(output)
        report = None if args.no_report else write_report(result, output / "report.html",
                                                          units=args.units)
    stream = sys.stderr if args.json else sys.stdout
    print(f"{result.attrs['case_name']}: {args.method} fit in {result.attrs['wall_time']:.1f} s",
          file=stream)
    print_summary(result, stream, args.units)
    print(f"wrote {nc}, {summary_path}" + (f", {report}" if report else ""), file=stream)
    if args.json:
        import json

        print_json(json.loads(summary_path.read_text()))
    return 0
