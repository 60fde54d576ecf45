//! Counter-based random numbers: Threefry-2x32 with 20 rounds (Salmon et al., "Parallel random
//! numbers: as easy as 1, 2, 3", SC 2011).
//!
//! Every random number of a study is a pure function of `(seed, stream, a, b)`: there is no
//! generator state to carry, so any sample can be reproduced alone, in any order, on any thread,
//! and `shaders/rng.wgsl` computes the very same 32-bit words with only `u32` additions, rotations
//! and xors. The conversion to floats is specified here and mirrored there.

/// Which use a random word serves; it is mixed into the key so that streams never overlap.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Stream {
    /// Draws of uncertain study quantities: counter `(sample, quantity index)`.
    Sampler = 0x5a4d_0001,
    /// Latin-hypercube permutations: counter `(quantity index, position)`.
    Lhs = 0x5a4d_0002,
    /// Gauss-Markov current noise: counter `(sample, step * DISTURBANCE_CHANNELS + channel)`.
    Current = 0x5a4d_0003,
    /// Rare-failure searches (`crate::rare`): counter `(purpose << 28 | level or generation,
    /// index within it)`; see `rare::draws`.
    Rare = 0x5a4d_0004,
    /// Sensor noise and biases of the loop at sea: counter `(sample, sea::sensor::sensor_counter)`.
    Sensor = 0x5a4d_0010,
    /// Variations of the water current: counter `(sample, step * 2 + (0 speed | 1 direction))`.
    Water = 0x5a4d_0011,
}

/// Rotation constants of Threefry-2x32 (Random123).
const ROT: [u32; 8] = [13, 15, 26, 6, 17, 29, 16, 24];
/// Key-schedule parity constant of Threefish.
const PARITY: u32 = 0x1BD1_1BDA;

/// Threefry-2x32-20 of `counter` under `key`.
pub fn threefry2x32(key: [u32; 2], counter: [u32; 2]) -> [u32; 2] {
    let ks = [key[0], key[1], PARITY ^ key[0] ^ key[1]];
    let mut x0 = counter[0].wrapping_add(ks[0]);
    let mut x1 = counter[1].wrapping_add(ks[1]);
    for round in 0..20usize {
        x0 = x0.wrapping_add(x1);
        x1 = x1.rotate_left(ROT[round % 8]);
        x1 ^= x0;
        if round % 4 == 3 {
            let s = round / 4 + 1;
            x0 = x0.wrapping_add(ks[s % 3]);
            x1 = x1.wrapping_add(ks[(s + 1) % 3]).wrapping_add(s as u32);
        }
    }
    [x0, x1]
}

/// The key of a stream for a study seed.
pub fn key(seed: u64, stream: Stream) -> [u32; 2] {
    [seed as u32, ((seed >> 32) as u32) ^ stream as u32]
}

/// The two words for counter `(a, b)` of `stream` under `seed`.
pub fn words(seed: u64, stream: Stream, a: u32, b: u32) -> [u32; 2] {
    threefry2x32(key(seed, stream), [a, b])
}

/// A uniform number in the open interval (0, 1) from the top 23 bits of a word:
/// `(w >> 9) * 2^-23 + 2^-24 = (2m + 1) / 2^24`. Exact in `f32` (24-bit significand), so CPU `f32`,
/// CPU `f64` and the GPU agree bit for bit.
pub fn unit_open<T: crate::Real>(w: u32) -> T {
    T::of_u32(w >> 9) * T::c(1.0 / 8_388_608.0) + T::c(1.0 / 16_777_216.0)
}

/// A standard normal from two words by the Box-Muller transform (cosine branch).
pub fn normal<T: crate::Real>(w: [u32; 2]) -> T {
    let u1: T = unit_open(w[0]);
    let u2: T = unit_open(w[1]);
    (T::c(-2.0) * u1.ln()).sqrt() * (T::two_pi() * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Known-answer vectors of Threefry-2x32-20 from Random123's kat_vectors.
    #[test]
    fn threefry_known_answers() {
        assert_eq!(threefry2x32([0, 0], [0, 0]), [0x6b20_0159, 0x99ba_4efe]);
        assert_eq!(
            threefry2x32([0xffff_ffff, 0xffff_ffff], [0xffff_ffff, 0xffff_ffff]),
            [0x1cb9_96fc, 0xbb00_2be7]
        );
        assert_eq!(
            threefry2x32([0x1319_8a2e, 0x0370_7344], [0x243f_6a88, 0x85a3_08d3]),
            [0xc492_3a9c, 0x483d_f7a0]
        );
    }

    #[test]
    fn uniform_is_open_and_moments_match() {
        assert!(unit_open::<f64>(0) > 0.0 && unit_open::<f64>(u32::MAX) < 1.0);
        let n = 200_000u32;
        let (mut s1, mut s2) = (0.0f64, 0.0f64);
        for i in 0..n {
            let z: f64 = normal(words(7, Stream::Current, i, 3));
            s1 += z;
            s2 += z * z;
        }
        let mean = s1 / n as f64;
        let var = s2 / n as f64 - mean * mean;
        // 5-sigma bounds of the sample mean and variance of N(0,1).
        assert!(mean.abs() < 5.0 / (n as f64).sqrt(), "mean {mean}");
        assert!(
            (var - 1.0).abs() < 5.0 * (2.0 / n as f64).sqrt(),
            "var {var}"
        );
    }

    #[test]
    fn f32_and_f64_uniforms_agree_exactly() {
        for i in 0..1000 {
            let w = words(42, Stream::Sampler, i, 0)[0];
            assert_eq!(unit_open::<f32>(w) as f64, unit_open::<f64>(w));
        }
    }
}
