//! Counter-based random numbers: Philox4x32-10 (Salmon et al. 2011, "Parallel random
//! numbers: as easy as 1, 2, 3"), keyed by the run's seed.
//!
//! A draw is a pure function of (seed, stream, vehicle, step): no generator state is
//! carried from step to step, so every vehicle's noise is the same however the
//! vehicles are split over loops or threads, and a loop over vehicles vectorises
//! (the rounds are 32-bit multiplies and xors). The driver noise of the engine uses
//! [`normal`] with the vehicle's index in driving order and the step number: one
//! Philox block gives the two Box-Muller normals of a pair of neighbours.

/// Philox4x32 multipliers and Weyl constants (Random123).
const M0: u32 = 0xD251_1F53;
const M1: u32 = 0xCD9E_8D57;
const W0: u32 = 0x9E37_79B9;
const W1: u32 = 0xBB67_AE85;

/// The random stream of the driver noise (acceleration noise or velocity kicks).
pub const STREAM_DRIVER_NOISE: u32 = 0;

/// Philox4x32 with 10 rounds of counter `ctr` under key `key` (Random123's
/// `philox4x32_R(10, ctr, key)`; checked against its known-answer vectors).
#[inline(always)]
pub fn philox4x32_10(ctr: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let [mut c0, mut c1, mut c2, mut c3] = ctr;
    let [mut k0, mut k1] = key;
    for round in 0..10 {
        if round > 0 {
            k0 = k0.wrapping_add(W0);
            k1 = k1.wrapping_add(W1);
        }
        let p0 = u64::from(M0) * u64::from(c0);
        let p1 = u64::from(M1) * u64::from(c2);
        let (hi0, lo0) = ((p0 >> 32) as u32, p0 as u32);
        let (hi1, lo1) = ((p1 >> 32) as u32, p1 as u32);
        (c0, c1, c2, c3) = (hi1 ^ c1 ^ k0, lo1, hi0 ^ c3 ^ k1, lo0);
    }
    [c0, c1, c2, c3]
}

/// A uniform number in (0, 1) from the high 52 bits of `bits`: `(m + 1/2) 2^-52`.
#[inline(always)]
pub fn open_unit(bits: u64) -> f64 {
    f64::from_bits((bits >> 12) | 0x3ff0_0000_0000_0000) - (1.0 - f64::EPSILON / 2.0)
}

/// Two independent standard normal numbers from 128 random bits (Box-Muller, both
/// branches, with [`crate::fastmath`]'s `ln` and `sincos_2pi`): tails reach 8.5
/// standard deviations.
#[inline(always)]
pub fn normal_pair_from_bits(b: [u32; 4]) -> (f64, f64) {
    let u1 = open_unit((u64::from(b[0]) << 32) | u64::from(b[1]));
    let u2 = open_unit((u64::from(b[2]) << 32) | u64::from(b[3])) - f64::EPSILON / 2.0;
    let r = (-2.0 * crate::fastmath::ln(u1)).sqrt();
    let (c, s) = crate::fastmath::sincos_2pi(u2);
    (r * c, r * s)
}

/// The key of a run's seed.
#[inline(always)]
pub fn key_of(seed: u64) -> [u32; 2] {
    [seed as u32, (seed >> 32) as u32]
}

/// The standard normal draws of vehicles `2 pair` and `2 pair + 1` at `step` in
/// `stream` of the run keyed `key` (one Philox block for both).
#[inline(always)]
pub fn normal_pair(key: [u32; 2], stream: u32, pair: u32, step: u64) -> (f64, f64) {
    normal_pair_from_bits(philox4x32_10(
        [step as u32, (step >> 32) as u32, pair, stream],
        key,
    ))
}

