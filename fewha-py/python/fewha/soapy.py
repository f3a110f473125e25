"""fewha as a soapy reconstructor (``pip install "./fewha-py[soapy]"``).

In a soapy YAML file::

    Reconstructor:
      type: Fewha
      loadModule: fewha.soapy

and, optionally, fewha's own settings under ``Reconstructor: fewha: {...}`` (soapy keeps the
raw section; see :class:`Fewha` for the keys). The scenario is built from soapy's own
objects (telescope, guide stars with their heights, sensors with their valid subapertures
and pixel scales, mirrors with their actuator grids, the atmosphere for the layers' heights
and strengths): nothing is typed twice.

soapy's conventions, as this module converts them (each conversion has its own test in
``fewha-py/tests/test_soapy.py``):

- slopes: per sensor the measurements along array axis 1 of the valid subapertures (soapy's
  row-major order over axis 0 then axis 1), then along axis 0, in detector pixels, of the
  sign opposite to the phase gradient. fewha's x is axis 1 and its y axis 0, so one pixel is
  ``-pixel_scale * d`` of OPD (d the subaperture size), divided by the sensor's optical gain
  measured through soapy's own sensor at set-up (``slope_gain: measured``, the default);
- guide-star directions: ``GSPosition[0]`` is along axis 0 (fewha's y);
- commands: soapy subtracts ``sum(c_i * iMatShapes_i)`` (nm) from the wavefront; fewha's
  mirror shape is the wavefront it removes, fitted through soapy's own influence functions
  (:class:`fewha.hosts.InfluenceFit`, from ``dm.dmFrame`` of each actuator), a ``TT`` mirror
  taking the tilt of the ground mirror;
- timing: ``reconstruct`` runs on the previous frame's slopes and ``sim.loopDelay: 1`` delays
  the commands once more: fewha's two-step delay. soapy's own integrator is bypassed (fewha's
  control law integrates; the returned commands are absolute).
"""

from __future__ import annotations

import math
import time
from typing import Any, Optional

import numpy as np

from . import hosts
from .hosts import ARCSEC, InfluenceFit, Loop, Mirror, Sensor, SlopeMap

try:
    from soapy.reconstruction import Reconstructor as _SoapyReconstructor
except ImportError as e:  # pragma: no cover - the extra is not installed
    raise ImportError('fewha.soapy needs soapy: pip install "fewha[soapy]"') from e


def valid_mask(wfs) -> np.ndarray:
    """The ``n x n`` valid-subaperture map of a soapy Shack-Hartmann sensor (row = axis 0),
    whose row-major nonzero order is the order of its slopes."""
    n = int(wfs.config.nxSubaps)
    spacing = wfs.pupil_size / n
    index = np.round(np.asarray(wfs.pupil_subap_coords, float) / spacing).astype(int)
    mask = np.zeros((n, n), bool)
    mask[index[:, 0], index[:, 1]] = True
    return mask


def pixel_scale_arcsec(wfs) -> float:
    """A soapy sensor's detector pixel, arcsec."""
    return float(wfs.config.subapFOV) / float(wfs.config.pxlsPerSubap)


def nm_per_pixel(wfs, diameter: float) -> float:
    """The nominal OPD across one subaperture of a one-pixel spot shift (negative: soapy's
    slopes have the sign opposite to the gradient)."""
    d = diameter / float(wfs.config.nxSubaps)
    return -pixel_scale_arcsec(wfs) * ARCSEC * d * 1e9


def slope_map(masks: list[np.ndarray], scales: list[float]) -> SlopeMap:
    """The scatter of soapy's slope vector (every sensor's axis-1 then axis-0 pixels of its
    valid subapertures, row-major) onto fewha's (every sensor's x then y over its full
    ``n x n`` grid, nm); ``scales[g]`` nm per pixel."""
    return SlopeMap(
        [np.flatnonzero(np.asarray(m, bool).ravel()) for m in masks],
        [int(np.asarray(m).shape[0]) for m in masks],
        scales,
        host="soapy",
    )


