"""fewha as a SPECULA reconstructor: the ``FewhaRec`` processing object.

SPECULA loads it by name: ``main: add_modules: ['fewha.specula']`` and ``class: 'FewhaRec'``
(``specula.lib.utils.import_class`` turns ``FewhaRec`` into module ``fewha.specula.fewha_rec``).
It reads the whole scenario from SPECULA's own objects, given as ``_ref`` arguments::

    fewha:
      class:             'FewhaRec'
      simul_params_ref:  'main'             # telescope diameter (pixel_pupil x pixel_pitch)
      pupilstop_ref:     'pupilstop'        # central obstruction
      source_list_ref:   ['lgs1', 'lgs2', 'lgs3', 'ngs']   # guide stars, in slope order
      sensor_list_ref:   ['sh_lgs1', 'sh_lgs2', 'sh_lgs3', 'sh_ngs']
      slopec_list_ref:   ['slopec_lgs1', 'slopec_lgs2', 'slopec_lgs3', 'slopec_ngs']
      dm_list_ref:       ['dm']             # zonal mirrors, in command order
      atmo_ref:          'atmo'             # the layers' heights and Cn2 fractions
      seeing_ref:        'seeing'           # r0 (a WaveGenerator's constant seeing)
      science_list_ref:  ['on_axis']        # LTAO/MCAO directions (default on axis)
      inputs:
        in_slopes_list:  ['slopec_lgs1.out_slopes', ...]   # the same sensors, same order
      outputs:           ['out_modes']

Its ``out_modes`` are ABSOLUTE commands (fewha runs its own closed-loop control law), every
mirror's inputs concatenated in ``dm_list`` order, in the DMs' own units (nm of influence
function). Feed them through an ``Integrator`` with ``int_gain: [1]`` and
``integration: false`` (a pure feed-through) whose ``delay: 1`` together with the
propagation's ``dm.out_layer:-1`` gives fewha's two-step delay. Choices without a SPECULA
counterpart are arguments with defaults (see :class:`FewhaRec`).
"""

from __future__ import annotations

import math
import time
import types
from typing import Optional

import numpy as np

from specula.data_objects.pupilstop import Pupilstop
from specula.data_objects.simul_params import SimulParams
from specula.processing_objects.base_modalrec import BaseModalrec

from .. import hosts
from ..hosts import ARCSEC, InfluenceFit, Loop, Mirror, Sensor, SlopeMap
from . import convert


