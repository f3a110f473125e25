"""A closed adaptive-optics loop in Python around fewha's reconstructor.

Everything but the reconstruction is written here in numpy: von Karman phase screens in
frozen flow, geometric Shack-Hartmann sensors (laser guide stars with the cone effect and a
natural guide star, read through the corrected wavefront, with noise), a bilinear deformable
mirror, and the on-axis Strehl ratio. Only the geometry comes from the scenario
(``fewha.Scenario``): the sensors' directions, heights, subapertures and active masks, the
layers, the mirror's actuator grid. The reconstructor is ``fewha.Reconstructor``, stepped once
per frame; with the two-step delay it expects, the slopes of frame t are read through the
mirror shape of frame t - 1.

Run it from a clean clone after ``pip install ./fewha-py``::

    python examples/python/closed_loop.py [--steps 300] [--executor threads] [--plot out.png]

It prints the long-exposure Strehl ratio on axis with and without correction, and with
matplotlib installed, ``--plot`` draws the residual RMS over time.
"""

import argparse
import time

import numpy as np

import fewha

ARCSEC = np.pi / (180 * 3600)


def von_karman_screen(n, spacing, r0, outer_scale, rng):
    """A periodic n x n phase screen (nm of OPD at 500 nm r0), by FFT filtering of white noise."""
    fx = np.fft.fftfreq(n, spacing)
    f2 = fx[None, :] ** 2 + fx[:, None] ** 2 + 1.0 / outer_scale**2
    psd = 0.023 * r0 ** (-5 / 3) * f2 ** (-11 / 6)  # rad^2 m^2 at 500 nm
    psd[0, 0] = 0.0
    noise = rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))
    screen = np.fft.ifft2(noise * np.sqrt(psd) / (n * spacing)).real * n * n
    return screen * 500.0 / (2 * np.pi)  # rad at 500 nm -> nm


def bilinear(grid, spacing, x, y, periodic):
    """Samples a centred grid (row <-> y, column <-> x) at (x, y) by bilinear interpolation;
    periodic screens wrap, a mirror is zero one pitch beyond its edge actuators."""
    n = grid.shape[0]
    u = x / spacing + (n - 1) / 2
    v = y / spacing + (n - 1) / 2
    i0, j0 = np.floor(v).astype(int), np.floor(u).astype(int)
    fv, fu = v - i0, u - j0
    if periodic:
        i0, j0 = i0 % n, j0 % n
        i1, j1 = (i0 + 1) % n, (j0 + 1) % n
        g = grid
    else:
        g = np.pad(grid, 1)
        i0, j0 = np.clip(i0 + 1, 0, n + 1), np.clip(j0 + 1, 0, n + 1)
        i1, j1 = np.clip(i0 + 1, 0, n + 1), np.clip(j0 + 1, 0, n + 1)
    return (
        g[i0, j0] * (1 - fu) * (1 - fv) + g[i0, j1] * fu * (1 - fv) + g[i1, j0] * (1 - fu) * fv + g[i1, j1] * fu * fv
    )