def slopes_to_fewha(slopes: np.ndarray, masks: list[np.ndarray], scales: list[float]) -> np.ndarray:
    """soapy's slope vector as fewha's (0 on the subapertures soapy does not measure)."""
    return slope_map(masks, scales).to_fewha(slopes)


def slopes_from_fewha(slopes: np.ndarray, masks: list[np.ndarray], scales: list[float]) -> np.ndarray:
    """The inverse of :func:`slopes_to_fewha` on the measured subapertures."""
    return slope_map(masks, scales).from_fewha(slopes)


def direction(wfs_or_sci) -> tuple[float, float]:
    """fewha's (x, y) arcsec of a soapy ``GSPosition``/``position`` (axis 0, axis 1)."""
    config = wfs_or_sci.config
    position = getattr(config, "GSPosition", None)
    if position is None:
        position = config.position
    return float(position[1]), float(position[0])


def screen_coordinates(soapy_config) -> np.ndarray:
    """The metres (fewha's axes, centred) of a soapy screen's pixel indices."""
    size = int(soapy_config.sim.scrnSize)
    return (np.arange(size) - (size - 1) / 2.0) / float(soapy_config.sim.pxlScale)


def mirror_grid(dm, soapy_config) -> tuple[int, float]:
    """A soapy Piezo/FastPiezo mirror's actuators across and pitch (m): the influence grid
    is zoomed end node to end node over ``dmSize = nx_dm_elements + 2 round(spacing)``
    pixels, so the pitch is ``(dmSize - 1) / (n + 1)`` pixels."""
    n = int(dm.dmConfig.nxActuators)
    elements = float(dm.nx_dm_elements)
    spacing = elements / n
    dm_size = int(elements + 2 * np.round(spacing))
    return n, (dm_size - 1) / (n + 1) / float(soapy_config.sim.pxlScale)


def influence_functions(dm) -> np.ndarray:
    """Every actuator's wavefront (nm per unit command) on the mirror's screen, from soapy's
    own ``dmFrame`` (piston removal and padding included): ``(n_acts, scrn * scrn)``."""
    n = int(dm.n_acts)
    shapes = []
    for i in range(n):
        poke = np.zeros(n)
        poke[i] = 1.0
        shapes.append(np.array(dm.dmFrame(poke), float).ravel())
    dm.dmFrame(np.zeros(n))
    return np.array(shapes)


