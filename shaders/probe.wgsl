// Self-test kernels (appended to the simulator source in a separate module, bindings 6 and 7): the RNG words and conversions,
// and the scalar functions, evaluated on the device for comparison with src/rng.rs and Rust's f32.

@group(0) @binding(6) var<storage, read> probe_in: array<vec4<u32>>;
@group(0) @binding(7) var<storage, read_write> probe_out: array<vec4<u32>>;

// In: (key0, key1, counter0, counter1). Out: (word0, word1, bits of unit_open(word0), bits of
// normal(words)).
@compute @workgroup_size(WORKGROUP_SIZE)
fn probe_rng(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= arrayLength(&probe_in)) {
        return;
    }
    let p = probe_in[i];
    let w = threefry2x32(p.xy, p.zw);
    probe_out[i] = vec4<u32>(w.x, w.y, bitcast<u32>(unit_open(w.x)), bitcast<u32>(rng_normal(w)));
}

// In: (function id, bits of x, bits of y, 0). Out: (bits of f(x, y), 0, 0, 0).
@compute @workgroup_size(WORKGROUP_SIZE)
fn probe_math(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= arrayLength(&probe_in)) {
        return;
    }
    let p = probe_in[i];
    let x = bitcast<f32>(p.y);
    let y = bitcast<f32>(p.z);
    var r = 0.0;
    switch (p.x) {
        case 0u: { r = sin_(x); }
        case 1u: { r = cos_(x); }
        case 2u: { r = tan_(x); }
        case 3u: { r = exp_(x); }
        case 4u: { r = ln_(x); }
        case 5u: { r = ln_1p(x); }
        case 6u: { r = atan2_(x, y); }
        case 7u: { r = tanh_(x); }
        case 8u: { r = powf_(x, y); }
        case 9u: { r = sqrt(x); }
        case 10u: { r = tanh(x); }
        case 11u: { r = pow(x, y); }
        case 12u: { let h = 0.5 * x; r = sinc2_tanc(h, sin_(h), cos_(h)).x; }
        case 13u: { r = sinc2_tanc(x, sin_(x), cos_(x)).y; }
        case 14u: { r = neg_log1m_over(x); }
        case 15u: { r = exp(x); }
        case 16u: { r = log(x); }
        case 17u: { r = atan2(x, y); }
        case 18u: { r = sin(x); }
        case 19u: { r = cos(x); }
        default: { r = f32_nan(); }
    }
    probe_out[i] = vec4<u32>(bitcast<u32>(r), 0u, 0u, 0u);
}