class Sensor:
    """A geometric Shack-Hartmann sensor: slope = mean OPD difference across a subaperture."""

    def __init__(self, info, diameter, samples=4):
        self.info = info
        n = info["subapertures"]
        self.samples = samples
        x = (np.arange(n * samples + 1) / (n * samples) - 0.5) * diameter
        self.x, self.y = np.meshgrid(x, x)
        self.direction = np.array(info["direction_arcsec"]) * ARCSEC
        self.height = info["height_m"]  # None for a natural star

    def footprint(self, h):
        """The sensor's sample points on a layer at height h (the cone of a laser star)."""
        scale = 1.0 - h / self.height if self.height else 1.0
        return self.x * scale + self.direction[0] * h, self.y * scale + self.direction[1] * h

    def slopes(self, wavefront, sigma, rng):
        n, k = self.info["subapertures"], self.samples
        dx = wavefront[:, k::k] - wavefront[:, :-k:k]  # right minus left edge, every row
        dy = wavefront[k::k, :] - wavefront[:-k:k, :]  # bottom minus top edge, every column
        sx = dx[:-1].reshape(n, k, n).mean(axis=1) * 0.5 + dx[1:].reshape(n, k, n).mean(axis=1) * 0.5
        sy = dy[:, :-1].reshape(n, n, k).mean(axis=2) * 0.5 + dy[:, 1:].reshape(n, n, k).mean(axis=2) * 0.5
        s = np.concatenate([sx.ravel(), sy.ravel()])
        return s + sigma * rng.standard_normal(s.size)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default="ltao-small", help="a preset or a TOML file (one ground mirror)")
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--executor", default="serial", choices=["serial", "threads", "gpu"])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--plot", help="write the residual RMS over time to this PNG (needs matplotlib)")
    args = parser.parse_args()

    scenario = fewha.Scenario(args.scenario)
    (mirror,) = scenario.mirrors
    rng = np.random.default_rng(args.seed)
    reconstructor = fewha.Reconstructor(scenario, executor=args.executor)
    sensors = [Sensor(s, scenario.diameter) for s in scenario.sensors]
    dt = 1.0 / scenario.loop_rate_hz

    # The atmosphere: the scenario's layer heights and fractions, frozen flow at 10 m/s.
    r0, outer, spacing, n_screen = 0.157, 25.0, 0.125, 512
    layers = []
    for i, layer in enumerate(scenario.layers):
        r0_l = r0 * layer["cn2_fraction"] ** (-3 / 5)
        wind = 10.0 * np.array([np.cos(i * 2.1), np.sin(i * 2.1)])
        layers.append((layer["height_m"], von_karman_screen(n_screen, spacing, r0_l, outer, rng), wind))

    # The science target on axis: an annular pupil sampled at 64 x 64, evaluated at 2.2 um.
    xs = (np.arange(64) / 63 - 0.5) * scenario.diameter
    px, py = np.meshgrid(xs, xs)
    radius = np.hypot(px, py)
    pupil = (radius <= scenario.diameter / 2) & (radius >= scenario.obstruction * scenario.diameter / 2)
    wavelength_nm = 2200.0

    def atmosphere(x, y, h_offset_fn, t):
        total = 0.0
        for h, screen, wind in layers:
            lx, ly = h_offset_fn(h)
            total = total + bilinear(screen, spacing, lx - wind[0] * t, ly - wind[1] * t, periodic=True)
        return total

    def mirror_surface(commands, x, y):
        grid = commands.reshape(mirror["actuators"], mirror["actuators"])
        return bilinear(grid, mirror["pitch_m"], x, y, periodic=False)

    applied = np.zeros(scenario.command_count, np.float32)  # the shape on the mirror now
    strehl, open_strehl, rms_series, step_ms = [], [], [], []
    settle = args.steps // 4
    for t_index in range(args.steps):
        t = t_index * dt
        frame = np.empty(scenario.slope_count, np.float32)
        for s in sensors:
            x, y = s.footprint(0.0)
            wave = atmosphere(x, y, s.footprint, t) - mirror_surface(applied, x, y)
            o = s.info["slope_offset"]
            frame[o : o + s.info["slope_count"]] = s.slopes(wave, s.info["noise_sigma_nm"], rng)
        start = time.perf_counter()
        result = reconstructor.step(frame)
        step_ms.append((time.perf_counter() - start) * 1e3)
        # The residual on axis with the shape the slopes were read through, then the new one.
        science = atmosphere(px, py, lambda h: (px, py), t)
        residual = (science - mirror_surface(applied, px, py))[pupil]
        uncorrected = science[pupil]
        rms = residual.std()
        rms_series.append(rms)
        if t_index >= settle:
            strehl.append(np.exp(-((2 * np.pi * rms / wavelength_nm) ** 2)))
            open_strehl.append(np.exp(-((2 * np.pi * uncorrected.std() / wavelength_nm) ** 2)))
        if result.good:
            applied = result.commands
        else:
            print(f"step {t_index}: bad frame ({result.reason}); the mirror holds")

    print(f"{args.scenario}: {args.steps} steps at {scenario.loop_rate_hz:.0f} Hz, {args.executor} executor")
    print(f"  on-axis Strehl at {wavelength_nm / 1000:.1f} um (long exposure over steps {settle}..{args.steps}):")
    print(f"    corrected   {np.mean(strehl):.3f}   (residual RMS {np.mean(rms_series[settle:]):.1f} nm)")
    print(f"    uncorrected {np.mean(open_strehl):.2e}")
    print(f"  reconstruction per step from Python: median {np.median(step_ms):.3f} ms")

    if args.plot:
        try:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
        except ImportError:
            print("  (no matplotlib: no plot)")
            return
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.plot(np.arange(args.steps) * dt * 1e3, rms_series)
        ax.set_xlabel("time [ms]")
        ax.set_ylabel("on-axis residual RMS [nm]")
        ax.set_yscale("log")
        ax.set_title(f"fewha from Python: {args.scenario}")
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
        print(f"  wrote {args.plot}")


if __name__ == "__main__":
    main()
