// The FEWHA step in WGSL: one entry point per kernel of the core (fewha-core), each thread
// computing one output element with exactly the core's expression, terms in the core's order,
// and every sum by the core's reduction (docs/design.md §3.9: 256-element blocks, a halving tree
// inside each block, blocks added sequentially). No fused multiply-add is written anywhere.
//
// Bindings (one layout for every kernel):
//   tu  the plan's u32 tables and the descriptor records (see src/tables.rs)
//   tf  the plan's f32 tables (interpolation weights, scales, prior, preconditioner, filters)
//   w   every vector of the step: state, scratch, inputs, PCG scalars
//   st  the step's status words (breakdown, bad command, iterations, residual norm)
//   P   this dispatch's parameters (a uniform slot with a dynamic offset)

struct Params {
    p0: u32, p1: u32, p2: u32, p3: u32, p4: u32, p5: u32, p6: u32, p7: u32,
    p8: u32, p9: u32, p10: u32, p11: u32, p12: u32, p13: u32, p14: u32, p15: u32,
}

@group(0) @binding(0) var<storage, read> tu: array<u32>;
@group(0) @binding(1) var<storage, read> tf: array<f32>;
@group(0) @binding(2) var<storage, read_write> w: array<f32>;
@group(0) @binding(3) var<storage, read_write> st: array<atomic<u32>>;
@group(0) @binding(4) var<uniform> P: Params;

const NONE: u32 = 0xffffffffu;
// Status words.
const ST_BROKEN: u32 = 0u;       // 1 after a PCG breakdown
const ST_KIND: u32 = 1u;         // 0 non-finite, 1 non-positive
const ST_AT: u32 = 2u;           // iteration of the breakdown
const ST_BAD_COMMAND: u32 = 3u;  // first non-finite command index, NONE if none
const ST_ITERATIONS: u32 = 4u;   // PCG iterations completed
const ST_RESIDUAL: u32 = 5u;     // bits of the residual norm
const ST_CONVERGED: u32 = 6u;    // 1 when rho = 0 stopped the PCG without error
// PCG scalars in w at P.p4 / P.p7 / P.p2: rho_old, alpha_old, alpha, beta.

// Pair record (one separable interpolation P, docs/design.md §3.1).
const PR_SRC: u32 = 0u; const PR_SRC_N: u32 = 1u; const PR_TMP: u32 = 2u; const PR_NX: u32 = 3u;
const PR_XI: u32 = 4u; const PR_XW0: u32 = 5u; const PR_XW1: u32 = 6u;
const PR_YI: u32 = 7u; const PR_YW0: u32 = 8u; const PR_YW1: u32 = 9u;
const PR_ROW_LO: u32 = 10u; const PR_ROW_HI: u32 = 11u; const PR_XR: u32 = 12u; const PR_YR: u32 = 13u;
const PR_ADJ_IN: u32 = 14u;
// Unit record (a target accumulating pairs in order): out, side, pair list, count.
// Layer record: n, levels, data offset (coefficient offset), pair list, count.
const LR_N: u32 = 0u; const LR_LEVELS: u32 = 1u; const LR_OFF: u32 = 2u; const LR_PAIRS: u32 = 3u; const LR_COUNT: u32 = 4u;
// WFS record.
const WR_NS: u32 = 0u; const WR_K: u32 = 1u; const WR_NODES: u32 = 2u; const WR_WAVE: u32 = 3u;
const WR_SLOPES: u32 = 4u; const WR_ADJ: u32 = 5u; const WR_ILLUM: u32 = 6u; const WR_SCALE: u32 = 7u;
const WR_ACTIVE: u32 = 8u; const WR_COUNT: u32 = 9u; const WR_INV_VAR: u32 = 10u; const WR_TT: u32 = 11u;
const WR_MEASURED: u32 = 12u; const WR_PARTIALS: u32 = 13u; const WR_BLOCKS: u32 = 14u;
const WR_NOISE_BLOCKS: u32 = 15u; // tf offset of the 2 x 2 inverse covariances, NONE if round

fn finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

