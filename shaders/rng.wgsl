// Counter-based random numbers: the twin of src/rng.rs (Threefry-2x32-20 of Salmon et al.,
// SC 2011), with u32 additions, rotations and xors only, so that every word equals the CPU's.
// The conversions `unit_open` and `normal` are those of src/rng.rs, operation for operation.

// Rotation constants of Threefry-2x32 (Random123), rounds 0..3 and 4..7 of each group of eight.
const THREEFRY_ROT_A: vec4<u32> = vec4<u32>(13u, 15u, 26u, 6u);
const THREEFRY_ROT_B: vec4<u32> = vec4<u32>(17u, 29u, 16u, 24u);
// Key-schedule parity constant of Threefish.
const THREEFRY_PARITY: u32 = 0x1BD11BDAu;

fn rotl32(x: u32, r: u32) -> u32 {
    return (x << r) | (x >> (32u - r));
}

// Threefry-2x32-20 of `counter` under `key`.
fn threefry2x32(key: vec2<u32>, counter: vec2<u32>) -> vec2<u32> {
    var ks = array<u32, 3>(key.x, key.y, THREEFRY_PARITY ^ key.x ^ key.y);
    var x0 = counter.x + ks[0];
    var x1 = counter.y + ks[1];
    // 20 rounds = 5 groups of 4; group s (1-based) uses ROT[0..4] when odd, ROT[4..8] when even,
    // and ends with the key injection of round 4 s - 1.
    for (var s = 1u; s <= 5u; s = s + 1u) {
        var rot = THREEFRY_ROT_A;
        if (s % 2u == 0u) {
            rot = THREEFRY_ROT_B;
        }
        for (var i = 0u; i < 4u; i = i + 1u) {
            x0 = x0 + x1;
            x1 = rotl32(x1, rot[i]);
            x1 = x1 ^ x0;
        }
        x0 = x0 + ks[s % 3u];
        x1 = x1 + ks[(s + 1u) % 3u] + s;
    }
    return vec2<u32>(x0, x1);
}

// The key of a stream for a study seed `(lo, hi)` = `(seed as u32, (seed >> 32) as u32)`.
fn rng_key(seed_lo: u32, seed_hi: u32, stream: u32) -> vec2<u32> {
    return vec2<u32>(seed_lo, seed_hi ^ stream);
}

// The two words for counter `(a, b)` of `stream` under the seed.
fn rng_words(seed_lo: u32, seed_hi: u32, stream: u32, a: u32, b: u32) -> vec2<u32> {
    return threefry2x32(rng_key(seed_lo, seed_hi, stream), vec2<u32>(a, b));
}

// A uniform number in (0, 1) from the top 23 bits of a word: (2m + 1) / 2^24, exact in f32.
fn unit_open(w: u32) -> f32 {
    return f32(w >> 9u) * (1.0 / 8388608.0) + (1.0 / 16777216.0);
}

// A standard normal from two words by the Box-Muller transform (cosine branch).
fn rng_normal(w: vec2<u32>) -> f32 {
    let u1 = unit_open(w.x);
    let u2 = unit_open(w.y);
    return sqrt(-2.0 * ln_(u1)) * cos_(TWO_PI * u2);
}
