"""What the host-simulator adapters share (:mod:`fewha.soapy`, :mod:`fewha.specula`).

A host simulator describes its telescope, guide stars, sensors and mirrors in its own
objects; an adapter reads them into the plain values below, in fewha's axes, and this module
turns those into a :class:`fewha.Scenario` (nothing typed twice), fits fewha's mirrors
through the host's own influence functions, and runs the step. The conventions
(docs/python.md, "Inside a host simulator"):

- fewha's axes: x along a row of a 2-D array (numpy axis 1), y along a column (axis 0); a
  mask or a mirror's commands are row-major with the first row at the lowest y;
- slopes: per sensor the x slopes of its ``n_s x n_s`` grid then the y slopes, in nm of
  optical path difference across one subaperture (the host's units are converted by the
  adapter's own functions, with their own tests);
- commands: per mirror its ``n x n`` actuator values in nm of mirror surface *as the
  wavefront sees it* (fewha's mirror shape is the turbulence it corrects: the host subtracts
  it);
- a fewha mirror has the host mirror's actuator grid and pitch, so that a command means the
  same actuator in both; :class:`InfluenceFit` maps fewha's bilinear shape onto the host's
  influence functions (zonal splines, a tip-tilt mirror) by least squares, once.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional, Sequence

import numpy as np

from ._fewha import HostMap, Reconstructor, Scenario

ARCSEC = math.pi / 180.0 / 3600.0
"""One arcsecond in radians."""


@dataclasses.dataclass
class Sensor:
    """One Shack-Hartmann sensor as fewha models it, in fewha's axes."""

    direction_arcsec: tuple[float, float]
    """The guide star's direction (x, y)."""
    subapertures: int
    """Subapertures across."""
    active: np.ndarray
    """``n_s x n_s`` bool: the host's valid subapertures (row = y index, column = x)."""
    height_m: Optional[float] = None
    """A laser guide star's range (the cone effect); None for a natural star."""
    noise_nm: float = 10.0
    """The slope-noise standard deviation (nm of OPD per subaperture) of the weighting."""
    tip_tilt_blind: Optional[bool] = None
    """Project out the mean slopes; None: for a laser star."""
    noise_covariance_nm2: Optional[np.ndarray] = None
    """``n_s x n_s x 3`` per-subaperture covariances, when the host knows them."""


@dataclasses.dataclass
class Mirror:
    """One deformable mirror: its conjugation height and its square actuator grid."""

    height_m: float
    actuators: int
    """Actuators across (the grid is ``n x n``, centred on the axis)."""
    pitch_m: float


def layer_grids(
    diameter: float,
    sensors: Sequence[Sensor],
    heights: Sequence[float],
    field_arcsec: float = 0.0,
    spacing: Optional[float] = None,
) -> list[tuple[int, float]]:
    """Each reconstructed layer's ``(size, spacing)``: the spacing of the finest sensor's
    subapertures (or ``spacing``) and the power-of-two size whose periodic grid covers every
    sensor's footprint at that height (and a science field of radius ``field_arcsec``) with
    a margin of two points on each side."""
    finest = max(s.subapertures for s in sensors)
    step = spacing if spacing is not None else diameter / finest
    grids = []
    for h in heights:
        reach = diameter / 2.0 + h * field_arcsec * ARCSEC
        for s in sensors:
            cone = 1.0 - h / s.height_m if s.height_m else 1.0
            off = h * math.hypot(*s.direction_arcsec) * ARCSEC
            reach = max(reach, cone * diameter / 2.0 + off)
        points = 2.0 * reach / step + 4.0
        grids.append((max(8, 1 << math.ceil(math.log2(points))), step))
    return grids


