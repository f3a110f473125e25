// The FEWHA step in WGSL: one entry point per kernel of the core (fewha-core), each thread
// computing one output element with exactly the core's expression, terms in the core's order,
// and every sum by the core's reduction (docs/design.md §3.9: BLOCK-element blocks, a halving tree
// inside each block, blocks added sequentially). No fused multiply-add is written anywhere.
//
// The declarations this file uses come first, from generated.wgsl (rendered from src/abi.rs):
// the record and status word offsets (PR_*, UR_*, LR_*, WR_*, MR_*, ST_*, SC_*, FS_*), the
// shared constants (NONE, GROUP, BLOCK, FILTER_HI), the bindings
//   tu  the plan's u32 tables and the descriptor records (src/upload.rs)
//   tf  the plan's f32 tables (interpolation weights, scales, prior, preconditioner, filters)
//   w   every vector of the step: state, scratch, inputs, PCG scalars
//   st  the step's status words (breakdown, bad command, iterations, residual norm)
// and the argument struct of each kernel with its uniform variable (`<struct>_args`, one
// 16-word slot per dispatch at a dynamic offset): each entry point reads only its own.

fn finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

fn stopped() -> bool {
    return atomicLoad(&st[ST_BROKEN]) != 0u || atomicLoad(&st[ST_CONVERGED]) != 0u;
}

// ---- propagation -------------------------------------------------------------------------

