"""SPECULA 1.1.0's conventions as fewha's: slopes, guide-star directions, mirror geometry.

Each function here is a pure conversion with its own test (``fewha-py/tests/test_specula.py``);
the conventions were checked at runtime through SPECULA's own sensor and mirror:

- slopes: ``ShSlopec`` gives, per sensor, the x slopes of its valid subapertures then the y
  slopes (``xyxy`` if ``interleave``), each the centre of gravity normalised so that 1.0 is a
  spot shift of ``subap_npx / 2`` pixels, i.e. ``subap_npx / 2 * sensor_pxscale_effective``
  arcsec; positive along the wavefront's gradient; x along numpy axis 1 and y along axis 0,
  as fewha's. The valid subapertures are in ``SubapData``'s order, which is column-major
  (``ShSubapCalibrator`` loops over columns outside rows): slope k belongs to
  ``(row, col) = divmod(display_map[k], nx)``;
- directions: ``Source.polar_coordinates = [r arcsec, phi deg]`` is ``(r cos phi, r sin phi)``
  in fewha's (x, y);
- mirrors: a zonal ``IFunc`` with ``circ_geom: false`` puts ``n_act x n_act`` actuators on a
  square grid whose outer ones sit on the array's edge pixels, row-major with the row along
  y: the pitch is ``(npixels - 1) / (n_act - 1)`` pixels. The DM's layer is
  ``sign * command @ ifunc`` nm of wavefront (``sign = -1`` by default), so a unit command
  removes ``-sign * ifunc`` from the wavefront.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from ..hosts import ARCSEC, SlopeMap


def valid_mask(subapdata) -> np.ndarray:
    """The ``ny x nx`` bool map of a ``SubapData``'s valid subapertures (row = y, axis 0)."""
    rows, cols = subaperture_positions(subapdata)
    mask = np.zeros((int(subapdata.ny), int(subapdata.nx)), bool)
    mask[rows, cols] = True
    return mask


def subaperture_positions(subapdata) -> tuple[np.ndarray, np.ndarray]:
    """``(rows, cols)`` of each valid subaperture in slope order (``divmod(display_map, nx)``)."""
    display = np.asarray(_host(subapdata.display_map)).astype(int).ravel()
    nx, ny = int(subapdata.nx), int(subapdata.ny)
    if nx != ny:
        raise ValueError(f"fewha.specula: a sensor must have square subapertures, got nx={nx}, ny={ny}")
    if display.size == 0 or display.min() < 0 or display.max() >= nx * ny:
        raise ValueError(f"fewha.specula: display_map values must lie in [0, {nx * ny}), got {display.min()}..{display.max()}")
    if np.unique(display).size != display.size:
        raise ValueError("fewha.specula: display_map lists a subaperture twice")
    return np.divmod(display, nx)


def slope_order(subapdata) -> np.ndarray:
    """Each SPECULA slope's row-major index in fewha's ``n x n`` grid."""
    rows, cols = subaperture_positions(subapdata)
    return rows * int(subapdata.nx) + cols


def nm_per_unit(subap_npx: int, pixel_scale_arcsec: float, subaperture_m: float) -> float:
    """The nominal OPD across one subaperture (nm) of a SPECULA slope of 1.0: a spot shift of
    ``subap_npx / 2`` pixels is a tilt of that many arcsec over the subaperture's width."""
    if subap_npx <= 0 or pixel_scale_arcsec <= 0 or subaperture_m <= 0:
        raise ValueError(
            f"fewha.specula: subap_npx ({subap_npx}), pixel scale ({pixel_scale_arcsec}) and "
            f"subaperture size ({subaperture_m}) must be positive"
        )
    return subap_npx / 2.0 * pixel_scale_arcsec * ARCSEC * subaperture_m * 1e9


def slope_map(
    orders: Sequence[np.ndarray],
    sizes: Sequence[int],
    scales: Sequence[float],
    interleave: Optional[Sequence[bool]] = None,
    reference: Optional[np.ndarray] = None,
) -> SlopeMap:
    """The scatter of SPECULA's concatenated slope vector onto fewha's.

    ``orders[g]`` is sensor g's :func:`slope_order`, ``sizes[g]`` its subapertures across,
    ``scales[g]`` nm per SPECULA unit; ``interleave[g]`` when its slope computer writes
    ``xyxy``. fewha's vector is, per sensor, the x then the y slopes of the full
    ``n x n`` grid, row-major, in nm, 0 where SPECULA measures nothing. ``reference``
    (SPECULA's concatenated slopes of a flat wavefront) is subtracted first."""
    return SlopeMap(orders, sizes, scales, interleave, host="fewha.specula: SPECULA", reference=reference)