fn stopped() -> bool {
    return atomicLoad(&st[ST_BROKEN]) != 0u || atomicLoad(&st[ST_CONVERGED]) != 0u;
}

// ---- propagation -------------------------------------------------------------------------

// x pass of P for the pairs listed at P.p0 (P.p1 of them; workgroup z = pair):
// t[r][j] = w0x[j] s[r][ix[j]] + w1x[j] s[r][ix[j] + 1] over the source rows in use.
@compute @workgroup_size(64)
fn prop_x(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let pr = tu[P.p0 + wid.z];
    let nx = tu[pr + PR_NX];
    let lo = tu[pr + PR_ROW_LO];
    let hi = tu[pr + PR_ROW_HI];
    if (gid.x >= (hi - lo) * nx) { return; }
    let r = lo + gid.x / nx;
    let j = gid.x % nx;
    let i = tu[tu[pr + PR_XI] + j];
    let s = tu[pr + PR_SRC] + r * tu[pr + PR_SRC_N] + i;
    w[tu[pr + PR_TMP] + r * nx + j] = tf[tu[pr + PR_XW0] + j] * w[s] + tf[tu[pr + PR_XW1] + j] * w[s + 1u];
}

// y pass of P into the units listed at P.p0 (workgroup z = unit), the unit's pairs in order:
// out = a t0 + b t1 for the first, out = out + (a t0 + b t1) for the next.
@compute @workgroup_size(64)
fn prop_y(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let u = tu[P.p0 + wid.z];
    let nx = tu[u + 1u];
    if (gid.x >= nx * nx) { return; }
    let i = gid.x / nx;
    let j = gid.x % nx;
    var acc = 0.0;
    for (var q = 0u; q < tu[u + 3u]; q++) {
        let pr = tu[tu[u + 2u] + q];
        let r = tu[tu[pr + PR_YI] + i];
        let tmp = tu[pr + PR_TMP];
        let v = tf[tu[pr + PR_YW0] + i] * w[tmp + r * nx + j] + tf[tu[pr + PR_YW1] + i] * w[tmp + (r + 1u) * nx + j];
        if (q == 0u) { acc = v; } else { acc = acc + v; }
    }
    w[tu[u] + gid.x] = acc;
}

// Transposed y pass for the pairs at P.p0: t[r][j] = sum over target rows i touching r,
// ascending, of w0y[i] y[i][j] (index r) or w1y[i] y[i][j] (index r - 1), from 0.
@compute @workgroup_size(64)
fn prop_yt(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let pr = tu[P.p0 + wid.z];
    let nx = tu[pr + PR_NX];
    let lo = tu[pr + PR_ROW_LO];
    let hi = tu[pr + PR_ROW_HI];
    if (gid.x >= (hi - lo) * nx) { return; }
    let r = lo + gid.x / nx;
    let j = gid.x % nx;
    let yr = tu[pr + PR_YR] + 2u * r;
    let yin = tu[pr + PR_ADJ_IN];
    let yi = tu[pr + PR_YI];
    var t = 0.0;
    for (var i = tu[yr]; i < tu[yr + 1u]; i++) {
        let y = w[yin + i * nx + j];
        let idx = tu[yi + i];
        if (idx == r) {
            t = t + tf[tu[pr + PR_YW0] + i] * y;
        } else if (idx + 1u == r) {
            t = t + tf[tu[pr + PR_YW1] + i] * y;
        }
    }
    w[tu[pr + PR_TMP] + r * nx + j] = t;
}