// x pass of P for the pairs listed at `list` (`count` of them; workgroup z = pair):
// t[r][j] = w0x[j] s[r][ix[j]] + w1x[j] s[r][ix[j] + 1] over the source rows in use.
@compute @workgroup_size(GROUP)
fn prop_x(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let pr = tu[records_args.list + wid.z];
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

// y pass of P into the units listed at `list` (workgroup z = unit), the unit's pairs in order:
// out = a t0 + b t1 for the first, out = out + (a t0 + b t1) for the next.
@compute @workgroup_size(GROUP)
fn prop_y(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let u = tu[records_args.list + wid.z];
    let nx = tu[u + UR_SIDE];
    if (gid.x >= nx * nx) { return; }
    let i = gid.x / nx;
    let j = gid.x % nx;
    var acc = 0.0;
    for (var q = 0u; q < tu[u + UR_COUNT]; q++) {
        let pr = tu[tu[u + UR_PAIRS] + q];
        let r = tu[tu[pr + PR_YI] + i];
        let tmp = tu[pr + PR_TMP];
        let v = tf[tu[pr + PR_YW0] + i] * w[tmp + r * nx + j] + tf[tu[pr + PR_YW1] + i] * w[tmp + (r + 1u) * nx + j];
        if (q == 0u) { acc = v; } else { acc = acc + v; }
    }
    w[tu[u + UR_OUT] + gid.x] = acc;
}

// Transposed y pass for the pairs at `list`: t[r][j] = sum over target rows i touching r,
// ascending, of w0y[i] y[i][j] (index r) or w1y[i] y[i][j] (index r - 1), from 0.
@compute @workgroup_size(GROUP)
fn prop_yt(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let pr = tu[records_args.list + wid.z];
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

// Transposed x pass, per layer (records at `list`, workgroup z = layer) into the accumulator at
// `out` + the layer's offset: the layer's pairs (sensors ascending), target columns ascending.
@compute @workgroup_size(GROUP)
fn prop_xt(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let lr = tu[prop_xt_args.list + wid.z];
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
    w[prop_xt_args.out + tu[lr + LR_OFF] + gid.x] = acc;
}

// ---- Shack-Hartmann and noise ------------------------------------------------------------

// Gamma for the WFS records at `list` (workgroup z = sensor), one subaperture per thread: each
// fine column's lit cells' slopes summed top to bottom from 0, the column sums left to right
// from 0, times the scale (0 if inactive); `add_measured` = 1 adds the measured slopes
// (pseudo-open-loop slopes).
@compute @workgroup_size(GROUP)
fn sh_forward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let g = tu[sh_forward_args.list + wid.z];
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
    for (var bj = 0u; bj < k; bj++) {
        let j = sj * k + bj;
        var column_x = 0.0;
        var column_y = 0.0;
        for (var bi = 0u; bi < k; bi++) {
            let i = si * k + bi;
            let w00 = w[wave + i * nn + j];
            let w01 = w[wave + i * nn + j + 1u];
            let w10 = w[wave + (i + 1u) * nn + j];
            let w11 = w[wave + (i + 1u) * nn + j + 1u];
            let cx = ((w01 - w00) + (w11 - w10)) * 0.5;
            let cy = ((w10 - w00) + (w11 - w01)) * 0.5;
            let lit = tu[illum + i * nf + j] != 0u;
            column_x = column_x + select(0.0, cx, lit);
            column_y = column_y + select(0.0, cy, lit);
        }
        sx = sx + column_x;
        sy = sy + column_y;
    }
    let scale = tf[tu[g + WR_SCALE] + gid.x];
    var x = select(scale * sx, 0.0, scale == 0.0);
    var y = select(scale * sy, 0.0, scale == 0.0);
    let out = tu[g + WR_SLOPES];
    if (sh_forward_args.add_measured == 1u) {
        let meas = tu[g + WR_MEASURED];
        x = x + w[meas + gid.x];
        y = y + w[meas + m + gid.x];
    }
    w[out + gid.x] = x;
    w[out + m + gid.x] = y;
}

// Open loop: the sensor's slopes are the measured ones.
@compute @workgroup_size(GROUP)
fn copy_measured(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let g = tu[records_args.list + wid.z];
    let ns = tu[g + WR_NS];
    if (gid.x >= 2u * ns * ns) { return; }
    w[tu[g + WR_SLOPES] + gid.x] = w[tu[g + WR_MEASURED] + gid.x];
}

var<workgroup> red_a: array<f32, BLOCK>;
var<workgroup> red_b: array<f32, BLOCK>;

// The halving tree of one BLOCK-element block in red_a and red_b (all BLOCK threads call it).
fn tree_pair(lid: u32) {
    workgroupBarrier();
    for (var s = BLOCK / 2u; s > 0u; s = s >> 1u) {
        if (lid < s) {
            red_a[lid] = red_a[lid] + red_a[lid + s];
            red_b[lid] = red_b[lid] + red_b[lid + s];
        }
        workgroupBarrier();
    }
}

// C^-1, part 1, workgroup (block, half, sensor): selects the active slopes (0 elsewhere) in
// place and writes the block's sum (for the tip-tilt means). `second` = 1 is the pass after an
// elongated sensor's blocks (the sums of u = B s), which leaves round-spot sensors alone.
@compute @workgroup_size(BLOCK)
fn noise_select(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let g = tu[noise_args.list + wid.z];
    let ns = tu[g + WR_NS];
    let m = ns * ns;
    let blocks = tu[g + WR_BLOCKS];
    let idx = wid.x * BLOCK + lid;
    let slot = tu[g + WR_SLOPES] + wid.y * m + idx;
    let skip = noise_args.second == 1u && tu[g + WR_NOISE_BLOCKS] == NONE;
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

// C^-1, part 2, one slope per thread. Round spots (first pass): a tip-tilt-blind sensor
// subtracts the mean of its half (blocks added in order, one division by the active count; 0 on
// inactive subapertures), then every slope is multiplied by sigma^-2. Elongated spots with the
// exact MAP weight (TT 1): nothing in the first pass (the blocks come next); in the second
// (`second` = 1) the tip-tilt term on u = B s: t = the sums of both halves, l = G^-1 t, and
// u - (a l_x + b l_y, b l_x + c l_y) on active subapertures, 0 elsewhere. Elongated spots
// weighted Pi B Pi (TT 2): the mean removed in both passes, around the blocks.
@compute @workgroup_size(GROUP)
fn noise_finish(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let g = tu[noise_args.list + wid.z];
    let ns = tu[g + WR_NS];
    let m = ns * ns;
    if (gid.x >= 2u * m) { return; }
    let nb = tu[g + WR_NOISE_BLOCKS];
    let round = nb == NONE;
    let second = noise_args.second == 1u;
    if (round && second) { return; }
    if (!round && !second && tu[g + WR_TT] != 2u) { return; }
    let half = gid.x / m;
    let i = gid.x % m;
    let slot = tu[g + WR_SLOPES] + gid.x;
    let lit = tu[tu[g + WR_ACTIVE] + i] != 0u;
    let count = tu[g + WR_COUNT];
    let tt = tu[g + WR_TT] != 0u;
    let blocks = tu[g + WR_BLOCKS];
    let partials = tu[g + WR_PARTIALS];
    if (tu[g + WR_TT] == 2u) {
        if (count != 0u) {
            let mean = combine(partials + half * blocks, blocks) / f32(count);
            w[slot] = select(0.0, w[slot] - mean, lit);
        }
        return;
    }
    if (round) {
        var s = w[slot];
        if (tt && count != 0u) {
            let mean = combine(partials + half * blocks, blocks) / f32(count);
            s = select(0.0, s - mean, lit);
        }
        w[slot] = s * bitcast<f32>(tu[g + WR_INV_VAR]);
        return;
    }
    if (!tt) { return; }
    let tx = combine(partials, blocks);
    let ty = combine(partials + blocks, blocks);
    let g00 = tf[nb + 3u * m];
    let g01 = tf[nb + 3u * m + 1u];
    let g11 = tf[nb + 3u * m + 2u];
    let lx = g00 * tx + g01 * ty;
    let ly = g01 * tx + g11 * ty;
    let a = tf[nb + 3u * i];
    let b = tf[nb + 3u * i + 1u];
    let c = tf[nb + 3u * i + 2u];
    var correction = b * lx + c * ly;
    if (half == 0u) {
        correction = a * lx + b * ly;
    }
    w[slot] = select(0.0, w[slot] - correction, lit);
}

// The elongated spot's blocks, one subaperture per thread: (x, y) = (a x + b y, b x + c y).
@compute @workgroup_size(GROUP)
fn noise_blocks(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let g = tu[records_args.list + wid.z];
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
@compute @workgroup_size(GROUP)
fn sh_adjoint(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let g = tu[records_args.list + wid.z];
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

// ---- wavelets (periodized Daubechies, docs/design.md §3.4) ----------------------------------------
// Layer records at `list` (workgroup z = layer), data at `data` + offset, scratch at `scratch` +
// offset, level `level`, filters at tf[filters] (lo) and tf[filters + FILTER_HI] (hi), `taps` taps.

fn wrap(x: i32, s: i32) -> i32 {
    return ((x % s) + s) % s;
}

// Level `level` of layer record z: grid side n, block side s, data and scratch offsets, h = taps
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
    let lr = tu[wavelet_args.list + z];
    let n = tu[lr + LR_N];
    let s = n >> wavelet_args.level;
    let off = tu[lr + LR_OFF];
    let present = wavelet_args.level < tu[lr + LR_LEVELS];
    return Level(present, n, s, s / 2u, wavelet_args.data + off, wavelet_args.scratch + off, i32(wavelet_args.taps / 2u));
}

// Forward column pass: scratch row o (low) and s/2 + o (high) from data rows (2o + h - k) mod s.
@compute @workgroup_size(GROUP)
fn dwt_columns(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let v = level_of(wid.z);
    if (!v.present || gid.x >= v.half * v.s) { return; }
    let o = gid.x / v.s;
    let c = gid.x % v.s;
    var a = 0.0;
    var d = 0.0;
    for (var k = 0u; k < wavelet_args.taps; k++) {
        let row = u32(wrap(2 * i32(o) + v.h - i32(k), i32(v.s)));
        let x = w[v.data + row * v.n + c];
        a = a + tf[wavelet_args.filters + k] * x;
        d = d + tf[wavelet_args.filters + FILTER_HI + k] * x;
    }
    w[v.tmp + o * v.s + c] = a;
    w[v.tmp + (v.half + o) * v.s + c] = d;
}

// Forward row pass: data[r][o] (low) and data[r][s/2 + o] (high) from scratch row r.
@compute @workgroup_size(GROUP)
fn dwt_rows(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let v = level_of(wid.z);
    if (!v.present || gid.x >= v.half * v.s) { return; }
    let r = gid.x / v.half;
    let o = gid.x % v.half;
    var a = 0.0;
    var d = 0.0;
    for (var k = 0u; k < wavelet_args.taps; k++) {
        let x = w[v.tmp + r * v.s + u32(wrap(2 * i32(o) + v.h - i32(k), i32(v.s)))];
        a = a + tf[wavelet_args.filters + k] * x;
        d = d + tf[wavelet_args.filters + FILTER_HI + k] * x;
    }
    w[v.data + r * v.n + o] = a;
    w[v.data + r * v.n + v.half + o] = d;
}

// Transposed row pass: scratch[r][t] gathers, k ascending where m = (t + k - h) mod s is even,
// lo[k] a[m/2] then hi[k] d[m/2] from data row r.
@compute @workgroup_size(GROUP)
fn idwt_rows(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let v = level_of(wid.z);
    if (!v.present || gid.x >= v.s * v.s) { return; }
    let r = gid.x / v.s;
    let t = gid.x % v.s;
    var acc = 0.0;
    for (var k = 0u; k < wavelet_args.taps; k++) {
        let m = u32(wrap(i32(t) + i32(k) - v.h, i32(v.s)));
        if (m % 2u == 0u) {
            let o = m / 2u;
            acc = acc + tf[wavelet_args.filters + k] * w[v.data + r * v.n + o];
            acc = acc + tf[wavelet_args.filters + FILTER_HI + k] * w[v.data + r * v.n + v.half + o];
        }
    }
    w[v.tmp + r * v.s + t] = acc;
}

// Transposed column pass: data[t][c] gathers scratch rows o = m / 2 (low) and s/2 + o (high).
@compute @workgroup_size(GROUP)
fn idwt_columns(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let v = level_of(wid.z);
    if (!v.present || gid.x >= v.s * v.s) { return; }
    let t = gid.x / v.s;
    let c = gid.x % v.s;
    var y = 0.0;
    for (var k = 0u; k < wavelet_args.taps; k++) {
        let m = u32(wrap(i32(t) + i32(k) - v.h, i32(v.s)));
        if (m % 2u == 0u) {
            let o = m / 2u;
            y = y + tf[wavelet_args.filters + k] * w[v.tmp + o * v.s + c];
            y = y + tf[wavelet_args.filters + FILTER_HI + k] * w[v.tmp + (v.half + o) * v.s + c];
        }
    }
    w[v.data + t * v.n + c] = y;
}

// ---- vectors (`n` = length) --------------------------------------------------------------

// dst[i] = src[i].
@compute @workgroup_size(GROUP)
fn copy(@builtin(global_invocation_id) gid: vec3<u32>) {
    if (gid.x >= copy_args.n) { return; }
    w[copy_args.dst + gid.x] = w[copy_args.src + gid.x];
}

// out = acc + D x (D at tf[prior]); out = acc when x = NONE.
@compute @workgroup_size(GROUP)
fn layer_out(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= layer_out_args.n) { return; }
    let a = w[layer_out_args.acc + i];
    if (layer_out_args.x == NONE) {
        w[layer_out_args.out + i] = a;
    } else {
        w[layer_out_args.out + i] = a + tf[layer_out_args.prior + i] * w[layer_out_args.x + i];
    }
}

// z = J^-1 r (J^-1 at tf[inverse]).
@compute @workgroup_size(GROUP)
fn precondition(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= precondition_args.n) { return; }
    w[precondition_args.z + i] = tf[precondition_args.inverse + i] * w[precondition_args.r + i];
}

// Warm restart: r = r + (b_new - b_old); b_old = b_new.
@compute @workgroup_size(GROUP)
fn restart(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= restart_args.n) { return; }
    let b = w[restart_args.b_new + i];
    w[restart_args.r + i] = w[restart_args.r + i] + (b - w[restart_args.b_old + i]);
    w[restart_args.b_old + i] = b;
}

