//! The wavelets' tables: the Daubechies analysis filters, exactly PyWavelets'
//! `Wavelet('dbK').dec_lo` and `.dec_hi`, each float64 value rounded to the nearest f32. One
//! [`WaveletTable`] per wavelet; [`super::Wavelet`] names them.
//!
//! The literals are the shortest decimal strings that identify those f32 values (so the
//! compiler's decimal -> f32 conversion reproduces `np.float32(pywt_value)` exactly); the
//! float64 values from PyWavelets are given in the comments. Note PyWavelets' order: `dec_lo`
//! is the *reversed* textbook scaling filter (db2: `h3, h2, h1, h0`), and
//! `dec_hi[k] = (-1)^(k+1) dec_lo[F-1-k]`. The golden test checks these tables against
//! `tests/data/wavelet/filters.txt`.

use super::WaveletTable;
use core::f32::consts::FRAC_1_SQRT_2;

/// db1 (Haar): the low-pass (`dec_lo`) and high-pass (`dec_hi`) analysis filters.
pub(crate) const DB1: WaveletTable = WaveletTable {
    dec_lo: &[
        FRAC_1_SQRT_2, // 0.7071067811865476 (f32: 0.70710677)
        FRAC_1_SQRT_2, // 0.7071067811865476
    ],
    dec_hi: &[
        -FRAC_1_SQRT_2, // -0.7071067811865476
        FRAC_1_SQRT_2,  // 0.7071067811865476
    ],
};

/// db2: the low-pass (`dec_lo`) and high-pass (`dec_hi`) analysis filters.
pub(crate) const DB2: WaveletTable = WaveletTable {
    dec_lo: &[
        -0.12940952, // -0.12940952255126037
        0.22414386,  // 0.2241438680420134
        0.8365163,   // 0.8365163037378079
        0.4829629,   // 0.48296291314453416
    ],
    dec_hi: &[
        -0.4829629,  // -0.48296291314453416
        0.8365163,   // 0.8365163037378079
        -0.22414386, // -0.2241438680420134
        -0.12940952, // -0.12940952255126037
    ],
};

/// db3: the low-pass (`dec_lo`) and high-pass (`dec_hi`) analysis filters.
pub(crate) const DB3: WaveletTable = WaveletTable {
    dec_lo: &[
        0.035226293, // 0.03522629188570953
        -0.08544128, // -0.08544127388202666
        -0.13501102, // -0.13501102001025458
        0.4598775,   // 0.45987750211849154
        0.8068915,   // 0.8068915093110925
        0.33267054,  // 0.33267055295008263
    ],
    dec_hi: &[
        -0.33267054, // -0.33267055295008263
        0.8068915,   // 0.8068915093110925
        -0.4598775,  // -0.45987750211849154
        -0.13501102, // -0.13501102001025458
        0.08544128,  // 0.08544127388202666
        0.035226293, // 0.03522629188570953
    ],
};

/// db4: the low-pass (`dec_lo`) and high-pass (`dec_hi`) analysis filters.
pub(crate) const DB4: WaveletTable = WaveletTable {
    dec_lo: &[
        -0.010597402, // -0.010597401785069032
        0.03288301,   // 0.0328830116668852
        0.030841382,  // 0.030841381835560764
        -0.18703482,  // -0.18703481171909309
        -0.02798377,  // -0.027983769416859854
        0.6308808,    // 0.6308807679298589
        0.71484655,   // 0.7148465705529157
        0.23037781,   // 0.2303778133088965
    ],
    dec_hi: &[
        -0.23037781,  // -0.2303778133088965
        0.71484655,   // 0.7148465705529157
        -0.6308808,   // -0.6308807679298589
        -0.02798377,  // -0.027983769416859854
        0.18703482,   // 0.18703481171909309
        0.030841382,  // 0.030841381835560764
        -0.03288301,  // -0.0328830116668852
        -0.010597402, // -0.010597401785069032
    ],
};