// Transposed x pass, per layer (records at P.p0, workgroup z = layer) into the accumulator at
// P.p2 + the layer's offset: the layer's pairs (sensors ascending), target columns ascending.
@compute @workgroup_size(64)
fn prop_xt(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let lr = tu[P.p0 + wid.z];
    let n = tu[lr + LR_N];
    if (gid.x >= n * n) { return; }
    let r = gid.x / n;
    let s = gid.x % n;
    var acc = 0.0;
    for (var q = 0u; q < tu[lr + LR_COUNT]; q++) {
        let pr = tu[tu[lr + LR_PAIRS] + q];
        if (r < tu[pr + PR_ROW_LO] || r >= tu[pr + PR_ROW_HI]) { continue; }
        let nx = tu[pr + PR_NX];
        let xr = tu[pr + PR_XR] + 2u * s;
        let xi = tu[pr + PR_XI];
        let tmp = tu[pr + PR_TMP] + r * nx;
        for (var j = tu[xr]; j < tu[xr + 1u]; j++) {
            let idx = tu[xi + j];
            if (idx == s) {
                acc = acc + tf[tu[pr + PR_XW0] + j] * w[tmp + j];
            } else if (idx + 1u == s) {
                acc = acc + tf[tu[pr + PR_XW1] + j] * w[tmp + j];
            }
        }
    }
    w[P.p2 + tu[lr + LR_OFF] + gid.x] = acc;
}

// ---- Shack-Hartmann and noise ------------------------------------------------------------

// Gamma for the WFS records at P.p0 (workgroup z = sensor), one subaperture per thread: the
// lit cells' slopes summed in row-major cell order from 0, times the scale (0 if inactive);
// P.p2 = 1 adds the measured slopes (pseudo-open-loop slopes).
@compute @workgroup_size(64)
fn sh_forward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let g = tu[P.p0 + wid.z];
    let ns = tu[g + WR_NS];
    let m = ns * ns;
    if (gid.x >= m) { return; }
    let k = tu[g + WR_K];
    let nf = ns * k;
    let nn = nf + 1u;
    let si = gid.x / ns;
    let sj = gid.x % ns;
    let wave = tu[g + WR_WAVE];
    let illum = tu[g + WR_ILLUM];
    var sx = 0.0;
    var sy = 0.0;
    for (var bi = 0u; bi < k; bi++) {
        let i = si * k + bi;
        for (var bj = 0u; bj < k; bj++) {
            let j = sj * k + bj;
            let w00 = w[wave + i * nn + j];
            let w01 = w[wave + i * nn + j + 1u];
            let w10 = w[wave + (i + 1u) * nn + j];
            let w11 = w[wave + (i + 1u) * nn + j + 1u];
            let cx = ((w01 - w00) + (w11 - w10)) * 0.5;
            let cy = ((w10 - w00) + (w11 - w01)) * 0.5;
            let lit = tu[illum + i * nf + j] != 0u;
            sx = sx + select(0.0, cx, lit);
            sy = sy + select(0.0, cy, lit);
        }
    }
    let scale = tf[tu[g + WR_SCALE] + gid.x];
    var x = select(scale * sx, 0.0, scale == 0.0);
    var y = select(scale * sy, 0.0, scale == 0.0);
    let out = tu[g + WR_SLOPES];
    if (P.p2 == 1u) {
        let meas = tu[g + WR_MEASURED];
        x = x + w[meas + gid.x];
        y = y + w[meas + m + gid.x];
    }
    w[out + gid.x] = x;
    w[out + m + gid.x] = y;
}

// Open loop: the sensor's slopes are the measured ones.
@compute @workgroup_size(64)
fn copy_measured(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let g = tu[P.p0 + wid.z];
    let ns = tu[g + WR_NS];
    if (gid.x >= 2u * ns * ns) { return; }
    w[tu[g + WR_SLOPES] + gid.x] = w[tu[g + WR_MEASURED] + gid.x];
}

var<workgroup> red_a: array<f32, 256>;
var<workgroup> red_b: array<f32, 256>;

// The halving tree of one 256-block in red_a and red_b (all 256 threads call it).
fn tree_pair(lid: u32) {
    workgroupBarrier();
    for (var s = 128u; s > 0u; s = s >> 1u) {
        if (lid < s) {
            red_a[lid] = red_a[lid] + red_a[lid + s];
            red_b[lid] = red_b[lid] + red_b[lid + s];
        }
        workgroupBarrier();
    }
}