// Block partials of (a, b) into partials_ab and of (c, d) into partials_cd.
@compute @workgroup_size(BLOCK)
fn dot_pair(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = wid.x * BLOCK + lid;
    var x = 0.0;
    var y = 0.0;
    if (i < dot_pair_args.n) {
        x = w[dot_pair_args.a + i] * w[dot_pair_args.b + i];
        y = w[dot_pair_args.c + i] * w[dot_pair_args.d + i];
    }
    red_a[lid] = x;
    red_b[lid] = y;
    tree_pair(lid);
    if (lid == 0u) {
        w[dot_pair_args.partials_ab + wid.x] = red_a[0];
        w[dot_pair_args.partials_cd + wid.x] = red_b[0];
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

// The PCG scalars of iteration `iteration` (one thread): `blocks` partials of rho at `rho` and
// of mu at `mu`, the scalar block (SC_*) at `scalars`.
@compute @workgroup_size(1)
fn pcg_scalars() {
    if (stopped()) { return; }
    let rho = combine(pcg_scalars_args.rho, pcg_scalars_args.blocks);
    let mu = combine(pcg_scalars_args.mu, pcg_scalars_args.blocks);
    let it = pcg_scalars_args.iteration;
    let sc = pcg_scalars_args.scalars;
    if (!finite(rho) || !finite(mu)) { breakdown(0u, it); return; }
    if (rho == 0.0) { atomicStore(&st[ST_CONVERGED], 1u); return; }
    if (rho < 0.0) { breakdown(1u, it); return; }
    var beta = 0.0;
    var denominator = mu;
    if (it != 0u) {
        beta = rho / w[sc + SC_RHO_OLD];
        denominator = mu - rho * beta / w[sc + SC_ALPHA_OLD];
    }
    if (!finite(denominator) || !finite(beta)) { breakdown(0u, it); return; }
    if (denominator <= 0.0) { breakdown(1u, it); return; }
    let alpha = rho / denominator;
    if (!finite(alpha)) { breakdown(0u, it); return; }
    w[sc + SC_ALPHA] = alpha;
    w[sc + SC_BETA] = beta;
    w[sc + SC_RHO_OLD] = rho;
    w[sc + SC_ALPHA_OLD] = alpha;
    atomicStore(&st[ST_ITERATIONS], it + 1u);
}

// p = z + beta p, q = Mz + beta q (p = z, q = Mz on the first), c += alpha p, r -= alpha q.
@compute @workgroup_size(GROUP)
fn pcg_update(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= pcg_update_args.n || stopped()) { return; }
    let alpha = w[pcg_update_args.scalars + SC_ALPHA];
    let beta = w[pcg_update_args.scalars + SC_BETA];
    var p = w[pcg_update_args.z + i];
    var q = w[pcg_update_args.mz + i];
    if (pcg_update_args.first == 0u) {
        p = p + beta * w[pcg_update_args.p + i];
        q = q + beta * w[pcg_update_args.q + i];
    }
    w[pcg_update_args.p + i] = p;
    w[pcg_update_args.q + i] = q;
    w[pcg_update_args.c + i] = w[pcg_update_args.c + i] + alpha * p;
    w[pcg_update_args.r + i] = w[pcg_update_args.r + i] - alpha * q;
}

// ---- control (`n` = command count) -------------------------------------------------------

// a~ -> a^(1) in place (fit a~, a0 a^(0), a1 a^(-1), bits of gain and of retain, the factor on
// a^(0), closed 1 in closed loop / 0 open loop); the first non-finite command index goes to the
// status.
@compute @workgroup_size(GROUP)
fn control(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= control_args.n || atomicLoad(&st[ST_BROKEN]) != 0u) { return; }
    let gain = bitcast<f32>(control_args.gain);
    let fit = w[control_args.fit + i];
    let a0 = w[control_args.a0 + i];
    let retain = bitcast<f32>(control_args.retain);
    var v = 0.0;
    if (control_args.closed == 1u) {
        v = retain * a0 + gain * (fit - w[control_args.a1 + i]);
    } else {
        v = retain * a0 + gain * fit;
    }
    w[control_args.fit + i] = v;
    if (!finite(v)) { atomicMin(&st[ST_BAD_COMMAND], i); }
}