class Fewha(_SoapyReconstructor):
    """soapy's ``Reconstructor`` interface around :class:`fewha.Reconstructor`.

    Options (``Reconstructor: fewha:`` in the YAML, all optional): ``layers`` (heights, m;
    default soapy's screens), ``fractions`` (default soapy's strengths at those heights),
    ``iterations`` (4), ``gain`` (0.5), ``alpha_scale`` (1.0), ``wavelet`` ("db3"),
    ``noise_nm`` (the weighting's sigma when soapy models no noise: 10), ``executor``
    ("serial"), ``threads``, ``slope_gain`` ("measured" or "nominal"), ``mirror_model``
    ("fit": through soapy's influence functions; "identity": node value = actuator command),
    ``fit_weights`` (one per science camera: the least-squares fit's weights of their
    directions; default equal), ``extra_ring`` (fewha mirror nodes beyond soapy's on each side when its grid does not
    reach the footprint: default 1 with "fit"), ``ridge`` (the fit's regularisation,
    relative to the mean of diag(H^T H): 1e-3), ``ground_grid_origin`` ("node_on_axis": the
    ground layer's nodes on the subaperture corners, or "centred"; :func:`fewha.hosts.scenario`)."""

    def __init__(self, soapy_config, dms, wfss, atmos, runWfsFunc=None):
        super().__init__(soapy_config, dms, wfss, atmos, runWfsFunc)
        section = soapy_config.configDict.get("Reconstructor", {}) if hasattr(soapy_config, "configDict") else {}
        self.options: dict[str, Any] = dict(section.get("fewha", {}) or {})
        self.loop: Optional[Loop] = None
        self.call_s: list[float] = []

    # --- set-up -----------------------------------------------------------------------

    def _sensors(self) -> tuple[list[Sensor], list[np.ndarray]]:
        tel = self.soapy_config.tel
        sensors, masks = [], []
        for i in range(len(self.wfss)):
            wfs = self.wfss[i]
            mask = valid_mask(wfs)
            height = float(wfs.config.GSHeight) or None
            d = tel.telDiam / float(wfs.config.nxSubaps)
            nea = float(getattr(wfs.config, "angleEquivNoise", 0.0) or 0.0)
            noise = nea * ARCSEC * d * 1e9 if nea > 0 else float(self.options.get("noise_nm", 10.0))
            blind = None if height else False
            if not height and int(wfs.config.nxSubaps) <= 2:
                blind = False
            sensors.append(Sensor(direction(wfs), int(wfs.config.nxSubaps), mask, height, noise, blind))
            masks.append(mask)
        return sensors, masks

    def _science(self) -> list[tuple[float, float]]:
        sci = getattr(self.soapy_config, "scis", None) or []
        return [(float(s.position[1]), float(s.position[0])) for s in sci] or [(0.0, 0.0)]

    def _measure_gains(self, masks, scales) -> list[float]:
        """Each sensor's optical gain: the slopes soapy's own sensor measures for a small
        tilt (0.1 pixel across a subaperture) of the wavefront, over the nominal ones."""
        size = int(self.soapy_config.sim.scrnSize)
        x = screen_coordinates(self.soapy_config)
        heights = [float(self.dms[i].dmConfig.altitude) for i in range(self.n_dms)]
        # The tilt goes on the lowest mirror's screen; a laser star's cone sees it
        # compressed by 1 - h / H.
        ground = int(np.argmin(heights))
        gains = []
        for i in range(len(self.wfss)):
            wfs = self.wfss[i]
            d = self.soapy_config.tel.telDiam / float(wfs.config.nxSubaps)
            per_metre = 0.1 * abs(scales[i]) / d  # nm of OPD per metre: 0.1 px
            measured = []
            for tilt in (np.tile(x, (size, 1)), np.tile(x[:, None], (1, size))):
                # soapy subtracts the correction: a correction of -tilt on a ground mirror's
                # screen is a wavefront tilt.
                correction = np.zeros((self.n_dms, size, size))
                correction[ground] = -per_metre * tilt
                frame = np.asarray(wfs.frame(None, phase_correction=correction, iMatFrame=True), float).copy()
                measured.append(frame)
            k = int(masks[i].sum())
            sx = measured[0][:k] * scales[i]
            sy = measured[1][k : 2 * k] * scales[i]
            height = float(wfs.config.GSHeight)
            cone = 1.0 - heights[ground] / height if height else 1.0
            gain = float(np.mean(np.concatenate([sx, sy]))) / (per_metre * cone * d)
            gains.append(gain if np.isfinite(gain) and gain > 0.05 else 1.0)
        return gains

    def _fit_weights(self):
        """The ``fit_weights`` option, checked against the science cameras (None: equal)."""
        weights = self.options.get("fit_weights")
        if weights is None:
            return None
        weights = [float(w) for w in weights]
        cameras = len(self._science())
        if len(weights) != cameras or not all(math.isfinite(w) and w >= 0.0 for w in weights) or sum(weights) <= 0.0:
            raise ValueError(
                f"fewha soapy option fit_weights: {cameras} finite non-negative weights (one per science camera, "
                f"not all zero), got {weights}"
            )
        return weights

    def _mirrors_and_fits(self, sensors) -> tuple[list[Mirror], list[InfluenceFit]]:
        """fewha's mirrors (one per soapy deformable mirror; a TT mirror joins the ground
        one) and their fits; ``self.fit_order`` is the soapy mirror of each block of the
        fits' outputs, in order."""
        cfg = self.soapy_config
        model = self.options.get("mirror_model", "fit")
        if model not in ("fit", "slopes", "identity"):
            raise ValueError(f'fewha.soapy: mirror_model: {model!r}; expected "fit", "slopes" or "identity"')
        x = screen_coordinates(cfg)
        xx, yy = np.meshgrid(x, x)
        tip_tilt = [i for i in range(self.n_dms) if self.dms[i].dmConfig.type == "TT"]
        deformable = [i for i in range(self.n_dms) if i not in tip_tilt]
        mirrors, fits = [], []
        science = self._science()
        for i in deformable:
            dm = self.dms[i]
            h = float(dm.dmConfig.altitude)
            n, pitch = mirror_grid(dm, cfg)
            # The points where the mirror's shape matters: its footprint over the sensors
            # and the science directions.
            reach = cfg.tel.telDiam / 2.0
            for s in sensors:
                cone = 1.0 - h / s.height_m if s.height_m else 1.0
                reach = max(reach, cone * cfg.tel.telDiam / 2.0 + h * math.hypot(*s.direction_arcsec) * ARCSEC)
            for d in science:
                reach = max(reach, cfg.tel.telDiam / 2.0 + h * math.hypot(*d) * ARCSEC)
            inside = np.hypot(xx, yy) <= reach
            extra = int(self.options.get("extra_ring", 0 if model == "identity" else 1))
            if model != "identity" and (n - 1) / 2 * pitch >= reach:
                extra = 0
            # fewha's nodes: soapy's grid and `extra` rings around it.
            m = Mirror(h, n + 2 * extra, pitch)
            nodes = (np.arange(m.actuators) - (m.actuators - 1) / 2.0) * m.pitch_m
            shapes = influence_functions(dm)[:, inside.ravel()]
            tt = None
            if h == 0.0 and tip_tilt:
                tt = influence_functions(self.dms[tip_tilt[0]])[:, inside.ravel()]
            ridge = float(self.options.get("ridge", 1e-3))
            fit = InfluenceFit(
                nodes, shapes, xx[inside], yy[inside], tip_tilt=tt, ridge=ridge, identity=(model == "identity")
            )
            mirrors.append(m)
            fits.append(fit)
        self.fit_order = []
        for i in deformable:
            if float(self.dms[i].dmConfig.altitude) == 0.0 and tip_tilt:
                self.fit_order.append(tip_tilt[0])
            self.fit_order.append(i)
        return mirrors, fits

    def measure_interaction(self, peak_nm: float = 50.0):
        """soapy's interaction matrix in fewha's slopes (scipy-sparse, ``(slope_count,
        commands)``): per command of every mirror in the fits' order, the slopes soapy's own
        sensors measure for the mirror's shape (a poke of ``peak_nm`` at its largest, scaled
        back to one unit), converted as the loop's slopes are (soapy's ``makeIMat`` measures
        the same frames). :func:`model_versus_host` compares fewha's model with it."""
        masks = self.masks
        from scipy import sparse

        size = int(self.soapy_config.sim.scrnSize)
        columns = []
        for i in self.fit_order:
            dm = self.dms[i]
            n = int(dm.n_acts)
            for k in range(n):
                poke = np.zeros(n)
                poke[k] = 1.0
                shape = np.array(dm.dmFrame(poke), float)
                amplitude = peak_nm / max(float(np.abs(shape).max()), 1e-30)
                screens = np.zeros((self.n_dms, size, size))
                screens[i] = shape * amplitude
                # A correction of +shape: the sensors see -shape.
                frames = [
                    -np.asarray(self.wfss[g].frame(None, phase_correction=screens, iMatFrame=True), float).copy()
                    for g in range(len(self.wfss))
                ]
                column = slopes_to_fewha(np.concatenate(frames), masks, self.scales) / amplitude
                column[np.abs(column) < 1e-4 * np.abs(column).max()] = 0.0
                columns.append(sparse.csc_matrix(column[:, None]))
            dm.dmFrame(np.zeros(n))
        return sparse.hstack(columns).tocsr()

    def makeCMat(self, loadIMat=True, loadCMat=True, callback=None, progressCallback=None):
        """Builds fewha's scenario, the mirrors' fits and the sensors' gains (soapy calls it
        from ``Sim.makeIMat``). Every actuator stays valid, so that soapy's command slices
        are the fits' outputs."""
        for i in range(self.n_dms):
            self.dms[i].valid_actuators = np.ones(int(self.dms[i].n_acts), dtype=int)
        cfg = self.soapy_config
        sensors, masks = self._sensors()
        self.masks = masks
        nominal = [nm_per_pixel(self.wfss[i], cfg.tel.telDiam) for i in range(len(self.wfss))]
        if self.options.get("slope_gain", "measured") == "measured":
            self.gains = self._measure_gains(masks, nominal)
        else:
            self.gains = [1.0] * len(nominal)
        self.scales = [s / g for s, g in zip(nominal, self.gains)]
        mirrors, fits = self._mirrors_and_fits(sensors)
        atmos = cfg.atmos
        heights = list(self.options.get("layers", list(np.asarray(atmos.scrnHeights, float))))
        if "fractions" in self.options:
            fractions = list(self.options["fractions"])
        else:
            strengths = np.asarray(atmos.scrnStrengths, float)
            screens = np.asarray(atmos.scrnHeights, float)
            fractions = [float(strengths[np.argmin(np.abs(screens - h))]) for h in heights]
        scenario = hosts.scenario(
            cfg.tel.telDiam,
            float(cfg.tel.obsDiam) / cfg.tel.telDiam,
            sensors,
            mirrors,
            heights,
            fractions,
            float(atmos.r0),
            science_arcsec=self._science(),
            science_weights=self._fit_weights(),
            iterations=int(self.options.get("iterations", 4)),
            gain=float(self.options.get("gain", 0.5)),
            alpha_scale=float(self.options.get("alpha_scale", 1.0)),
            wavelet=str(self.options.get("wavelet", "db3")),
            ground_grid_origin=str(self.options.get("ground_grid_origin", "node_on_axis")),
            sensor_nodes=int(self.options.get("sensor_nodes", 1)),
        )
        self.scenario = scenario
        sizes = [int(self.dms[i].n_acts) for i in range(self.n_dms)]
        self._offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        # The fits' outputs in fit_order ([tip-tilt] then the deformable mirror) placed at
        # soapy's actuator indices, so that one product gives reconstruct()'s vector.
        placement = np.concatenate([np.arange(self._offsets[i], self._offsets[i + 1]) for i in self.fit_order])
        self.loop = Loop(
            scenario,
            fits,
            executor=self.options.get("executor", "serial"),
            threads=self.options.get("threads"),
            placement=placement,
            outputs=int(self._offsets[-1]),
            slope_map=slope_map(masks, self.scales),
        )
        if self.options.get("mirror_model", "fit") == "slopes":
            # The phase fits refined where soapy's sensors see them (InfluenceFit.refine_in_slopes).
            host = self.measure_interaction()
            host = np.asarray(host.todense())
            model = np.asarray(self.loop.reconstructor.interaction_matrix(), float)
            r = c = 0
            for f in fits:
                m, n = f.matrix.shape
                f.refine_in_slopes(host[:, r : r + m], model[:, c : c + n], float(self.options.get("slope_weight", 1e-4)))
                r, c = r + m, c + n
            self.loop.refit()
        self.slope_map = self.loop.slope_map
        self.actuator_values = np.zeros(int(self._offsets[-1]))

    def reconstruct(self, slopes):
        """fewha's commands for soapy's slopes (absolute, every actuator of every mirror)."""
        start = time.perf_counter()
        if self.loop is None:
            raise RuntimeError("fewha.soapy: Sim.makeIMat() must run before the loop")
        out = self.loop.step_host(slopes)
        self.actuator_values = out
        self.loop.timer.call_s.append(time.perf_counter() - start)
        return out

    def reset(self):
        if self.loop is not None:
            self.loop.reset()
        self.actuator_values[:] = 0


