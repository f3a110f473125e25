#!/usr/bin/env python3
"""Generate the golden files for fewha-core's wavelet transform (tests/wavelet_golden.rs).

Reference: PyWavelets `wavedec2(x, wavelet, mode='periodization', level=J)`, packed into one
n x n array by `coeffs_to_array` (that packing is fewha's Mallat layout).

Files written next to this script (all plain text, one header line, then one value per line):

  filters.txt                 header, then lines `dbK lo|hi v0 v1 ...` (PyWavelets dec_lo/dec_hi, repr)
  input_n{n}.txt              header `input n N seed S`, then n*n row-major values.  The values are
                              standard normal draws rounded to float32 (so f32 code sees the exact
                              same input as PyWavelets' float64 code), printed as the shortest
                              float32 repr.
  fwd_{w}_n{n}_L{J}.txt       header `forward wavelet W n N levels J`, then the n*n Mallat-layout
                              coefficients computed in float64 by PyWavelets, printed with repr
                              (round-trip exact float64).
  layout_n{n}_L{J}.txt        header `layout n N levels J`, then per Mallat index (row-major)
                              `j O`: the scale j (0 = approximation and coarsest details) and the
                              orientation O (A, H = cH 'da', V = cV 'ad', D = cD 'dd').

Usage:  pip install PyWavelets numpy;  python3 make_golden.py   (deterministic; rerun to refresh)
"""
import os
import warnings

import numpy as np
import pywt

HERE = os.path.dirname(os.path.abspath(__file__))
WAVELETS = ["db1", "db2", "db3", "db4"]
SEED_BASE = 20250
LAYOUTS = [(8, 2), (16, 4), (32, 3)]


def cases():
    """(n, wavelet, levels) triples, sized so that the files stay well under 400 KB."""
    out = []
    out.append((1, "db3", 0))  # n = 1: only level 0 (identity) exists
    for n in (2, 4, 8, 16):
        m = n.bit_length() - 1
        levels = sorted({1, 2, m} & set(range(1, m + 1)))
        for w in WAVELETS:
            for lv in levels:
                out.append((n, w, lv))
    out.append((4, "db2", 0))  # level 0: identity
    for w in WAVELETS:  # n = 32: full depth for every wavelet, plus db3 at one level
        out.append((32, w, 5))
    out.append((32, "db3", 1))
    out.append((64, "db3", 6))  # the default wavelet at full depth
    return out


def write(path, header, values_text):
    with open(path, "w") as f:
        f.write(header + "\n")
        for v in values_text:
            f.write(v + "\n")


def main():
    # Full-depth decompositions give sub-bands shorter than the filter: PyWavelets warns
    # ("level too high") but computes the periodic convolution anyway; that is what we want.
    warnings.simplefilter("ignore")
    with open(os.path.join(HERE, "filters.txt"), "w") as f:
        f.write("filters pywt %s\n" % pywt.__version__)
        for w in WAVELETS:
            wv = pywt.Wavelet(w)
            f.write("%s lo %s\n" % (w, " ".join(repr(float(v)) for v in wv.dec_lo)))
            f.write("%s hi %s\n" % (w, " ".join(repr(float(v)) for v in wv.dec_hi)))

    inputs = {}
    for n, w, lv in cases():
        if n not in inputs:
            rng = np.random.default_rng(SEED_BASE + n)
            x32 = rng.standard_normal((n, n)).astype(np.float32)
            inputs[n] = x32.astype(np.float64)
            write(
                os.path.join(HERE, "input_n%d.txt" % n),
                "input n %d seed %d" % (n, SEED_BASE + n),
                (np.format_float_positional(v, unique=True) for v in x32.ravel()),
            )
        x = inputs[n]
        coeffs = pywt.wavedec2(x, w, mode="periodization", level=lv)
        arr, _slices = pywt.coeffs_to_array(coeffs)
        assert arr.shape == (n, n) and arr.dtype == np.float64
        write(
            os.path.join(HERE, "fwd_%s_n%d_L%d.txt" % (w, n, lv)),
            "forward wavelet %s n %d levels %d" % (w, n, lv),
            (repr(float(v)) for v in arr.ravel()),
        )

    # The layout: scale j and orientation of every Mallat index, from coeffs_to_array's slices.
    # coeffs[0] is the approximation (j = 0), coeffs[i] for i = 1..J the details from coarse
    # (j = 0) to fine (j = J - 1); 'da' = cH = Horizontal, 'ad' = cV = Vertical, 'dd' = Diagonal.
    for n, lv in LAYOUTS:
        x = np.zeros((n, n))
        _arr, slices = pywt.coeffs_to_array(pywt.wavedec2(x, "db1", mode="periodization", level=lv))
        label = np.full((n, n), "", dtype=object)
        label[slices[0]] = "0 A"
        for i in range(1, lv + 1):
            for key, o in (("da", "H"), ("ad", "V"), ("dd", "D")):
                label[slices[i][key]] = "%d %s" % (i - 1, o)
        assert all(v != "" for v in label.ravel())
        write(
            os.path.join(HERE, "layout_n%d_L%d.txt" % (n, lv)),
            "layout n %d levels %d" % (n, lv),
            label.ravel(),
        )


if __name__ == "__main__":
    main()