// C^-1, part 1, workgroup (block, half, sensor): selects the active slopes (0 elsewhere) in
// place and writes the block's sum (for the tip-tilt means). P.p2 = 1 is the second pass of an
// elongated sensor (Pi B Pi), which leaves round-spot sensors alone.
@compute @workgroup_size(256)
fn noise_select(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let g = tu[P.p0 + wid.z];
    let ns = tu[g + WR_NS];
    let m = ns * ns;
    let blocks = tu[g + WR_BLOCKS];
    let idx = wid.x * 256u + lid;
    let slot = tu[g + WR_SLOPES] + wid.y * m + idx;
    let skip = P.p2 == 1u && tu[g + WR_NOISE_BLOCKS] == NONE;
    var v = 0.0;
    if (idx < m && !skip) {
        v = select(0.0, w[slot], tu[tu[g + WR_ACTIVE] + idx] != 0u);
        w[slot] = v;
    }
    red_a[lid] = v;
    red_b[lid] = 0.0;
    tree_pair(lid);
    if (lid == 0u && wid.x < blocks && !skip) {
        w[tu[g + WR_PARTIALS] + wid.y * blocks + wid.x] = red_a[0];
    }
}

// C^-1, part 2, one slope per thread: tip-tilt-blind sensors subtract the mean of their half
// (blocks added in order, one division by the active count; 0 on inactive subapertures);
// then round-spot sensors multiply every slope by sigma^-2 (elongated ones apply their blocks
// next, and P.p2 = 1 is their second projection).
@compute @workgroup_size(64)
fn noise_finish(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let g = tu[P.p0 + wid.z];
    let ns = tu[g + WR_NS];
    let m = ns * ns;
    if (gid.x >= 2u * m) { return; }
    let round = tu[g + WR_NOISE_BLOCKS] == NONE;
    if (P.p2 == 1u && round) { return; }
    let half = gid.x / m;
    let i = gid.x % m;
    let slot = tu[g + WR_SLOPES] + gid.x;
    var s = w[slot];
    let count = tu[g + WR_COUNT];
    if (tu[g + WR_TT] != 0u && count != 0u) {
        let blocks = tu[g + WR_BLOCKS];
        let partials = tu[g + WR_PARTIALS] + half * blocks;
        var total = 0.0;
        for (var b = 0u; b < blocks; b++) {
            total = total + w[partials + b];
        }
        let mean = total / f32(count);
        s = select(0.0, s - mean, tu[tu[g + WR_ACTIVE] + i] != 0u);
    }
    if (round) {
        w[slot] = s * bitcast<f32>(tu[g + WR_INV_VAR]);
    } else {
        w[slot] = s;
    }
}

// The elongated spot's blocks, one subaperture per thread: (x, y) = (a x + b y, b x + c y).
@compute @workgroup_size(64)
fn noise_blocks(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let g = tu[P.p0 + wid.z];
    let ns = tu[g + WR_NS];
    let m = ns * ns;
    let blocks = tu[g + WR_NOISE_BLOCKS];
    if (gid.x >= m || blocks == NONE) { return; }
    let slot = tu[g + WR_SLOPES] + gid.x;
    let a = tf[blocks + 3u * gid.x];
    let b = tf[blocks + 3u * gid.x + 1u];
    let c = tf[blocks + 3u * gid.x + 2u];
    let u = w[slot];
    let v = w[slot + m];
    w[slot] = a * u + b * v;
    w[slot + m] = b * u + c * v;
}

// The weighted (gx, gy) of cell (ci, cj): scale * C^-1 s of its subaperture when lit, else 0.
fn cell_weights(g: u32, ci: i32, cj: i32) -> vec2<f32> {
    let ns = tu[g + WR_NS];
    let k = tu[g + WR_K];
    let nf = i32(ns * k);
    if (ci < 0 || cj < 0 || ci >= nf || cj >= nf) { return vec2<f32>(0.0, 0.0); }
    let lit = tu[tu[g + WR_ILLUM] + u32(ci * nf + cj)] != 0u;
    let s = (u32(ci) / k) * ns + u32(cj) / k;
    let scale = tf[tu[g + WR_SCALE] + s];
    let slopes = tu[g + WR_SLOPES];
    let wx = scale * w[slopes + s];
    let wy = scale * w[slopes + ns * ns + s];
    return select(vec2<f32>(0.0, 0.0), vec2<f32>(wx, wy), lit);
}