def run(
    path: str,
    reconstructor: str = "fewha",
    *,
    steps: Optional[int] = None,
    settle: int = 50,
    options: Optional[dict[str, Any]] = None,
    seed: Optional[int] = None,
) -> dict[str, Any]:
    """Runs the soapy configuration ``path`` closed loop with ``reconstructor`` ("fewha", a
    soapy reconstructor type such as "MVM" for soapy's own, or "none": no correction),
    ``steps`` frames (default
    the file's ``nIters``). The long exposure of each science camera starts after ``settle``
    frames. Returns ``strehl`` (each camera's long-exposure Strehl from soapy's own PSF
    code), ``instantaneous`` (each camera's per-frame Strehl), ``step_ms`` (the median time
    of ``reconstruct``), ``steps``, ``settle``, and for fewha ``fewha`` (the timer's summary,
    the sensors' gains, the fits' relative errors, the bad frames)."""
    import contextlib
    import io

    import soapy

    quiet = contextlib.redirect_stdout(io.StringIO())  # soapy's progress lines
    with quiet:
        sim = soapy.Sim(path)
    config = sim.config
    if steps is not None:
        config.sim.nIters = int(steps)
    if seed is not None:
        config.atmos.randomSeed = int(seed)
    if reconstructor == "fewha":
        config.recon.type = "Fewha"
        config.recon.loadModule = "fewha.soapy"
        section = config.configDict.setdefault("Reconstructor", {})
        section["fewha"] = {**(section.get("fewha") or {}), **(options or {})}
    else:
        config.recon.type = "MVM" if reconstructor == "none" else reconstructor
        config.recon.loadModule = None
    with contextlib.redirect_stdout(io.StringIO()):
        sim.aoinit()
        sim.makeIMat(forceNew=True)
    if reconstructor == "none":
        # The uncorrected reference: soapy's integrator with zero gain keeps every mirror flat.
        for i in range(len(sim.dms)):
            sim.dms[i].dmConfig.gain = 0.0
    # Every reconstruction, timed; soapy's frame order is unchanged.
    times: list[float] = []
    original = sim.recon.reconstruct

    def timed(slopes):
        start = time.perf_counter()
        out = original(slopes)
        times.append(time.perf_counter() - start)
        return out

    sim.recon.reconstruct = timed
    total = int(config.sim.nIters)
    sim.go = True
    with contextlib.redirect_stdout(io.StringIO()):
        while sim.iters < total:
            sim.loopFrame()
            if sim.iters == settle:
                for camera in sim.sciCams.values():
                    camera.reset()
    strehl = [float(camera.longExpStrehl) for camera in sim.sciCams.values()]
    result: dict[str, Any] = {
        "strehl": strehl,
        "instantaneous": np.array(sim.instStrehl)[:, :total].copy(),
        "step_ms": float(np.median(times[settle:] or times)) * 1e3,
        "steps": total,
        "settle": settle,
    }
    if reconstructor == "fewha":
        recon = sim.recon
        result["fewha"] = {
            **recon.loop.timer.summary(),
            "gains": recon.gains,
            "fit_errors": [f.relative_error for f in recon.loop.fits],
            "bad_frames": recon.loop.bad_frames,
        }
    return result