fn frame_bad() -> bool {
    return atomicLoad(&st[ST_BROKEN]) != 0u || atomicLoad(&st[ST_BAD_COMMAND]) != NONE;
}

// ---- the pistons no sensor sees (fewha_core::internals::piston) ---------------------------

// Offset of the k-th element (row-major) of a side x side region with row stride `stride`.
fn region_at(k: u32, side: u32, stride: u32) -> u32 {
    return (k / side) * stride + k % side;
}

// Block partials of a region (workgroup x = block); nothing is written on a bad frame.
@compute @workgroup_size(BLOCK)
fn piston_sum(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let side = piston_sum_args.side;
    let k = wid.x * BLOCK + lid;
    var v = 0.0;
    if (k < side * side) {
        v = w[piston_sum_args.x + region_at(k, side, piston_sum_args.stride)];
    }
    red_a[lid] = v;
    red_b[lid] = 0.0;
    tree_pair(lid);
    if (lid == 0u && !frame_bad()) {
        w[piston_sum_args.partials + wid.x] = red_a[0];
    }
}

// One element of the region per thread: x -= mean.
@compute @workgroup_size(GROUP)
fn piston_remove(@builtin(global_invocation_id) gid: vec3<u32>) {
    let side = piston_remove_args.side;
    let k = gid.x;
    if (k >= side * side || frame_bad()) { return; }
    let total = combine(piston_remove_args.partials, piston_remove_args.blocks);
    let mean = total * bitcast<f32>(piston_remove_args.inverse_count);
    let at = region_at(k, side, piston_remove_args.stride);
    w[piston_remove_args.x + at] = w[piston_remove_args.x + at] - mean;
}