// Gamma^T, one node per thread: cells (p-1, q-1), (p-1, q), (p, q-1), (p, q) in that order.
@compute @workgroup_size(64)
fn sh_adjoint(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let g = tu[P.p0 + wid.z];
    let nn = tu[g + WR_NODES];
    if (gid.x >= nn * nn) { return; }
    let p = i32(gid.x / nn);
    let q = i32(gid.x % nn);
    let a = cell_weights(g, p - 1, q - 1);
    let a1 = cell_weights(g, p - 1, q);
    let b = cell_weights(g, p, q - 1);
    let b1 = cell_weights(g, p, q);
    var acc = 0.0;
    acc = acc + (a.x + a.y) * 0.5;
    acc = acc + (a1.y - a1.x) * 0.5;
    acc = acc + (b.x - b.y) * 0.5;
    acc = acc - (b1.x + b1.y) * 0.5;
    w[tu[g + WR_ADJ] + gid.x] = acc;
}

// ---- wavelets (periodized Daubechies, docs/design.md §3.4) -------------------------------
// Layer records at P.p0 (workgroup z = layer), data at P.p2 + offset, scratch at P.p3 + offset,
// level P.p4, filters at tf[P.p5] (lo) and tf[P.p5 + 8] (hi), P.p6 taps.

fn wrap(x: i32, s: i32) -> i32 {
    return ((x % s) + s) % s;
}

// Level P.p4 of layer record z: grid side n, block side s, data and scratch offsets, h = taps
// / 2, and whether the layer has that level (`present`).
struct Level {
    present: bool,
    n: u32,
    s: u32,
    half: u32,
    data: u32,
    tmp: u32,
    h: i32,
}

fn level_of(z: u32) -> Level {
    let lr = tu[P.p0 + z];
    let n = tu[lr + LR_N];
    let s = n >> P.p4;
    let off = tu[lr + LR_OFF];
    return Level(P.p4 < tu[lr + LR_LEVELS], n, s, s / 2u, P.p2 + off, P.p3 + off, i32(P.p6 / 2u));
}

// Forward column pass: scratch row o (low) and s/2 + o (high) from data rows (2o + h - k) mod s.
@compute @workgroup_size(64)
fn dwt_columns(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let v = level_of(wid.z);
    if (!v.present || gid.x >= v.half * v.s) { return; }
    let o = gid.x / v.s;
    let c = gid.x % v.s;
    var a = 0.0;
    var d = 0.0;
    for (var k = 0u; k < P.p6; k++) {
        let row = u32(wrap(2 * i32(o) + v.h - i32(k), i32(v.s)));
        let x = w[v.data + row * v.n + c];
        a = a + tf[P.p5 + k] * x;
        d = d + tf[P.p5 + 8u + k] * x;
    }
    w[v.tmp + o * v.s + c] = a;
    w[v.tmp + (v.half + o) * v.s + c] = d;
}

// Forward row pass: data[r][o] (low) and data[r][s/2 + o] (high) from scratch row r.
@compute @workgroup_size(64)
fn dwt_rows(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let v = level_of(wid.z);
    if (!v.present || gid.x >= v.half * v.s) { return; }
    let r = gid.x / v.half;
    let o = gid.x % v.half;
    var a = 0.0;
    var d = 0.0;
    for (var k = 0u; k < P.p6; k++) {
        let x = w[v.tmp + r * v.s + u32(wrap(2 * i32(o) + v.h - i32(k), i32(v.s)))];
        a = a + tf[P.p5 + k] * x;
        d = d + tf[P.p5 + 8u + k] * x;
    }
    w[v.data + r * v.n + o] = a;
    w[v.data + r * v.n + v.half + o] = d;
}