def scenario(
    diameter: float,
    obstruction: float,
    sensors: Sequence[Sensor],
    mirrors: Sequence[Mirror],
    layer_heights: Sequence[float],
    layer_fractions: Sequence[float],
    r0: float,
    *,
    science_arcsec: Sequence[tuple[float, float]] = ((0.0, 0.0),),
    science_weights: Optional[Sequence[float]] = None,
    iterations: int = 4,
    fit_iterations: int = 4,
    gain: float = 0.5,
    alpha_scale: float = 1.0,
    wavelet: str = "db3",
    ground_grid_origin: str = "node_on_axis",
    sensor_nodes: int = 1,
) -> Scenario:
    """A reconstruction-only :class:`fewha.Scenario` from a host's geometry.

    One mirror: LTAO towards the first science direction. Several: MCAO, by direct fitting
    when the layers are the mirrors' heights, else the least-squares fit over the science
    directions (``science_weights``, default equal). ``r0`` in metres at 500 nm.

    ``ground_grid_origin`` places the nodes of a layer at height 0: "node_on_axis" (the
    default: on the finest sensors' subaperture corners, so that a structure at the
    subaperture scale, a single actuator's poke, is reconstructed rather than averaged over
    four nodes) or "centred" (the core's default, half a spacing off the corners).
    docs/python.md, "The ground layer's grid", gives what each costs in every example.

    ``sensor_nodes`` is the finest sensors' finite-element nodes per subaperture side (1, the
    paper's model; coarser sensors get as many more as their subapertures are larger): with
    2, a mirror whose pitch is close to but not the subapertures' (a high mirror seen through
    the cone) is no longer aliased by the corner model into slopes the host's sensors do not
    measure (docs/python.md, "Nodes per subaperture")."""
    if not (isinstance(sensor_nodes, (int, np.integer)) and 1 <= int(sensor_nodes) <= 8):
        raise ValueError(f"sensor_nodes must be an integer from 1 to 8, got {sensor_nodes!r}")
    if ground_grid_origin not in ("node_on_axis", "centred"):
        raise ValueError(f"ground_grid_origin must be 'node_on_axis' or 'centred', got {ground_grid_origin!r}")
    fractions = np.asarray(layer_fractions, float)
    fractions = fractions / fractions.sum()
    field = max(math.hypot(*d) for d in science_arcsec)
    grids = layer_grids(diameter, sensors, layer_heights, field)
    finest = max(s.subapertures for s in sensors)
    wfs = []
    for s in sensors:
        blind = s.tip_tilt_blind if s.tip_tilt_blind is not None else s.height_m is not None
        entry = {
            "guide_star": "laser" if s.height_m else "natural",
            "subapertures": int(s.subapertures),
            "nodes_per_subaperture": int(sensor_nodes) * max(1, -(-finest // int(s.subapertures))),
            "direction_arcsec": [float(s.direction_arcsec[0]), float(s.direction_arcsec[1])],
            "noise_sigma": float(s.noise_nm),
            "tip_tilt_blind": bool(blind),
            "illumination_threshold": 0.5,
            "active": np.asarray(s.active, bool),
        }
        if s.height_m:
            entry["height"] = float(s.height_m)
        wfs.append(entry)
    covariances = [s.noise_covariance_nm2 for s in sensors]
    if any(c is not None for c in covariances):
        for entry, s, c in zip(wfs, sensors, covariances):
            n = int(s.subapertures)
            if c is None:
                c = np.zeros((n, n, 3))
                c[..., 0] = c[..., 2] = s.noise_nm**2
            entry["noise_covariance"] = np.asarray(c, float).reshape(n, n, 3)
    if len(mirrors) == 1:
        mode = {"kind": "ltao", "direction_arcsec": [float(v) for v in science_arcsec[0]]}
    elif sorted(layer_heights) == sorted(m.height_m for m in mirrors):
        mode = {"kind": "mcao"}
    else:
        weights = science_weights if science_weights is not None else [1.0] * len(science_arcsec)
        mode = {
            "kind": "mcao-fit",
            "directions_arcsec": [[float(a), float(b)] for a, b in science_arcsec],
            "weights": [float(w) for w in weights],
            "fit_iterations": int(fit_iterations),
        }
    values = {
        "telescope": {"diameter": float(diameter), "obstruction": float(obstruction)},
        "wfs": wfs,
        "layers": [
            {
                "height": float(h),
                "cn2_fraction": float(f),
                "size": int(n),
                "spacing": float(d),
                "grid_origin": ground_grid_origin if h == 0.0 else "centred",
            }
            for h, f, (n, d) in zip(layer_heights, fractions, grids)
        ],
        "dms": [{"height": float(m.height_m), "actuators": int(m.actuators), "pitch": float(m.pitch_m)} for m in mirrors],
        "mode": mode,
        "solver": {"iterations": int(iterations), "alpha_scale": float(alpha_scale), "wavelet": wavelet, "levels": "full", "r0": float(r0)},
        "control": {"loop": "closed", "gain": float(gain), "leak": 0.0, "remove_piston": True},
    }
    return Scenario.from_dict(values)


class SlopeMap:
    """A host's slope vector as fewha's, by one precomputed scatter (the step's conversion).

    ``orders[g]`` is each of host sensor g's measured subapertures, in the host's slope
    order, as its row-major index in fewha's ``n x n`` grid (``sizes[g]`` across);
    ``scales[g]`` nm of fewha's slope per host unit; ``interleave[g]`` when the host writes
    ``x y x y`` rather than every x then every y. fewha's vector is, per sensor, the x then
    the y slopes of the full grid, 0 where the host measures nothing. ``host`` names the
    host in the errors. ``reference`` (one per host slope, host units) is what the host's
    sensors read on a flat wavefront, subtracted before the scale (a real system's
    reference slopes; none when not given, and then neither the conversion here nor the
    one call reads any)."""

    def __init__(
        self,
        orders: Sequence[np.ndarray],
        sizes: Sequence[int],
        scales: Sequence[float],
        interleave: Optional[Sequence[bool]] = None,
        host: str = "the host",
        reference: Optional[np.ndarray] = None,
    ) -> None:
        interleave = list(interleave) if interleave is not None else [False] * len(orders)
        destination, scale = [], []
        offset = 0
        for order, n, factor, inter in zip(orders, sizes, scales, interleave):
            order = np.asarray(order, np.int64).ravel()
            n2 = int(n) * int(n)
            if order.size and (order.min() < 0 or order.max() >= n2):
                raise ValueError(f"{host}: a subaperture index lies outside the {n} x {n} grid")
            x, y = offset + order, offset + n2 + order
            if inter:
                both = np.empty(2 * order.size, np.int64)
                both[0::2], both[1::2] = x, y
                destination.append(both)
            else:
                destination.append(np.concatenate([x, y]))
            scale.append(np.full(2 * order.size, float(factor)))
            offset += 2 * n2
        self.destination = np.concatenate(destination) if destination else np.zeros(0, np.int64)
        self.scale = np.concatenate(scale) if scale else np.zeros(0)
        self.length = offset
        """fewha's slope count."""
        self.host = host
        self.reference: Optional[np.ndarray] = None
        """The host's reference slopes (host units), or None."""
        if reference is not None:
            self.reference = np.asarray(reference, np.float64).ravel()
            if self.reference.size != self.destination.size:
                raise ValueError(f"{host}: {self.reference.size} reference slopes for {self.destination.size} slopes")
            if not np.all(np.isfinite(self.reference)):
                raise ValueError(f"{host}: the reference slopes must be finite")

    def to_fewha(self, slopes: np.ndarray) -> np.ndarray:
        """fewha's float32 slopes (nm) of the host's ``slopes``."""
        slopes = np.asarray(slopes, np.float64).ravel()
        if slopes.size != self.destination.size:
            raise ValueError(
                f"{self.host} gave {slopes.size} slopes, its sensors' valid subapertures make {self.destination.size}"
            )
        out = np.zeros(self.length, np.float32)
        if self.reference is not None:
            slopes = slopes - self.reference
        out[self.destination] = slopes * self.scale
        return out

    def from_fewha(self, slopes: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`to_fewha` on the subapertures the host measures."""
        slopes = np.asarray(slopes, np.float64).ravel()
        if slopes.size != self.length:
            raise ValueError(f"{self.host}: fewha's slope vector has {slopes.size} values, the sensors make {self.length}")
        host = slopes[self.destination] / self.scale
        return host if self.reference is None else host + self.reference


def bilinear_basis(nodes_m: np.ndarray, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
    """The ``(points, n*n)`` matrix of fewha's bilinear mirror shape (nodes ``nodes_m`` on
    both axes, row-major commands) at the points ``(x_m, y_m)``; zero outside the grid."""
    n = nodes_m.size
    pitch = nodes_m[1] - nodes_m[0] if n > 1 else 1.0
    fx = (np.ravel(x_m) - nodes_m[0]) / pitch
    fy = (np.ravel(y_m) - nodes_m[0]) / pitch
    inside = (fx >= 0) & (fx <= n - 1) & (fy >= 0) & (fy <= n - 1)
    ix = np.clip(np.floor(fx).astype(int), 0, max(n - 2, 0))
    iy = np.clip(np.floor(fy).astype(int), 0, max(n - 2, 0))
    tx, ty = fx - ix, fy - iy
    basis = np.zeros((fx.size, n * n))
    rows = np.nonzero(inside)[0]
    for dy, wy in ((0, 1.0 - ty), (1, ty)):
        for dx, wx in ((0, 1.0 - tx), (1, tx)):
            col = np.minimum(iy + dy, n - 1) * n + np.minimum(ix + dx, n - 1)
            np.add.at(basis, (rows, col[rows]), (wy * wx)[rows])
    return basis


class InfluenceFit:
    """fewha's bilinear mirror shape fitted through a host mirror's influence functions.

    ``influence`` is ``(host_actuators, points)``: each host command's wavefront (nm per unit
    command) at the points ``(x_m, y_m)`` (fewha's axes, metres at the mirror) where the fit
    matters (the mirror's footprint over the sensors and the science field). The map is the
    least-squares solution ``c = argmin |H c - B a|^2 + ridge |c|^2`` (B the bilinear shape of
    fewha's commands a), computed once as a matrix. With ``tip_tilt`` (a tip-tilt mirror's
    ``(2, points)`` influence) the tilt of B a goes to it first and the rest to the mirror,
    so that the tip-tilt mirror carries all of it, as a woofer does.

    ``identity=True`` is the mirror-mismatch baseline: the host command of each actuator is
    fewha's node value (grids equal), scaled by the influence functions' peak."""

    def __init__(
        self,
        nodes_m: np.ndarray,
        influence: np.ndarray,
        x_m: np.ndarray,
        y_m: np.ndarray,
        *,
        tip_tilt: Optional[np.ndarray] = None,
        ridge: float = 1e-3,
        identity: bool = False,
    ) -> None:
        basis = bilinear_basis(np.asarray(nodes_m, float), x_m, y_m)
        h = np.asarray(influence, float).T
        if identity:
            if h.shape[1] != basis.shape[1]:
                raise ValueError(f"identity needs {basis.shape[1]} host actuators, got {h.shape[1]}")
            peak = np.abs(h).max(axis=0)
            peak[peak == 0] = 1.0
            self.matrix = np.diag(1.0 / peak)
        else:
            self.matrix = _ridge_solve(h, basis, ridge)
        if tip_tilt is not None:
            t = np.asarray(tip_tilt, float).T
            if identity:
                # The baseline leaves the tip-tilt mirror still: the deformable mirror's
                # nodes carry the tilt as fewha models it.
                tilt = np.zeros((t.shape[1], basis.shape[1]))
            else:
                tilt = _ridge_solve(t, basis, 0.0)
                self.matrix = _ridge_solve(h, basis - t @ tilt, ridge)
            self.matrix = np.vstack([tilt, self.matrix])
        self.matrix = self.matrix.astype(np.float64)
        shapes = h if tip_tilt is None else np.hstack([np.asarray(tip_tilt, float).T, h])
        fitted = shapes @ self.matrix
        norm = np.linalg.norm(basis)
        self.relative_error = float(np.linalg.norm(fitted - basis) / norm) if norm else 0.0
        """How far the host's shapes are from fewha's over all single pokes (Frobenius)."""

    def __call__(self, commands: np.ndarray) -> np.ndarray:
        """The host commands of fewha's ``commands`` of this mirror."""
        return self.matrix @ np.asarray(commands, np.float64)

    def refine_in_slopes(self, host: np.ndarray, model: np.ndarray, weight: float = 1e-3) -> None:
        """Refits the map where the sensors see it: ``host`` is the host's interaction matrix
        of this fit's host commands (the slopes its own sensors measure, in fewha's units,
        ``(slopes, host commands)``), ``model`` fewha's of this mirror's commands
        (``Reconstructor.interaction_matrix``). The map becomes ``argmin |host M - model|^2 +
        weight s |M - M_phase|^2`` (s the mean of diag(host^T host)): the host's mirror then
        makes the slopes fewha's pseudo-open loop assumes, and the phase fit keeps what no
        sensor sees. ``slope_error`` is ``|host M - model| / |model|`` before and after."""
        host = np.asarray(host, float)
        model = np.asarray(model, float)
        if host.shape != (model.shape[0], self.matrix.shape[0]) or model.shape[1] != self.matrix.shape[1]:
            raise ValueError(
                f"refine_in_slopes: host {host.shape} and model {model.shape} do not fit a map {self.matrix.shape}"
            )
        norm = float(np.linalg.norm(model)) or 1.0
        before = float(np.linalg.norm(host @ self.matrix - model)) / norm
        gram = host.T @ host
        scale = weight * float(np.trace(gram)) / max(gram.shape[0], 1)
        self.matrix = np.linalg.solve(gram + scale * np.eye(gram.shape[0]), host.T @ model + scale * self.matrix)
        self.slope_error = (before, float(np.linalg.norm(host @ self.matrix - model)) / norm)



def _ridge_solve(h: np.ndarray, b: np.ndarray, ridge: float) -> np.ndarray:
    """``argmin |h x - b|^2 + ridge s |x|^2`` for every column of b (s the mean of diag(h^T h))."""
    gram = h.T @ h
    scale = ridge * float(np.trace(gram)) / max(gram.shape[0], 1)
    return np.linalg.solve(gram + scale * np.eye(gram.shape[0]), h.T @ b)


class Timer:
    """Wall-clock time of the adapter's steps: fewha's own step (the Rust step itself, as
    ``StepResult.compute_ms`` measures it) and the host's whole call (the conversions, the
    Python around them and the step)."""

    def __init__(self) -> None:
        self.step_s: list[float] = []
        self.call_s: list[float] = []

    def summary(self) -> dict[str, float]:
        """Medians in milliseconds (``step_ms``: fewha's step; ``call_ms``: the host's call;
        ``overhead``: their relative difference, what the adapter adds to the step)."""
        if not self.call_s:
            return {"step_ms": float("nan"), "call_ms": float("nan"), "overhead": float("nan")}
        step = float(np.median(self.step_s)) * 1e3
        call = float(np.median(self.call_s)) * 1e3
        return {"step_ms": step, "call_ms": call, "overhead": (call - step) / step if step else float("nan")}


class Loop:
    """fewha's step inside a host: the reconstructor plus each mirror's fit, timed.

    ``step(slopes_nm)`` takes fewha-ordered slopes in nm (the residual slopes the host
    measured) and returns the host's commands: every fit's outputs (``fits[m]`` maps fewha
    mirror m; a fit may cover several host mirrors, a tip-tilt mirror with its deformable
    one) in the fits' order, or, with ``placement``, output ``k`` of that order at index
    ``placement[k]`` of a vector of ``outputs`` commands (the host's own order; the rest 0).
    The fits are applied block by block in float32 (:meth:`host_commands`). fewha's own
    closed-loop step runs the loop: its pseudo-open-loop slopes add its bilinear model of its
    own commands, which the fits make the host's mirrors follow.

    With ``slope_map`` (the host's :class:`SlopeMap`), ``step_host(slopes)`` takes the host's
    own slope vector and does the scatter, the step and the fits in one call into Rust
    (:class:`fewha.HostMap`), without the GIL: what the adapters run every step."""

    def __init__(
        self,
        scenario: Scenario,
        fits: Sequence[InfluenceFit],
        *,
        executor: str = "serial",
        threads: Optional[int] = None,
        placement: Optional[np.ndarray] = None,
        outputs: Optional[int] = None,
        slope_map: Optional[SlopeMap] = None,
    ) -> None:
        self.scenario = scenario
        self.reconstructor = Reconstructor(scenario, executor=executor, threads=threads)
        self.fits = list(fits)
        self.timer = Timer()
        self.bad_frames = 0
        rows = sum(f.matrix.shape[0] for f in self.fits)
        cols = sum(f.matrix.shape[1] for f in self.fits)
        if cols != scenario.command_count:
            raise ValueError(f"the fits take {cols} commands, the scenario's mirrors have {scenario.command_count}")
        if placement is None:
            placement = np.arange(rows)
        placement = np.asarray(placement, np.int64)
        self.outputs = int(outputs) if outputs is not None else rows
        """The length of the host's command vector."""
        if placement.shape != (rows,) or placement.min(initial=0) < 0 or placement.max(initial=-1) >= self.outputs:
            raise ValueError(f"placement must give each of the fits' {rows} outputs an index below {self.outputs}")
        self._placement = placement
        self.slope_map: Optional[SlopeMap] = None
        self.host_map: Optional[HostMap] = None
        self.refit()
        if slope_map is not None:
            self.set_slope_map(slope_map)

    def refit(self) -> None:
        """Takes the fits' matrices as they are now (an adapter that refines them in place,
        :meth:`InfluenceFit.refine_in_slopes`, calls it; their shapes stay): the float32
        blocks and, with a slope map, the host map are made again; the reconstructor stays."""
        # One float32 block per fit (the fits are block-diagonal: a dense product of the
        # whole would be mostly zeros, and twice the bytes), each with its commands' slice
        # and its outputs' host indices.
        self._blocks = []
        r = c = 0
        for f in self.fits:
            m, n = f.matrix.shape
            self._blocks.append((np.ascontiguousarray(f.matrix, np.float32), slice(c, c + n), self._placement[r : r + m]))
            r, c = r + m, c + n
        if self.slope_map is not None:
            self.set_slope_map(self.slope_map)

    def set_slope_map(self, slope_map: SlopeMap) -> None:
        """The host's slope conversion ``step_host`` uses from now on (a host that measures
        its sensors' gains in its first step sets it then)."""
        if slope_map.length != self.scenario.slope_count:
            raise ValueError(
                f"{slope_map.host}: the slope map makes {slope_map.length} slopes, the scenario has {self.scenario.slope_count}"
            )
        self.slope_map = slope_map
        self.host_map = HostMap(
            slope_map.destination,
            slope_map.scale,
            slope_map.length,
            [(matrix, columns.start, rows) for matrix, columns, rows in self._blocks],
            self.outputs,
            host=slope_map.host,
            reference=slope_map.reference,
        )

    def host_commands(self, commands: np.ndarray) -> np.ndarray:
        """The host's command vector (float64, its actuator order) of fewha's ``commands``."""
        commands = np.asarray(commands, np.float32)
        out = np.zeros(self.outputs)
        for matrix, columns, rows in self._blocks:
            out[rows] = matrix @ commands[columns]
        return out

    def step(self, slopes_nm: np.ndarray) -> np.ndarray:
        result = self.reconstructor.step(np.ascontiguousarray(slopes_nm, np.float32))
        self.timer.step_s.append(result.compute_ms * 1e-3)
        if not result.good:
            self.bad_frames += 1  # fewha held its mirrors: so do the fits
        return self.host_commands(result.commands)

    def step_host(self, slopes: np.ndarray) -> np.ndarray:
        """The host's commands (float64, its order) of the host's own ``slopes``: the slope
        map, the step and the fits in one call (needs ``slope_map``)."""
        if self.host_map is None:
            raise RuntimeError("Loop.step_host needs the host's slope_map")
        commands, good, compute_ms = self.reconstructor.step_host(self.host_map, slopes)
        self.timer.step_s.append(compute_ms * 1e-3)
        if not good:
            self.bad_frames += 1
        return commands

    def reset(self) -> None:
        self.reconstructor.reset()