// Commit a good frame: a^(-1) = a^(0), a^(0) = a^(1) (a1, a0, fit).
@compute @workgroup_size(GROUP)
fn commit(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= commit_args.n || frame_bad()) { return; }
    w[commit_args.a1 + i] = w[commit_args.a0 + i];
    w[commit_args.a0 + i] = w[commit_args.fit + i];
}

// A bad frame resets the warm start: c = r = b_old = 0.
@compute @workgroup_size(GROUP)
fn reset_warm_start(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= reset_args.n || !frame_bad()) { return; }
    w[reset_args.c + i] = 0.0;
    w[reset_args.r + i] = 0.0;
    w[reset_args.b + i] = 0.0;
}

// ||r|| of a good frame from the `blocks` partials at `partials`.
@compute @workgroup_size(1)
fn residual_norm() {
    if (frame_bad()) { return; }
    let rr = combine(residual_norm_args.partials, residual_norm_args.blocks);
    atomicStore(&st[ST_RESIDUAL], bitcast<u32>(sqrt(rr)));
}

// ---- the least-squares fit of MCAO with L > M (fewha_core::internals::solver::least_squares) ---------

// v = w_t v inside the pupil mask, 0 outside; mask-and-weight records (MR_*) at `list`
// (workgroup z = direction).
@compute @workgroup_size(GROUP)
fn mask_weight(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let rec = tu[records_args.list + wid.z];
    if (gid.x >= tu[rec + MR_POINTS]) { return; }
    let slot = tu[rec + MR_BUFFER] + gid.x;
    let inside = tu[tu[rec + MR_MASK] + gid.x] != 0u;
    w[slot] = select(0.0, bitcast<f32>(tu[rec + MR_WEIGHT]) * w[slot], inside);
}