// Transposed row pass: scratch[r][t] gathers, k ascending where m = (t + k - h) mod s is even,
// lo[k] a[m/2] then hi[k] d[m/2] from data row r.
@compute @workgroup_size(64)
fn idwt_rows(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let v = level_of(wid.z);
    if (!v.present || gid.x >= v.s * v.s) { return; }
    let r = gid.x / v.s;
    let t = gid.x % v.s;
    var acc = 0.0;
    for (var k = 0u; k < P.p6; k++) {
        let m = u32(wrap(i32(t) + i32(k) - v.h, i32(v.s)));
        if (m % 2u == 0u) {
            let o = m / 2u;
            acc = acc + tf[P.p5 + k] * w[v.data + r * v.n + o];
            acc = acc + tf[P.p5 + 8u + k] * w[v.data + r * v.n + v.half + o];
        }
    }
    w[v.tmp + r * v.s + t] = acc;
}

// Transposed column pass: data[t][c] gathers scratch rows o = m / 2 (low) and s/2 + o (high).
@compute @workgroup_size(64)
fn idwt_columns(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let v = level_of(wid.z);
    if (!v.present || gid.x >= v.s * v.s) { return; }
    let t = gid.x / v.s;
    let c = gid.x % v.s;
    var y = 0.0;
    for (var k = 0u; k < P.p6; k++) {
        let m = u32(wrap(i32(t) + i32(k) - v.h, i32(v.s)));
        if (m % 2u == 0u) {
            let o = m / 2u;
            y = y + tf[P.p5 + k] * w[v.tmp + o * v.s + c];
            y = y + tf[P.p5 + 8u + k] * w[v.tmp + (v.half + o) * v.s + c];
        }
    }
    w[v.data + t * v.n + c] = y;
}

// ---- vectors (P.p0 = length) -------------------------------------------------------------

// dst[i] = src[i] (P.p1 src, P.p2 dst).
@compute @workgroup_size(64)
fn copy(@builtin(global_invocation_id) gid: vec3<u32>) {
    if (gid.x >= P.p0) { return; }
    w[P.p2 + gid.x] = w[P.p1 + gid.x];
}

// out = acc + D x (P.p1 acc, P.p2 x, P.p3 out, P.p4 D in tf); out = acc when P.p2 = NONE.
@compute @workgroup_size(64)
fn layer_out(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= P.p0) { return; }
    let a = w[P.p1 + i];
    if (P.p2 == NONE) {
        w[P.p3 + i] = a;
    } else {
        w[P.p3 + i] = a + tf[P.p4 + i] * w[P.p2 + i];
    }
}

// z = J^-1 r (P.p1 r, P.p2 z, P.p3 J^-1 in tf).
@compute @workgroup_size(64)
fn precondition(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= P.p0) { return; }
    w[P.p2 + i] = tf[P.p3 + i] * w[P.p1 + i];
}

// Warm restart: r = r + (b_new - b_old); b_old = b_new (P.p1 b_new, P.p2 b_old, P.p3 r).
@compute @workgroup_size(64)
fn restart(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= P.p0) { return; }
    let b = w[P.p1 + i];
    w[P.p3 + i] = w[P.p3 + i] + (b - w[P.p2 + i]);
    w[P.p2 + i] = b;
}

// Block partials of (a, b) and (c, d): P.p1..p4 the vectors, P.p5 / P.p6 the partials.
@compute @workgroup_size(256)
fn dot_pair(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = wid.x * 256u + lid;
    var x = 0.0;
    var y = 0.0;
    if (i < P.p0) {
        x = w[P.p1 + i] * w[P.p2 + i];
        y = w[P.p3 + i] * w[P.p4 + i];
    }
    red_a[lid] = x;
    red_b[lid] = y;
    tree_pair(lid);
    if (lid == 0u) {
        w[P.p5 + wid.x] = red_a[0];
        w[P.p6 + wid.x] = red_b[0];
    }
}

fn combine(at: u32, blocks: u32) -> f32 {
    var total = 0.0;
    for (var b = 0u; b < blocks; b++) {
        total = total + w[at + b];
    }
    return total;
}

