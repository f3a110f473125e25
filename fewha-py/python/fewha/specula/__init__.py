"""fewha inside the SPECULA simulator (INAF, 1.1.0): a drop-in reconstructor and its runner.

In a SPECULA YAML file::

    main:
      add_modules: ['fewha.specula']
    fewha:
      class: 'FewhaRec'          # fewha.specula.fewha_rec.FewhaRec
      ...                        # SPECULA's own objects as _ref arguments

:class:`~fewha.specula.fewha_rec.FewhaRec` builds fewha's scenario from SPECULA's objects
(telescope, guide stars, Shack-Hartmann sensors and their valid subapertures, zonal mirrors and
their influence functions, the atmosphere), measures each sensor's optical gain through
SPECULA's own sensor, and outputs absolute commands for SPECULA's DMs. The conversions are in
:mod:`fewha.specula.convert`; two SPECULA 1.1.0 defects have their workaround objects here
(:class:`~fewha.specula.fixed_multi_im_calibrator.FixedMultiImCalibrator`,
:class:`~fewha.specula.multi_dm_rec_calibrator.MultiDmRecCalibrator`).

:func:`run` runs a configuration (``examples/specula/*.yml``) with fewha, with SPECULA's own
reconstructor or with no correction, calibrating first with the configuration's own
calibration overrides, and returns the long-exposure Strehl of each PSF object and the
reconstructor's time per step. A configuration ``NAME.yml`` comes with ``NAME_calib_subaps.yml``
(the valid subapertures), ``NAME_calib_rec.yml`` (SPECULA's interaction matrix and
reconstructor) and ``NAME_fewha.yml`` (the override that swaps in fewha).
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import time
from typing import Any, Optional

import numpy as np

try:
    import specula as _specula
except ImportError as e:  # pragma: no cover - the extra is not installed
    raise ImportError('fewha.specula needs SPECULA: pip install "fewha[specula]"') from e

from .convert import (
    direction,
    influence_on_grid,
    nm_per_unit,
    pixel_coordinates,
    r0_from_seeing,
    slope_order,
    slopes_from_fewha,
    slopes_to_fewha,
    subaperture_positions,
    valid_mask,
    zonal_grid,
)

__all__ = [
    "run",
    "calibrate",
    "direction",
    "influence_on_grid",
    "nm_per_unit",
    "pixel_coordinates",
    "r0_from_seeing",
    "slope_order",
    "slopes_from_fewha",
    "slopes_to_fewha",
    "subaperture_positions",
    "valid_mask",
    "zonal_grid",
]

RECONSTRUCTORS = ("fewha", "specula", "none")
"""What :func:`run` can close the loop with: fewha, SPECULA's own reconstructor, nothing."""

_CORRECTION_CLASSES = {"DM", "Modalrec", "Integrator", "IirFilter", "BaseSlicer", "LinearCombination", "FewhaRec"}


def init(precision: int = 1) -> None:
    """Initialises SPECULA on the CPU (once per process; a later call is a no-op)."""
    if _specula.global_precision is None:
        _specula.init(-1, precision=precision, log_level=logging.WARNING)


def _load(path: str) -> dict:
    import yaml

    with open(path) as stream:
        return yaml.safe_load(stream)


def _companions(path: str) -> dict[str, str]:
    stem = path[:-4] if path.endswith(".yml") else os.path.splitext(path)[0]
    return {kind: f"{stem}_{kind}.yml" for kind in ("calib_subaps", "calib_rec", "fewha")}


def _main(params: dict) -> tuple[str, dict]:
    for name, pars in params.items():
        if isinstance(pars, dict) and pars.get("class") == "SimulParams":
            return name, pars
    raise ValueError("fewha.specula: the configuration has no SimulParams object")


def _tags(params: dict, key: str) -> set[str]:
    return {pars[key] for pars in params.values() if isinstance(pars, dict) and isinstance(pars.get(key), str)}


def _simulate(files: list[str], overrides: dict[str, Any], log_level: str):
    """One SPECULA run of ``files`` (the first one the main file, the others combined into it
    in order) with ``overrides`` (``"object.key": value``); returns the ``Simul``."""
    import yaml
    from specula.simul import Simul

    text = yaml.safe_dump(overrides, default_flow_style=True, width=math.inf).strip()
    simul = Simul(*files, overrides=text, log_level=log_level, speed_report=False)
    with open(os.devnull, "w") as sink, contextlib.redirect_stdout(sink):
        simul.run()
    return simul


def calibrate(path: str, *, root_dir: Optional[str] = None, reconstructor: bool = True, force: bool = False, log_level: str = "warning") -> str:
    """Runs the configuration's calibration overrides that are missing under ``root_dir``
    (default: the file's ``main.root_dir``, relative to the file): the valid subapertures,
    and with ``reconstructor`` SPECULA's interaction matrix and reconstructor. Returns the
    absolute ``root_dir``."""
    init()
    params = _load(path)
    main_name, main = _main(params)
    root = _root(path, main, root_dir)
    for sub in ("im", "rec", "subapdata"):  # MultiRecCalibrator saves before it creates rec/
        os.makedirs(os.path.join(root, sub), exist_ok=True)
    files = _companions(path)
    overrides = {f"{main_name}.root_dir": root}
    missing = lambda folder, tags: any(not os.path.exists(os.path.join(root, folder, t + ".fits")) for t in tags)
    if force or missing("subapdata", _tags(params, "subapdata_object")):
        _need(files["calib_subaps"])
        _simulate([path, files["calib_subaps"]], overrides, log_level)
    if reconstructor and (force or missing("rec", _tags(params, "recmat_object"))):
        _need(files["calib_rec"])
        _simulate([path, files["calib_rec"]], overrides, log_level)
    return root