/// The standard normal draw of `vehicle` at `step` in `stream` of the run keyed `key`:
/// the first of [`normal_pair`] `vehicle / 2` for an even vehicle, the second for an odd.
#[inline(always)]
pub fn normal(key: [u32; 2], stream: u32, vehicle: u32, step: u64) -> f64 {
    let (c, s) = normal_pair(key, stream, vehicle >> 1, step);
    if vehicle & 1 == 0 {
        c
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn philox_matches_random123_known_answers() {
        assert_eq!(
            philox4x32_10([0; 4], [0; 2]),
            [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8]
        );
        assert_eq!(
            philox4x32_10([u32::MAX; 4], [u32::MAX; 2]),
            [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd]
        );
        assert_eq!(
            philox4x32_10(
                [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
                [0xa4093822, 0x299f31d0]
            ),
            [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1]
        );
    }

    #[test]
    fn uniforms_stay_inside_the_open_interval() {
        for b in [0, 1, u64::MAX, u64::MAX - 4095, 1 << 63] {
            let u = open_unit(b);
            assert!(u > 0.0 && u < 1.0, "{b:x}: {u}");
        }
        let (z, s) = normal_pair_from_bits([0, 0, 0, 0]);
        assert!(z.is_finite() && z > 8.0 && s == 0.0, "{z} {s}");
        let (z, s) = normal_pair_from_bits([u32::MAX; 4]);
        assert!(z.is_finite() && z.abs() < 1e-6 && s.abs() < 1e-6, "{z} {s}");
    }

    /// Moments, tail masses and correlations across vehicles and steps of 2 million draws.
    #[test]
    fn draws_are_standard_normal_and_uncorrelated() {
        let key = key_of(42);
        let (nv, ns) = (2_000u32, 1_000u64);
        let (mut s1, mut s2, mut s3, mut s4) = (0.0, 0.0, 0.0, 0.0);
        let (mut tail2, mut tail3) = (0usize, 0usize);
        let (mut c_step, mut c_veh) = (0.0, 0.0);
        let mut prev_row = vec![0.0; nv as usize];
        for k in 0..ns {
            let mut prev = 0.0;
            for v in 0..nv {
                let z = normal(key, STREAM_DRIVER_NOISE, v, k);
                s1 += z;
                s2 += z * z;
                s3 += z * z * z;
                s4 += z * z * z * z;
                tail2 += (z.abs() > 2.0) as usize;
                tail3 += (z.abs() > 3.0) as usize;
                if v > 0 {
                    c_veh += z * prev;
                }
                if k > 0 {
                    c_step += z * prev_row[v as usize];
                }
                prev = z;
                prev_row[v as usize] = z;
            }
        }
        let n = (nv as u64 * ns) as f64;
        let se = 1.0 / n.sqrt();
        assert!((s1 / n).abs() < 5.0 * se, "mean {}", s1 / n);
        assert!(
            (s2 / n - 1.0).abs() < 5.0 * 2f64.sqrt() * se,
            "var {}",
            s2 / n
        );
        assert!((s3 / n).abs() < 5.0 * 15f64.sqrt() * se, "skew {}", s3 / n);
        assert!(
            (s4 / n - 3.0).abs() < 5.0 * 96f64.sqrt() * se,
            "kurt {}",
            s4 / n
        );
        // P(|z| > 2) = 0.04550, P(|z| > 3) = 0.00270.
        let p2 = tail2 as f64 / n;
        let p3 = tail3 as f64 / n;
        assert!(
            (p2 - 0.04550).abs() < 5.0 * (0.0455f64 * 0.9545 / n).sqrt(),
            "{p2}"
        );
        assert!(
            (p3 - 0.00270).abs() < 5.0 * (0.0027f64 * 0.9973 / n).sqrt(),
            "{p3}"
        );
        assert!(
            (c_veh / n).abs() < 5.0 * se,
            "neighbour correlation {}",
            c_veh / n
        );
        assert!(
            (c_step / n).abs() < 5.0 * se,
            "step correlation {}",
            c_step / n
        );
        // Streams and seeds differ.
        assert_ne!(normal(key, 0, 3, 9), normal(key, 1, 3, 9));
        assert_ne!(normal(key, 0, 3, 9), normal(key_of(43), 0, 3, 9));
        assert_eq!(normal(key, 0, 3, 9), normal(key_of(42), 0, 3, 9));
    }
}