fn breakdown(kind: u32, iteration: u32) {
    atomicStore(&st[ST_KIND], kind);
    atomicStore(&st[ST_AT], iteration);
    atomicStore(&st[ST_BROKEN], 1u);
}

// The PCG scalars of iteration P.p3 (one thread): P.p0 blocks, partials of rho at P.p1 and of
// mu at P.p2, scalars (rho_old, alpha_old, alpha, beta) at P.p4.
@compute @workgroup_size(1)
fn pcg_scalars() {
    if (stopped()) { return; }
    let rho = combine(P.p1, P.p0);
    let mu = combine(P.p2, P.p0);
    let it = P.p3;
    let sc = P.p4;
    if (!finite(rho) || !finite(mu)) { breakdown(0u, it); return; }
    if (rho == 0.0) { atomicStore(&st[ST_CONVERGED], 1u); return; }
    if (rho < 0.0) { breakdown(1u, it); return; }
    var beta = 0.0;
    var denominator = mu;
    if (it != 0u) {
        beta = rho / w[sc];
        denominator = mu - rho * beta / w[sc + 1u];
    }
    if (!finite(denominator) || !finite(beta)) { breakdown(0u, it); return; }
    if (denominator <= 0.0) { breakdown(1u, it); return; }
    let alpha = rho / denominator;
    if (!finite(alpha)) { breakdown(0u, it); return; }
    w[sc + 2u] = alpha;
    w[sc + 3u] = beta;
    w[sc] = rho;
    w[sc + 1u] = alpha;
    atomicStore(&st[ST_ITERATIONS], it + 1u);
}

// p = z + beta p, q = Mz + beta q (p = z, q = Mz on the first), c += alpha p, r -= alpha q.
// P.p1 z, P.p2 Mz, P.p3 p, P.p4 q, P.p5 c, P.p6 r, P.p7 scalars, P.p8 first.
@compute @workgroup_size(64)
fn pcg_update(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= P.p0 || stopped()) { return; }
    let alpha = w[P.p7 + 2u];
    let beta = w[P.p7 + 3u];
    var p = w[P.p1 + i];
    var q = w[P.p2 + i];
    if (P.p8 == 0u) {
        p = p + beta * w[P.p3 + i];
        q = q + beta * w[P.p4 + i];
    }
    w[P.p3 + i] = p;
    w[P.p4 + i] = q;
    w[P.p5 + i] = w[P.p5 + i] + alpha * p;
    w[P.p6 + i] = w[P.p6 + i] - alpha * q;
}

// ---- control (P.p0 = command count) ------------------------------------------------------

// a~ -> a^(1) in place (P.p1 fit, P.p2 a^(0), P.p3 a^(-1), P.p4 gain bits, P.p5 1 - gain bits,
// P.p6 1 closed loop / 0 open loop); the first non-finite command index goes to the status.
@compute @workgroup_size(64)
fn control(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= P.p0 || atomicLoad(&st[ST_BROKEN]) != 0u) { return; }
    let gain = bitcast<f32>(P.p4);
    let fit = w[P.p1 + i];
    let a0 = w[P.p2 + i];
    var v = 0.0;
    if (P.p6 == 1u) {
        v = a0 + gain * (fit - w[P.p3 + i]);
    } else {
        v = bitcast<f32>(P.p5) * a0 + gain * fit;
    }
    w[P.p1 + i] = v;
    if (!finite(v)) { atomicMin(&st[ST_BAD_COMMAND], i); }
}

fn frame_bad() -> bool {
    return atomicLoad(&st[ST_BROKEN]) != 0u || atomicLoad(&st[ST_BAD_COMMAND]) != NONE;
}

// Commit a good frame: a^(-1) = a^(0), a^(0) = a^(1) (P.p1 fit, P.p2 a^(0), P.p3 a^(-1)).
@compute @workgroup_size(64)
fn commit(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= P.p0 || frame_bad()) { return; }
    w[P.p3 + i] = w[P.p2 + i];
    w[P.p2 + i] = w[P.p1 + i];
}