class FewhaRec(BaseModalrec):
    """SPECULA's ``BaseModalrec`` around :class:`fewha.Reconstructor`.

    Arguments beyond the SPECULA objects (all optional):

    - ``layer_heights``, ``layer_fractions``: the reconstructed layers (default the
      atmosphere's); ``r0`` (m at 500 nm; default from ``seeing``);
    - ``fit_directions``: ``[x, y]`` arcsec directions the MCAO fit optimises (default the
      science sources');
    - ``iterations`` (4: the tomography's PCG steps per frame), ``fit_iterations`` (4: the
      MCAO fit's), ``gain`` (0.5), ``alpha_scale`` (1.0), ``wavelet`` ("db3");
    - ``noise_nm``: the weighting's slope noise, nm of OPD per subaperture, one value or one
      per sensor (10);
    - ``executor`` ("serial"), ``threads``;
    - ``slope_gain``: "measured" (each sensor's optical gain measured through SPECULA's own
      SH and slope computer at the first step, default) or "nominal" (the CoG's nominal
      scale); ``gain_probe_pixels``: the measuring tilt, detector pixels of spot shift (0.1);
    - ``reference_slopes``: "measured" (each sensor's slopes of a flat wavefront, measured with
      the gains, are subtracted from its slopes, as a real system's reference slopes are;
      default) or "none";
    - ``lgs_tip_tilt_blind`` (True: the laser stars' tilt is projected out);
    - ``mirror_model``: "fit" (fewha's bilinear shape fitted through SPECULA's influence
      functions by least squares, default) or "identity" (each actuator's command is fewha's
      node value); ``extra_ring``: fewha mirror nodes beyond SPECULA's actuators on each
      side, with "fit" (0);
    - ``ground_grid_origin``: "node_on_axis" (the ground layer's nodes on the subaperture
      corners, default) or "centred" (:func:`fewha.hosts.scenario`)."""

    def __init__(
        self,
        simul_params: SimulParams,
        source_list: list,
        sensor_list: list,
        slopec_list: list,
        dm_list: list,
        pupilstop: Pupilstop = None,
        atmo=None,
        seeing=None,
        science_list: list = None,
        fit_directions: list = None,
        r0: float = None,
        layer_heights: list = None,
        layer_fractions: list = None,
        iterations: int = 4,
        fit_iterations: int = 4,
        gain: float = 0.5,
        alpha_scale: float = 1.0,
        wavelet: str = "db3",
        noise_nm=10.0,
        executor: str = "serial",
        threads: int = None,
        slope_gain: str = "measured",
        lgs_tip_tilt_blind: bool = True,
        extra_ring: int = 0,
        mirror_model: str = "fit",
        gain_probe_pixels: float = 0.1,
        reference_slopes: str = "measured",
        ground_grid_origin: str = "node_on_axis",
        sensor_nodes: int = 1,
        target_device_idx: int = None,
        precision: int = None,
    ):
        super().__init__(target_device_idx=target_device_idx, precision=precision)
        n = len(sensor_list)
        if not (len(source_list) == n == len(slopec_list)):
            raise ValueError(
                f"FewhaRec: source_list ({len(source_list)}), sensor_list ({n}) and slopec_list "
                f"({len(slopec_list)}) must name the same sensors in the same order"
            )
        if not dm_list:
            raise ValueError("FewhaRec: dm_list must name at least one DM")
        if mirror_model not in ("fit", "identity"):
            raise ValueError(f"FewhaRec: mirror_model must be 'fit' or 'identity', got {mirror_model!r}")
        if mirror_model == "identity" and extra_ring:
            raise ValueError("FewhaRec: mirror_model 'identity' needs fewha's grid equal to SPECULA's (extra_ring 0)")
        if ground_grid_origin not in ("node_on_axis", "centred"):
            raise ValueError(f"FewhaRec: ground_grid_origin must be 'node_on_axis' or 'centred', got {ground_grid_origin!r}")
        if slope_gain not in ("measured", "nominal"):
            raise ValueError(f"FewhaRec: slope_gain must be 'measured' or 'nominal', got {slope_gain!r}")
        if reference_slopes not in ("measured", "none"):
            raise ValueError(f"FewhaRec: reference_slopes must be 'measured' or 'none', got {reference_slopes!r}")
        noise = list(noise_nm) if isinstance(noise_nm, (list, tuple)) else [float(noise_nm)] * n
        if len(noise) != n:
            raise ValueError(f"FewhaRec: noise_nm has {len(noise)} values for {n} sensors")
        self.simul_params = simul_params
        self.pupilstop = pupilstop
        self.sources = list(source_list)
        self.sensors = list(sensor_list)
        self.slopecs = list(slopec_list)
        self.dms = list(dm_list)
        self.atmo = atmo
        self.seeing = seeing
        self.science = list(science_list) if science_list else []
        if fit_directions is not None:
            fit_directions = [(float(d[0]), float(d[1])) for d in fit_directions]
            if not fit_directions:
                raise ValueError("FewhaRec: fit_directions must list at least one [x, y] direction (arcsec)")
        self.fit_directions = fit_directions
        self.options = dict(
            r0=r0, layer_heights=layer_heights, layer_fractions=layer_fractions, iterations=int(iterations),
            fit_iterations=int(fit_iterations),
            gain=float(gain), alpha_scale=float(alpha_scale), wavelet=str(wavelet), noise_nm=[float(v) for v in noise],
            executor=str(executor), threads=threads, slope_gain=slope_gain,
            lgs_tip_tilt_blind=bool(lgs_tip_tilt_blind), extra_ring=int(extra_ring), mirror_model=mirror_model,
            gain_probe_pixels=float(gain_probe_pixels), reference_slopes=reference_slopes,
            ground_grid_origin=str(ground_grid_origin),
            sensor_nodes=int(sensor_nodes),
        )
        self.command_sizes = [int(dm.nmodes) for dm in self.dms]
        self.modes.value = self.xp.zeros(sum(self.command_sizes), dtype=self.dtype)
        self.loop: Optional[Loop] = None
        self.scenario = None
        self.gains: Optional[list[float]] = None
        self.slope_map: Optional[SlopeMap] = None
        self.gain_check: list[dict] = []
        self.flat_slopes: Optional[np.ndarray] = None
        """SPECULA's concatenated slopes of a flat wavefront, measured with the gains."""
        self.call_s: list[float] = []

    # --- geometry ---------------------------------------------------------------------

    @property
    def diameter(self) -> float:
        return float(self.simul_params.pixel_pupil) * float(self.simul_params.pixel_pitch)

    @property
    def airmass(self) -> float:
        zenith = float(self.simul_params.zenithAngleInDeg or 0.0)
        return 1.0 / math.cos(math.radians(zenith))

    def _sensor_geometry(self) -> list[Sensor]:
        out = []
        self.orders, self.sizes, self.interleave, self.nominal = [], [], [], []
        for source, sh, slopec, noise in zip(self.sources, self.sensors, self.slopecs, self.options["noise_nm"]):
            subapdata = slopec.subapdata
            n = int(subapdata.nx)
            if int(getattr(sh, "subap_on_diameter", n)) != n:
                raise ValueError(f"FewhaRec: sensor {sh.name} has {sh.subap_on_diameter} subapertures across, its slope computer {n}")
            height = float(source.height)
            height = None if math.isinf(height) else height * self.airmass
            blind = self.options["lgs_tip_tilt_blind"] if height is not None else False
            out.append(Sensor(convert.direction(source), n, convert.valid_mask(subapdata), height, noise, blind))
            self.orders.append(convert.slope_order(subapdata))
            self.sizes.append(n)
            self.interleave.append(bool(slopec.slopes.interleave))
        return out

    def _pixel_scales(self) -> list[float]:
        """Each sensor's nominal nm per SPECULA slope unit (the SH's effective pixel scale,
        known once it has been set up)."""
        scales = []
        for sh, slopec, n in zip(self.sensors, self.slopecs, self.sizes):
            pxscale = sh.sensor_pxscale_effective
            if pxscale is None:
                raise RuntimeError(f"FewhaRec: sensor {sh.name} is not set up yet (no effective pixel scale)")
            scales.append(convert.nm_per_unit(int(slopec.subapdata.np_sub), float(pxscale), self.diameter / n))
        return scales

    def _science_directions(self) -> list[tuple[float, float]]:
        """The directions fewha corrects: ``fit_directions`` if given, else the science
        sources' (else on axis)."""
        if self.fit_directions is not None:
            return list(self.fit_directions)
        return [convert.direction(s) for s in self.science] or [(0.0, 0.0)]

    def _mirrors_and_fits(self, sensors) -> tuple[list[Mirror], list[InfluenceFit]]:
        pitch = float(self.simul_params.pixel_pitch)
        mirrors, fits = [], []
        science = self._science_directions()
        for dm in self.dms:
            if dm.m2c is not None:
                raise ValueError(f"FewhaRec: DM {dm.name} has an m2c; fewha needs the zonal actuators as commands")
            ifunc = dm.ifunc_obj
            if int(dm.nmodes) != int(ifunc.nmodes()):
                raise ValueError(f"FewhaRec: DM {dm.name} selects {dm.nmodes} of its {ifunc.nmodes()} actuators; use them all")
            n, mirror_pitch = convert.zonal_grid(ifunc, pitch)
            h = float(dm.layer.height)
            shapes, x, y = convert.influence_on_grid(ifunc, pitch, dm.sign)
            # The points where the mirror's shape matters: its footprint over the sensors
            # and the science directions (cone effect included).
            reach = self.diameter / 2.0
            for s in sensors:
                cone = 1.0 - h / s.height_m if s.height_m else 1.0
                reach = max(reach, cone * self.diameter / 2.0 + h * math.hypot(*s.direction_arcsec) * ARCSEC)
            for d in science:
                reach = max(reach, self.diameter / 2.0 + h * math.hypot(*d) * ARCSEC)
            inside = np.hypot(x, y) <= reach + pitch
            extra = self.options["extra_ring"]
            m = Mirror(h, n + 2 * extra, mirror_pitch)
            nodes = (np.arange(m.actuators) - (m.actuators - 1) / 2.0) * mirror_pitch
            identity = self.options["mirror_model"] == "identity"
            fits.append(InfluenceFit(nodes, shapes[:, inside], x[inside], y[inside], identity=identity))
            mirrors.append(m)
        return mirrors, fits

    def _layers(self) -> tuple[list[float], list[float], float]:
        heights, fractions = self.options["layer_heights"], self.options["layer_fractions"]
        atmo = self.atmo
        if heights is None:
            if atmo is None:
                raise ValueError("FewhaRec: give atmo_ref or layer_heights")
            heights = [float(layer.height) * self.airmass for layer in atmo.layer_list]
        heights = [float(h) for h in heights]
        if fractions is None:
            if atmo is None:
                fractions = [1.0 / len(heights)] * len(heights)
            else:
                screens = np.array([float(layer.height) * self.airmass for layer in atmo.layer_list])
                cn2 = np.asarray(atmo.Cn2, float)
                # The Cn2 of the nearest reconstructed layer, summed over the atmosphere's.
                fractions = [0.0] * len(heights)
                for hs, c in zip(screens, cn2):
                    fractions[int(np.argmin([abs(hs - h) for h in heights]))] += float(c)
        if len(fractions) != len(heights):
            raise ValueError(f"FewhaRec: {len(fractions)} layer_fractions for {len(heights)} layer_heights")
        r0 = self.options["r0"]
        if r0 is None:
            constant = getattr(self.seeing, "constant", None)
            if constant is None:
                raise ValueError("FewhaRec: give r0, or seeing_ref naming a WaveGenerator with a constant seeing")
            r0 = convert.r0_from_seeing(float(np.asarray(convert._host(constant)).ravel()[0]))
            r0 *= self.airmass ** (-3.0 / 5.0)
        return heights, [float(f) for f in fractions], float(r0)

    def setup(self):
        super().setup()
        sensors = self._sensor_geometry()
        expected = sum(2 * len(o) for o in self.orders)
        if self.slopes.size != expected:
            raise ValueError(f"FewhaRec: the inputs give {self.slopes.size} slopes, the sensors' valid subapertures {expected}")
        mirrors, fits = self._mirrors_and_fits(sensors)
        heights, fractions, r0 = self._layers()
        obstruction = float(self.pupilstop.obs_diam or 0.0) if self.pupilstop is not None else 0.0
        self.scenario = hosts.scenario(
            self.diameter, obstruction, sensors, mirrors, heights, fractions, r0,
            science_arcsec=self._science_directions(),
            iterations=self.options["iterations"], fit_iterations=self.options["fit_iterations"],
            gain=self.options["gain"],
            alpha_scale=self.options["alpha_scale"], wavelet=self.options["wavelet"],
            ground_grid_origin=self.options["ground_grid_origin"], sensor_nodes=self.options["sensor_nodes"],
        )
        self.loop = Loop(self.scenario, fits, executor=self.options["executor"], threads=self.options["threads"])
        self.nominal = self._pixel_scales()
        self.scales = list(self.nominal)

    # --- the sensors' optical gains ---------------------------------------------------

    def measure_gains(self) -> list[float]:
        """Each sensor's optical gain: the slopes SPECULA's own SH and slope computer measure
        for a small tilt of the wavefront (``gain_probe_pixels`` of spot shift, along x then
        y), over the nominal slopes. Runs on the sensors' current input fields (their pupil),
        noiselessly (the SH's intensity goes straight to the CoG, no detector), and restores
        every output it touches, so the loop's data are unchanged. The slopes of the flat
        wavefront it starts from are kept as ``flat_slopes``."""
        gains, self.gain_check, flats = [], [], []
        for sh, slopec, scale, n in zip(self.sensors, self.slopecs, self.nominal, self.sizes):
            xp = sh.xp
            ef = sh.local_inputs["in_ef"]
            d = self.diameter / n
            per_metre = self.options["gain_probe_pixels"] * float(sh.sensor_pxscale_effective) * ARCSEC * 1e9
            size = ef.phaseInNm.shape
            coords = convert.pixel_coordinates(size[0], float(ef.pixel_pitch))
            saved = {
                "phase": ef.phaseInNm.copy(), "image": sh.outputs["out_i"].i.copy(),
                "slopes": slopec.slopes.slopes.copy(), "flux": slopec.flux_per_subaperture_vector.value.copy(),
                "total": slopec.total_counts.value.copy(), "subap": slopec.subap_counts.value.copy(),
                "pixels": slopec.local_inputs["in_pixels"],
            }
            measured = []
            try:
                for tilt in (None, np.tile(coords, (size[0], 1)), np.tile(coords[:, None], (1, size[1]))):
                    ef.phaseInNm[:] = 0 if tilt is None else xp.asarray(per_metre * tilt, dtype=ef.phaseInNm.dtype)
                    sh.trigger_code()
                    slopec.local_inputs["in_pixels"] = types.SimpleNamespace(pixels=sh.outputs["out_i"].i)
                    slopec.compute_slopes()
                    measured.append(np.asarray(convert._host(slopec.slopes.slopes), float).copy())
            finally:
                ef.phaseInNm[:] = saved["phase"]
                sh.outputs["out_i"].i[:] = saved["image"]
                slopec.local_inputs["in_pixels"] = saved["pixels"]
                slopec.slopes.slopes[:] = saved["slopes"]
                slopec.flux_per_subaperture_vector.value[:] = saved["flux"]
                slopec.total_counts.value[:] = saved["total"]
                slopec.subap_counts.value[:] = saved["subap"]
            k = len(self.orders[len(gains)])
            inter = self.interleave[len(gains)]
            split = (lambda v: (v[0::2], v[1::2])) if inter else (lambda v: (v[:k], v[k:]))
            flats.append(measured[0])
            flat_x, flat_y = split(measured[0])
            x_x, x_y = split(measured[1] - measured[0])
            y_x, y_y = split(measured[2] - measured[0])
            expected = per_metre * d / scale  # SPECULA units of the nominal response
            gx, gy = float(np.mean(x_x)) / expected, float(np.mean(y_y)) / expected
            self.gain_check.append({
                "x": gx, "y": gy,
                "cross_x": float(np.mean(x_y)) / expected, "cross_y": float(np.mean(y_x)) / expected,
                "flat_rms": float(np.sqrt(np.mean(np.concatenate([flat_x, flat_y]) ** 2))),
            })
            gain = 0.5 * (gx + gy)
            if not (np.isfinite(gain) and gain > 0.05):
                raise RuntimeError(
                    f"FewhaRec: sensor {sh.name} answered a {self.options['gain_probe_pixels']} pixel tilt "
                    f"with gain {gain:.3g} (x {gx:.3g}, y {gy:.3g}): its slopes are not the wavefront's gradient"
                )
            gains.append(gain)
        self.flat_slopes = np.concatenate(flats)
        return gains

    # --- the step -----------------------------------------------------------------------

    def trigger_code(self):
        start = time.perf_counter()
        if self.slope_map is None:
            gains = self.gains is None and self.options["slope_gain"] == "measured"
            reference = self.options["reference_slopes"] == "measured"
            if gains or (reference and self.flat_slopes is None):
                measured = self.measure_gains()  # and the flat-wavefront slopes
                if gains:
                    self.gains = measured
            if self.gains is None:
                self.gains = [1.0] * len(self.sensors)
            self.scales = [s / g for s, g in zip(self.nominal, self.gains)]
            flat = self.flat_slopes if reference else None
            self.slope_map = convert.slope_map(self.orders, self.sizes, self.scales, self.interleave, flat)
            self.loop.set_slope_map(self.slope_map)
        commands = self.loop.step_host(convert._host(self.slopes))
        self.modes.value[:] = self.xp.asarray(commands, dtype=self.dtype)
        self.modes.generation_time = self.current_time
        elapsed = time.perf_counter() - start
        self.loop.timer.call_s.append(elapsed)
        self.call_s.append(elapsed)

    def reset(self):
        if self.loop is not None:
            self.loop.reset()
        self.modes.value[:] = 0
