"""The Result of a fit: an arviz InferenceData saved as netCDF, plus ``summary.json``.

Groups: ``posterior`` (parameters and derived quantities, dims chain x draw),
``posterior_predictive`` (every evidence item), ``observed_data``. Everything else a report
needs travels as JSON attributes of the posterior group: the case text and sha256, the crashfit
version, seed, settings, wall time, the least-squares fit, the convex bounds, the baselines,
the truth and the diagnostics. Files are written atomically (temporary file, then rename).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import uuid
import warnings
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pandas as pd

from crashfit.inference._arviz import arviz as az

__all__ = ["LOCK_FILE", "MANIFEST", "RESULT_FILES", "Result", "SUMMARY_QUANTILES",
           "SummaryTable", "add_to_manifest", "atomic_write_text", "commit_run", "json_ready",
           "mixed_run", "output_lock", "read_manifest"]

SUMMARY_QUANTILES = (0.05, 0.5, 0.95)
_FILE_MODE = 0o644  # results are documents to share: readable like any file the user writes
_JSON_ATTRS = ("settings", "lsq", "convex", "baselines", "truth", "published", "diagnostics",
               "parameters", "derived", "evidence", "scene", "assumptions", "labels")


#: files of one run in an output folder, and the manifest that ties them together
RESULT_FILES = ("result.nc", "summary.json", "report.html")
MANIFEST = "manifest.json"
LOCK_FILE = ".crashfit.lock"


@contextmanager
def output_lock(directory: str | os.PathLike, option: str = "-o"):
    """Hold an exclusive lock on ``directory`` (``DIR/.crashfit.lock``) while writing into it.

    The lock is released when the process ends, however it ends. A folder another run holds is
    refused with an InputError, so two runs never write one folder.
    """
    import fcntl

    from crashfit.errors import InputError

    path = Path(directory) / LOCK_FILE
    handle = open(path, "a+", encoding="utf-8")  # noqa: SIM115 - held for the whole run
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "unknown"
            raise InputError(f"{option} {directory}: another crashfit run (process {holder}) is "
                             f"writing into this folder; expected a folder no run is using"
                             ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        yield path
    finally:
        handle.close()


def new_run_id() -> str:
    """A fresh identifier that ties the files of one run together."""
    return uuid.uuid4().hex


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def commit_run(directory: Path, staged: dict[str, Path], run_id: str) -> None:
    """Move the staged files of one run into ``directory`` and write its manifest.

    The old manifest goes first and result files of the old run that this run does not
    replace are removed, so the folder never shows a manifest over a mixed set: a kill in
    between leaves files whose run ids disagree and no manifest, which ``crashfit report``
    refuses.
    """
    hashes = {name: file_sha256(path) for name, path in staged.items()}
    (directory / MANIFEST).unlink(missing_ok=True)
    for name in RESULT_FILES:
        if name not in staged:
            (directory / name).unlink(missing_ok=True)
    for name, path in staged.items():
        os.replace(path, directory / name)
    atomic_write_text(directory / MANIFEST, json.dumps(
        {"run_id": run_id, "files": hashes}, indent=2) + "\n")


def add_to_manifest(directory: Path, name: str, run_id: str | None) -> None:
    """Record ``directory/name`` (written after the commit, e.g. the report) in the manifest."""
    manifest = read_manifest(directory)
    if manifest is None or run_id is None or manifest.get("run_id") != run_id:
        return
    manifest["files"][name] = file_sha256(directory / name)
    atomic_write_text(directory / MANIFEST, json.dumps(manifest, indent=2) + "\n")


def read_manifest(directory: Path) -> dict | None:
    """The manifest of ``directory``, or None when there is none or it cannot be read."""
    try:
        manifest = json.loads((Path(directory) / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("files"), dict):
        return None
    return manifest


def mixed_run(path: Path, run_id: str | None) -> str | None:
    """Why the result file ``path`` does not belong with the files beside it, or None.

    Checks the folder's manifest (run id and sha256 of ``path``) and, without a manifest, the
    run id in ``summary.json``. Results saved before run ids existed pass.
    """
    path = Path(path)
    directory = path.parent
    manifest = read_manifest(directory)
    if manifest is not None:
        if run_id is not None and manifest.get("run_id") != run_id:
            return (f"it is from run {run_id}, but {directory / MANIFEST} is for run "
                    f"{manifest.get('run_id')}")
        expected = manifest["files"].get(path.name)
        if expected is not None and expected != file_sha256(path):
            return f"its sha256 differs from the one {directory / MANIFEST} records"
        return None
    if run_id is None:
        return None
    try:
        summary = json.loads((directory / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    other = summary.get("run_id") if isinstance(summary, dict) else None
    if other is not None and other != run_id:
        return (f"it is from run {run_id}, but {directory / 'summary.json'} is from run {other} "
                f"(an interrupted save)")
    return None


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
        os.chmod(tmp, _FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class SummaryTable(pd.DataFrame):
    """The table of :meth:`Result.summary`: a DataFrame whose ``str`` (what ``print`` shows)
    is the whole table, never elided."""

    @property
    def _constructor(self):
        return SummaryTable

    def __str__(self) -> str:
        return self.to_string()


class Result:
    """A saved or fresh fit. The report reads this object and nothing else."""

    def __init__(self, idata: az.InferenceData):
        self.idata = idata

    # -- construction -------------------------------------------------------------------
    @classmethod
    def build(cls, *, parameters: dict[str, np.ndarray], derived: dict[str, np.ndarray],
              predictive: dict[str, np.ndarray], observed: dict[str, np.ndarray],
              attrs: dict) -> Result:
        """Arrays are (chain, draw[, component]); attrs values may be dicts (stored as JSON)."""
        posterior = {**derived, **parameters}
        # evidence may share a name with a parameter (``speed_1``: an EDR speed and the
        # unknown impact speed), so the component dims apply to the evidence groups only
        with warnings.catch_warnings():
            # a thinned ensemble has more chains than draws; the arrays are (chain, draw) by
            # construction, so arviz's guess that they were passed transposed is wrong
            warnings.filterwarnings("ignore", message=r"More chains \(\d+\) than draws",
                                    category=UserWarning)
            idata = az.from_dict(posterior=posterior)
            idata.extend(az.from_dict(
                posterior_predictive=predictive,
                observed_data=observed,
                dims={name: [f"{name}_component"] for name in predictive},
            ))
        result = cls(idata)
        result.set_attrs({**attrs, "parameters": list(parameters),
                          "derived": [name for name in derived if name not in parameters]})
        return result

    def set_attrs(self, attrs: dict) -> None:
        """Set attributes; dict-valued ones (``_JSON_ATTRS``) are stored as JSON text."""
        for key, value in attrs.items():
            self.idata.posterior.attrs[key] = json.dumps(json_ready(value), allow_nan=False) \
                if key in _JSON_ATTRS else value

    # -- access -------------------------------------------------------------------------
    @property
    def attrs(self) -> dict:
        out = {}
        for key, value in self.idata.posterior.attrs.items():
            out[key] = json.loads(value) if key in _JSON_ATTRS and isinstance(value, str) \
                else value
        return out

    @property
    def parameter_names(self) -> list[str]:
        return self.attrs["parameters"]

    @property
    def derived_names(self) -> list[str]:
        return self.attrs["derived"]

    def samples(self, name: str) -> np.ndarray:
        """All draws of a posterior quantity, flattened over chains."""
        return np.asarray(self.idata.posterior[name]).reshape(-1)

    # -- summary ------------------------------------------------------------------------
    def summary(self):
        """A tidy table (a pandas DataFrame), one row per quantity (SI units): mean, sd,
        5/50/95% quantiles, 90% HDI, R-hat, bulk and tail ESS and kind (parameter/derived).
        ``print`` shows every column."""
        table = SummaryTable.from_dict(self.summary_dict(), orient="index")
        table.index.name = "quantity"
        return table

    def summary_dict(self) -> dict:
        """Mean, sd, 5/50/95% quantiles, 90% HDI, R-hat and ESS of every quantity (the
        ``quantities`` of summary.json), keyed by name."""
        posterior = self.idata.posterior
        parameter_names = self.parameter_names
        names = [n for n in parameter_names + self.derived_names if n in posterior]
        rhat = az.rhat(posterior[names])
        ess_bulk = az.ess(posterior[names], method="bulk")
        ess_tail = az.ess(posterior[names], method="tail")
        hdi = az.hdi(posterior[names], hdi_prob=0.9)
        out = {}
        for name in names:
            values = np.asarray(posterior[name], dtype=float).reshape(-1)
            finite = np.isfinite(values)
            if not finite.any():  # null, with the reason, rather than NaN in the JSON
                out[name] = {**dict.fromkeys(_STATISTICS),
                             "kind": "parameter" if name in parameter_names else "derived",
                             "non_finite_draws": int(values.size),
                             "note": f"none of the {values.size} draws is finite (e.g. the "
                                     f"vehicles do not approach there): no statistics"}
                continue
            if not finite.all():
                out[name] = _finite_summary(values, finite,
                                            "parameter" if name in parameter_names else "derived")
                continue
            q05, q50, q95 = np.quantile(values, SUMMARY_QUANTILES)
            low, high = (float(v) for v in np.asarray(hdi[name]).reshape(-1)[:2])
            out[name] = {
                "mean": float(np.mean(values)), "sd": float(np.std(values, ddof=1)),
                "q05": float(q05), "q50": float(q50), "q95": float(q95),
                "hdi90_low": low, "hdi90_high": high,
                "r_hat": _finite_or_none(rhat[name]), "ess_bulk": _finite_or_none(ess_bulk[name]),
                "ess_tail": _finite_or_none(ess_tail[name]),
                "kind": "parameter" if name in parameter_names else "derived",
            }
        return out

    # -- files --------------------------------------------------------------------------
    def save(self, directory: str | os.PathLike) -> tuple[Path, Path]:
        """Write ``result.nc``, ``summary.json`` and ``manifest.json`` as one run.

        Both files are written to temporary files first, then moved into place together by
        :func:`commit_run`; a ``report.html`` of an earlier run is removed. The new run id is
        in both files and in the manifest.
        """
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        run_id = new_run_id()
        self.idata.posterior.attrs["run_id"] = run_id
        document = {"case": self.attrs.get("case_name", ""), "method": self.attrs.get("method"),
                    "seed": self.attrs.get("seed"), "run_id": run_id,
                    "quantities": self.summary_dict(),
                    "diagnostics": self.attrs.get("diagnostics", {})}
        text = json.dumps(json_ready(document), indent=2, allow_nan=False) + "\n"
        staged = {}
        try:
            for name in ("result.nc", "summary.json"):
                fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{name}.", suffix=".tmp")
                os.close(fd)
                staged[name] = Path(tmp)
            self.idata.to_netcdf(str(staged["result.nc"]), engine="h5netcdf")
            staged["summary.json"].write_text(text, encoding="utf-8")
            for tmp in staged.values():
                os.chmod(tmp, _FILE_MODE)
            commit_run(directory, staged, run_id)
        except BaseException:
            for tmp in staged.values():
                tmp.unlink(missing_ok=True)
            raise
        return directory / "result.nc", directory / "summary.json"

    @property
    def run_id(self) -> str | None:
        """The id of the save this Result was written by or loaded from (None before saving)."""
        return self.idata.posterior.attrs.get("run_id")

    @classmethod
    def load(cls, path: str | os.PathLike) -> Result:
        idata = az.from_netcdf(str(path), engine="h5netcdf")
        for group in idata.groups():
            getattr(idata, group).load()
        return cls(idata)


_STATISTICS = ("mean", "sd", "q05", "q50", "q95", "hdi90_low", "hdi90_high", "r_hat",
               "ess_bulk", "ess_tail")


def _finite_summary(values: np.ndarray, finite: np.ndarray, kind: str) -> dict:
    """Statistics of the finite draws only, saying how many were not finite."""
    kept = values[finite]
    q05, q50, q95 = np.quantile(kept, SUMMARY_QUANTILES)
    low, high = (float(v) for v in az.hdi(kept, hdi_prob=0.9))
    bad = int(values.size - kept.size)
    return {"mean": float(np.mean(kept)),
            "sd": float(np.std(kept, ddof=1)) if kept.size > 1 else None,
            "q05": float(q05), "q50": float(q50), "q95": float(q95),
            "hdi90_low": low, "hdi90_high": high, "r_hat": None, "ess_bulk": None,
            "ess_tail": None, "kind": kind, "non_finite_draws": bad,
            "note": f"{bad} of {values.size} draws are not finite; statistics of the finite "
                    f"draws, no convergence diagnostics"}


def json_ready(value):
    """``value`` with every non-finite float replaced by None (JSON has no NaN or Infinity)."""
    if isinstance(value, dict):
        return {key: json_ready(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(item) for item in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    return value


def _finite_or_none(value) -> float | None:
    value = float(np.asarray(value))
    return value if np.isfinite(value) else None