// A bad frame resets the warm start: c = r = b_old = 0 (P.p1, P.p2, P.p3).
@compute @workgroup_size(64)
fn reset_warm_start(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= P.p0 || !frame_bad()) { return; }
    w[P.p1 + i] = 0.0;
    w[P.p2 + i] = 0.0;
    w[P.p3 + i] = 0.0;
}

// ||r|| of a good frame from the partials at P.p1 (P.p0 blocks).
@compute @workgroup_size(1)
fn residual_norm() {
    if (frame_bad()) { return; }
    atomicStore(&st[ST_RESIDUAL], bitcast<u32>(sqrt(combine(P.p1, P.p0))));
}

// ---- the least-squares fit of MCAO with L > M (fewha_core::solver::least_squares) ---------

const ST_FIT_STOP: u32 = 7u;     // 1 once the fit's CG has stopped this step

// v = w_t v inside the pupil mask, 0 outside; records at P.p0 (workgroup z = direction):
// [buffer, weight bits, points, mask offset in tu].
@compute @workgroup_size(64)
fn mask_weight(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let rec = tu[P.p0 + wid.z];
    if (gid.x >= tu[rec + 2u]) { return; }
    let slot = tu[rec] + gid.x;
    let inside = tu[tu[rec + 3u] + gid.x] != 0u;
    w[slot] = select(0.0, bitcast<f32>(tu[rec + 1u]) * w[slot], inside);
}

// r = y - q; p = r (P.p0 commands, P.p1 y, P.p2 q, P.p3 r, P.p4 p).
@compute @workgroup_size(64)
fn fit_init(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= P.p0) { return; }
    let r = w[P.p1 + i] - w[P.p2 + i];
    w[P.p3 + i] = r;
    w[P.p4 + i] = r;
}

// Fit scalars at P.p2: rr, the convergence threshold, alpha, beta. P.p0 blocks, P.p1 partials.
@compute @workgroup_size(1)
fn fit_start() {
    let rr = combine(P.p1, P.p0);
    w[P.p2] = rr;
    w[P.p2 + 1u] = rr * bitcast<f32>(P.p3);
}

// Start of an iteration: stop if rr <= threshold or rr is not finite.
@compute @workgroup_size(1)
fn fit_check() {
    let rr = w[P.p2];
    if (rr <= w[P.p2 + 1u] || !finite(rr)) { atomicStore(&st[ST_FIT_STOP], 1u); }
}

fn fit_stopped() -> bool {
    return atomicLoad(&st[ST_FIT_STOP]) != 0u;
}

// alpha = rr / (p, q), or stop unless 0 < (p, q) < inf.
@compute @workgroup_size(1)
fn fit_alpha() {
    if (fit_stopped()) { return; }
    let pq = combine(P.p1, P.p0);
    if (!(pq > 0.0 && finite(pq))) { atomicStore(&st[ST_FIT_STOP], 1u); return; }
    w[P.p2 + 2u] = w[P.p2] / pq;
}

// x = x + alpha p; r = r - alpha q (P.p0 commands, P.p1 x, P.p2 r, P.p3 p, P.p4 q, P.p5 scalars).
@compute @workgroup_size(64)
fn fit_update(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= P.p0 || fit_stopped()) { return; }
    let alpha = w[P.p5 + 2u];
    w[P.p1 + i] = w[P.p1 + i] + alpha * w[P.p3 + i];
    w[P.p2 + i] = w[P.p2 + i] - alpha * w[P.p4 + i];
}

// beta = (r, r) / rr; rr = (r, r).
@compute @workgroup_size(1)
fn fit_beta() {
    if (fit_stopped()) { return; }
    let next = combine(P.p1, P.p0);
    w[P.p2 + 3u] = next / w[P.p2];
    w[P.p2] = next;
}

// p = r + beta p (P.p0 commands, P.p1 r, P.p2 p, P.p3 scalars).
@compute @workgroup_size(64)
fn fit_direction(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= P.p0 || fit_stopped()) { return; }
    w[P.p2 + i] = w[P.p1 + i] + w[P.p3 + 3u] * w[P.p2 + i];
}