// r = y - q; p = r (`n` commands).
@compute @workgroup_size(GROUP)
fn fit_init(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= fit_init_args.n) { return; }
    let r = w[fit_init_args.y + i] - w[fit_init_args.q + i];
    w[fit_init_args.r + i] = r;
    w[fit_init_args.p + i] = r;
}

// The fit's scalar block (FS_*) at `scalars`: rr from the `blocks` partials at `partials`, and
// the convergence threshold rr * CONVERGED (`converged` the bits of CONVERGED).
@compute @workgroup_size(1)
fn fit_start() {
    let rr = combine(fit_start_args.partials, fit_start_args.blocks);
    let sc = fit_start_args.scalars;
    w[sc + FS_RR] = rr;
    w[sc + FS_THRESHOLD] = rr * bitcast<f32>(fit_start_args.converged);
}

// Start of an iteration: stop if rr <= threshold or rr is not finite.
@compute @workgroup_size(1)
fn fit_check() {
    let sc = fit_scalars_args.scalars;
    let rr = w[sc + FS_RR];
    if (rr <= w[sc + FS_THRESHOLD] || !finite(rr)) { atomicStore(&st[ST_FIT_STOP], 1u); }
}

fn fit_stopped() -> bool {
    return atomicLoad(&st[ST_FIT_STOP]) != 0u;
}

