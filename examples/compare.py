"""fewha against a host simulator's own reconstructor, on the same configuration and seeds.

    python examples/compare.py soapy examples/soapy/ltao_8m.yaml [more.yaml ...] [--steps N] [--settle S]
    python examples/compare.py specula examples/specula/ltao_8m.yml [--steps N] [--settle S]

Each configuration runs twice in the host: with its own reconstructor (soapy: ``MVM``;
SPECULA: its interaction-matrix calibration and modal reconstructor with its integrator) and
with fewha (``fewha.soapy`` / ``fewha.specula``). The long-exposure Strehl comes from the
host's own PSF code, started after ``--settle`` frames; the time per step is the median of
the reconstruction call (fewha's own compute and the adapter's whole call, conversions
included). Prints a Markdown table (docs/python.md, "Inside a host simulator").
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("host", choices=["soapy", "specula"])
    parser.add_argument("configs", nargs="+", type=Path)
    parser.add_argument("--steps", type=int, default=None, help="frames per run (default: the file's)")
    parser.add_argument("--settle", type=int, default=50, help="frames before the long exposure starts")
    args = parser.parse_args(argv)
    adapter = importlib.import_module(f"fewha.{args.host}")
    own = {"soapy": "MVM", "specula": "specula"}[args.host]
    print(f"| {args.host} configuration | frames (settle) | science | {own} Strehl | fewha Strehl | "
          f"{own} ms/step | fewha ms/step (own compute) |")
    print("|---|---|---|---|---|---|---|")
    for path in args.configs:
        if not path.exists():
            print(f"{path}: no such file", file=sys.stderr)
            return 2
        host = adapter.run(str(path), own, steps=args.steps, settle=args.settle)
        ours = adapter.run(str(path), "fewha", steps=args.steps, settle=args.settle)
        # soapy lists its cameras' Strehl ratios; SPECULA names its PSF objects.
        for run in (host, ours):
            if isinstance(run["strehl"], dict):
                run["names"] = list(run["strehl"])
                run["strehl"] = list(run["strehl"].values())
        for i, (a, b) in enumerate(zip(host["strehl"], ours["strehl"])):
            name = path.stem if i == 0 else ""
            frames = f"{host['steps']} ({host['settle']})" if i == 0 else ""
            times = (f"{host['step_ms']:.3f} | {ours['step_ms']:.3f} ({ours['fewha']['step_ms']:.3f})"
                     if i == 0 else " | ")
            science = host.get("names", range(len(host["strehl"])))[i]
            print(f"| {name} | {frames} | {science} | {a:.3f} | {b:.3f} | {times} |")
        mean_host = sum(host["strehl"]) / len(host["strehl"])
        mean_ours = sum(ours["strehl"]) / len(ours["strehl"])
        if len(host["strehl"]) > 1:
            print(f"| | | mean | {mean_host:.3f} | {mean_ours:.3f} | | |")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