def slopes_to_fewha(
    slopes: np.ndarray,
    orders: Sequence[np.ndarray],
    sizes: Sequence[int],
    scales: Sequence[float],
    interleave: Optional[Sequence[bool]] = None,
) -> np.ndarray:
    """SPECULA's concatenated slope vector as fewha's (:func:`slope_map`)."""
    return slope_map(orders, sizes, scales, interleave).to_fewha(slopes)


def slopes_from_fewha(
    slopes: np.ndarray,
    orders: Sequence[np.ndarray],
    sizes: Sequence[int],
    scales: Sequence[float],
    interleave: Optional[Sequence[bool]] = None,
) -> np.ndarray:
    """The inverse of :func:`slopes_to_fewha` on the subapertures SPECULA measures."""
    return slope_map(orders, sizes, scales, interleave).from_fewha(slopes)


def direction(source) -> tuple[float, float]:
    """fewha's (x, y) arcsec of a SPECULA ``Source`` (``polar_coordinates = [r, phi deg]``)."""
    r, phi = (float(v) for v in np.asarray(source.polar_coordinates, float)[:2])
    return r * math.cos(math.radians(phi)), r * math.sin(math.radians(phi))


def pixel_coordinates(size: int, pixel_pitch: float) -> np.ndarray:
    """Metres from the centre of a SPECULA layer's pixels (its centre is ``(size - 1) / 2``)."""
    return (np.arange(int(size)) - (int(size) - 1) / 2.0) * float(pixel_pitch)


def zonal_grid(ifunc, pixel_pitch: float) -> tuple[int, float]:
    """A square zonal ``IFunc``'s actuators across and pitch (m), checked against the
    influence functions' own peaks: ``n_act`` is the square root of the modes, the outer
    actuators sit on the edge pixels (pitch ``(npixels - 1) / (n_act - 1)`` pixels)."""
    shapes = np.asarray(_host(ifunc.influence_function), float)
    mask = np.asarray(_host(ifunc.mask_inf_func)) > 0
    n = int(round(math.sqrt(shapes.shape[0])))
    if n * n != shapes.shape[0] or n < 2:
        raise ValueError(
            f"fewha.specula: a mirror needs a square zonal IFunc (type_str zonal, circ_geom false); "
            f"this one has {shapes.shape[0]} modes"
        )
    size = mask.shape[0]
    pitch_px = (size - 1) / (n - 1)
    # Every actuator whose nominal position is a pupil pixel must peak there (within a pixel).
    rows, cols = np.nonzero(mask)
    for k in range(n * n):
        r, c = divmod(k, n)
        er, ec = r * pitch_px, c * pitch_px
        near = int(round(er)), int(round(ec))
        if not (0 <= near[0] < size and 0 <= near[1] < size and mask[near]):
            continue
        peak = int(np.argmax(shapes[k]))
        if abs(rows[peak] - er) > 1.0 or abs(cols[peak] - ec) > 1.0:
            raise ValueError(
                f"fewha.specula: influence function {k} peaks at pixel ({rows[peak]}, {cols[peak]}), "
                f"not at the square grid's ({er:.1f}, {ec:.1f}): not a circ_geom false zonal mirror"
            )
    return n, pitch_px * float(pixel_pitch)


def influence_on_grid(ifunc, pixel_pitch: float, sign: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each DM input's wavefront correction (nm per unit command: ``-sign * ifunc``) at the
    IFunc's mask pixels, with those pixels' ``(x_m, y_m)`` in fewha's axes."""
    shapes = np.asarray(_host(ifunc.influence_function), float)
    mask = np.asarray(_host(ifunc.mask_inf_func)) > 0
    rows, cols = np.nonzero(mask)  # the order SPECULA stores the influence functions in
    coords = pixel_coordinates(mask.shape[0], pixel_pitch)
    return -float(sign) * shapes, coords[cols], coords[rows]


def r0_from_seeing(seeing_arcsec: float, wavelength_nm: float = 500.0) -> float:
    """The Fried parameter (m at 500 nm) of a seeing FWHM as SPECULA's atmosphere defines it
    (``r0 = 0.9759 lambda / seeing``)."""
    if not seeing_arcsec > 0:
        raise ValueError(f"fewha.specula: the seeing must be positive, got {seeing_arcsec}")
    return 0.9759 * wavelength_nm * 1e-9 / (float(seeing_arcsec) * ARCSEC)


def _host(array):
    """A numpy view of a SPECULA array (numpy, or cupy on a GPU object)."""
    get = getattr(array, "get", None)
    return get() if callable(get) and not isinstance(array, np.ndarray) else array