def build(path: str, options: Optional[dict[str, Any]] = None):
    """A soapy ``Sim`` of ``path`` with fewha as its reconstructor, initialised and
    calibrated (``aoinit`` and ``makeIMat``), soapy's progress output silenced."""
    import contextlib
    import io

    import soapy

    with contextlib.redirect_stdout(io.StringIO()):
        sim = soapy.Sim(path)
        config = sim.config
        config.recon.type = "Fewha"
        config.recon.loadModule = "fewha.soapy"
        section = config.configDict.setdefault("Reconstructor", {})
        section["fewha"] = {**(section.get("fewha") or {}), **(options or {})}
        sim.aoinit()
        sim.makeIMat(forceNew=True)
    return sim


def calibration_check(sim, wavefront: np.ndarray, steps: int = 40) -> dict[str, float]:
    """Closes fewha's loop on a static ``wavefront`` (nm, on the ground screen, fewha's
    axes: x along axis 1) through soapy's own sensors and mirrors, with fewha's two-step
    delay, no atmosphere and no noise. Returns ``residual``: the rms over the pupil of the
    wavefront less the mirrors' shape, over the wavefront's rms (piston removed);
    ``of_peak``: that rms over the wavefront's largest deviation (for a poke, its amplitude);
    ``peak_residual``: the residual's largest deviation over the same; ``commands`` (the last
    applied soapy commands)."""
    recon = sim.recon
    cfg = sim.config
    n_dms = recon.n_dms
    heights = [float(recon.dms[i].dmConfig.altitude) for i in range(n_dms)]
    ground = heights.index(0.0)
    size = int(cfg.sim.scrnSize)
    x = screen_coordinates(cfg)
    r = np.hypot(*np.meshgrid(x, x))
    pupil = (r <= cfg.tel.telDiam / 2.0) & (r >= cfg.tel.obsDiam / 2.0)
    offsets = recon._offsets
    applied = [np.zeros(int(offsets[-1])), np.zeros(int(offsets[-1]))]
    recon.reset()
    screens = np.zeros((n_dms, size, size))
    for _ in range(steps):
        command = applied[0]
        for i in range(n_dms):
            screens[i] = recon.dms[i].dmFrame(command[offsets[i] : offsets[i + 1]])
        correction = screens.copy()
        correction[ground] -= wavefront  # the sensors see wavefront - mirrors
        slopes = np.concatenate([
            np.asarray(recon.wfss[g].frame(None, phase_correction=correction, iMatFrame=True), float).copy()
            for g in range(len(recon.wfss))
        ])
        # The commands of this frame's slopes are applied two frames later.
        applied = [applied[1], np.array(recon.reconstruct(slopes), float)]
    for i in range(n_dms):
        screens[i] = recon.dms[i].dmFrame(applied[0][offsets[i] : offsets[i + 1]])
    residual = (wavefront - screens.sum(axis=0))[pupil]
    original = wavefront[pupil]
    ratio = np.std(residual) / np.std(original)
    peak = np.max(np.abs(original - original.mean()))
    return {
        "residual": float(ratio),
        "of_peak": float(np.std(residual) / peak),
        "peak_residual": float(np.max(np.abs(residual - residual.mean())) / peak),
        "commands": applied[0],
    }


def model_versus_host(sim) -> dict[str, float]:
    """fewha's forward model against soapy on fewha's own commands: for every fewha node
    poke, the slopes fewha's model predicts (``Reconstructor.interaction_matrix``) and the
    slopes soapy's sensors measure for the host commands the fits make of it
    (:meth:`Fewha.measure_interaction` times the fits' matrices). Returns the relative
    Frobenius difference, the least-squares gain host/model and their correlation, over
    every sensor and mirror."""
    recon = sim.recon
    host = recon.measure_interaction()
    fits = recon.loop.fits
    from scipy import sparse

    projection = sparse.block_diag([f.matrix for f in fits]).tocsr()
    measured = np.asarray((host @ projection).todense() if sparse.issparse(host @ projection) else host @ projection)
    model = np.asarray(recon.loop.reconstructor.interaction_matrix(), float)
    dot = float(np.sum(measured * model))
    return {
        "difference": float(np.linalg.norm(measured - model) / np.linalg.norm(model)),
        "gain": dot / float(np.sum(model * model)),
        "correlation": dot / float(np.linalg.norm(measured) * np.linalg.norm(model)),
    }