def _need(path: str) -> None:
    if not os.path.exists(path):
        raise FileNotFoundError(f"fewha.specula: the configuration's companion file {path} is missing")


def _root(path: str, main: dict, root_dir: Optional[str]) -> str:
    if root_dir is None:
        root_dir = os.path.join(os.path.dirname(os.path.abspath(path)), str(main.get("root_dir", "calib")))
    # Absolute: SPECULA 1.1.0's Multi*Calibrator join a relative root twice.
    return os.path.abspath(root_dir)


def run(
    path: str,
    reconstructor: str = "fewha",
    *,
    steps: Optional[int] = None,
    settle: int = 50,
    options: Optional[dict[str, Any]] = None,
    root_dir: Optional[str] = None,
    recalibrate: bool = False,
    log_level: str = "warning",
) -> dict[str, Any]:
    """Runs the SPECULA configuration ``path`` closed loop with ``reconstructor`` ("fewha",
    "specula" for SPECULA's own, or "none" for no correction: the mirrors and their
    controllers removed), ``steps`` time steps (default the file's ``total_time``), on the
    file's seeds, after the calibrations it needs (:func:`calibrate`; ``recalibrate`` redoes
    them). Each PSF object's long exposure starts after ``settle`` steps. ``options`` are
    FewhaRec arguments (``{"gain": 0.4}``) over those of ``NAME_fewha.yml``.

    Returns ``strehl`` (each PSF object's long-exposure Strehl, ``int_psf[centre] /
    ref[centre]`` after ``finalize``, by object name, in file order), ``step_ms`` (the median
    wall time of the reconstructor's trigger over the steps after ``settle``: SPECULA's MVM,
    or fewha's step with its conversions), ``steps``, ``settle``, ``root_dir``, and for fewha
    ``fewha`` (its timer's summary, the sensors' optical gains and their checks, the mirror
    fits' relative errors, the bad frames)."""
    if reconstructor not in RECONSTRUCTORS:
        raise ValueError(f"fewha.specula.run: reconstructor must be one of {RECONSTRUCTORS}, got {reconstructor!r}")
    if settle < 0:
        raise ValueError(f"fewha.specula.run: settle must be >= 0, got {settle}")
    init()
    from specula.processing_objects.base_modalrec import BaseModalrec

    params = _load(path)
    main_name, main = _main(params)
    root = calibrate(path, root_dir=root_dir, reconstructor=(reconstructor == "specula"), force=recalibrate, log_level=log_level)
    dt = float(main["time_step"])
    total = int(steps) if steps is not None else int(round(float(main["total_time"]) / dt))
    if total <= settle:
        raise ValueError(f"fewha.specula.run: {total} steps leave no long exposure after settle={settle}")
    overrides: dict[str, Any] = {f"{main_name}.root_dir": root, f"{main_name}.total_time": round(total * dt, 9)}
    psfs = [name for name, pars in params.items() if isinstance(pars, dict) and pars.get("class") == "PSF"]
    if not psfs:
        raise ValueError(f"fewha.specula.run: {path} has no PSF object to measure the Strehl with")
    for name in psfs:
        overrides[f"{name}.start_time"] = round(settle * dt, 9)
    files = [path]
    companions = _companions(path)
    fewha_name = None
    if reconstructor == "fewha":
        _need(companions["fewha"])
        files.append(companions["fewha"])
        extra = _load(companions["fewha"])
        fewha_name = next((n for n, p in extra.items() if isinstance(p, dict) and p.get("class") == "FewhaRec"), None)
        if fewha_name is None:
            raise ValueError(f"fewha.specula.run: {companions['fewha']} defines no FewhaRec object")
        for key, value in (options or {}).items():
            overrides[f"{fewha_name}.{key}"] = value
    elif options:
        raise ValueError("fewha.specula.run: options are FewhaRec arguments, for reconstructor='fewha' only")
    if reconstructor == "none":
        import yaml

        removed = [n for n, p in params.items() if isinstance(p, dict) and p.get("class") in _CORRECTION_CLASSES]
        none_path = os.path.join(root, "no_correction.yml")
        with open(none_path, "w") as stream:
            yaml.safe_dump({"remove": removed}, stream)
        files.append(none_path)

    # Every reconstructor's trigger, timed (SPECULA's Modalrec and FewhaRec are both modal
    # reconstructors); the class attribute is removed again afterwards.
    times: dict[str, list[float]] = {}
    base_trigger = BaseModalrec.trigger

    def timed(self):
        start = time.perf_counter()
        base_trigger(self)
        times.setdefault(self.name, []).append(time.perf_counter() - start)

    BaseModalrec.trigger = timed
    try:
        simul = _simulate(files, overrides, log_level)
    finally:
        del BaseModalrec.trigger
    strehl = {}
    for name in psfs:
        psf = simul.objs[name]
        cy, cx = psf.out_size[0] // 2, psf.out_size[1] // 2
        strehl[name] = float(psf.int_psf.value[cy, cx] / psf.ref.i[cy, cx])
    per_step = [t for series in times.values() for t in series[settle:]] or [t for s in times.values() for t in s]
    result: dict[str, Any] = {
        "strehl": strehl,
        "step_ms": float(np.median(per_step)) * 1e3 if per_step else float("nan"),
        "steps": total,
        "settle": settle,
        "root_dir": root,
    }
    if fewha_name is not None:
        rec = simul.objs[fewha_name]
        result["fewha"] = {
            **rec.loop.timer.summary(),
            "gains": list(rec.gains or []),
            "gain_check": rec.gain_check,
            "fit_errors": [f.relative_error for f in rec.loop.fits],
            "bad_frames": rec.loop.bad_frames,
        }
    return result