// alpha = rr / (p, q), or stop unless 0 < (p, q) < inf.
@compute @workgroup_size(1)
fn fit_alpha() {
    if (fit_stopped()) { return; }
    let pq = combine(fit_scalars_args.partials, fit_scalars_args.blocks);
    if (!(pq > 0.0 && finite(pq))) { atomicStore(&st[ST_FIT_STOP], 1u); return; }
    let sc = fit_scalars_args.scalars;
    w[sc + FS_ALPHA] = w[sc + FS_RR] / pq;
}

// x = x + alpha p; r = r - alpha q (`n` commands).
@compute @workgroup_size(GROUP)
fn fit_update(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= fit_update_args.n || fit_stopped()) { return; }
    let alpha = w[fit_update_args.scalars + FS_ALPHA];
    w[fit_update_args.x + i] = w[fit_update_args.x + i] + alpha * w[fit_update_args.p + i];
    w[fit_update_args.r + i] = w[fit_update_args.r + i] - alpha * w[fit_update_args.q + i];
}

// beta = (r, r) / rr; rr = (r, r).
@compute @workgroup_size(1)
fn fit_beta() {
    if (fit_stopped()) { return; }
    let next = combine(fit_scalars_args.partials, fit_scalars_args.blocks);
    let sc = fit_scalars_args.scalars;
    w[sc + FS_BETA] = next / w[sc + FS_RR];
    w[sc + FS_RR] = next;
}

// p = r + beta p (`n` commands).
@compute @workgroup_size(GROUP)
fn fit_direction(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= fit_direction_args.n || fit_stopped()) { return; }
    let beta = w[fit_direction_args.scalars + FS_BETA];
    w[fit_direction_args.p + i] = w[fit_direction_args.r + i] + beta * w[fit_direction_args.p + i];
}
