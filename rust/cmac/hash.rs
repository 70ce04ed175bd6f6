//! Deterministic, seedable hashing of a layer's cell into physical memory (section 4.4).
//!
//! The paper stores `m q^n` virtual hypercubes in `M` physical cells by hash coding. This module
//! fixes one hash, the same on every platform (wrapping integer arithmetic only):
//!
//! ```text
//! mix64(z)  = splitmix64 finaliser:  z ^= z >> 30; z *= 0xBF58476D1CE4E5B9;
//!                                     z ^= z >> 27; z *= 0x94D049BB133111EB; z ^= z >> 31
//! fmix32(h) = murmur3 finaliser:     h ^= h >> 16; h *= 0x85EBCA6B;
//!                                     h ^= h >> 13; h *= 0xC2B2AE35; h ^= h >> 16   (mod 2^32)
//! S_l       = low 32 bits of mix64(seed + (l + 1) G)                 layer salt
//! R_i       = low 32 bits of mix64(mix64(seed ^ P) + (i + 1) G), | 1 odd input multiplier
//! key_l     = sum_i a_{l,i} R_i  (mod 2^32)      a_{l,i} = cell coordinate of layer l, input i
//! cell_l    = floor(M fmix32(key_l ^ S_l) / 2^32)                     physical cell in 0..M
//! ```
//!
//! with `G = 0x9E3779B97F4A7C15` and `P = 0x243F6A8885A308D3`. The key is linear in the
//! coordinates, so the indexing loop adds each input's contribution to all layers at once, in
//! 32-bit lanes that vectorise; `fmix32` is a bijection, so two cells of one layer share a
//! physical cell only through the final range reduction (probability `1/M`) or a key
//! collision (`2^-32`). The salt separates the layers.

/// The golden-ratio increment of splitmix64.
pub const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;
/// The constant (digits of pi) that separates the input multipliers' stream from the salts'.
pub const MULTIPLIER_STREAM: u64 = 0x243F_6A88_85A3_08D3;

/// The splitmix64 finaliser: a bijection on `u64` with full avalanche.
#[inline(always)]
pub const fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The first multiplier of [`fmix32`].
pub const FMIX_1: u32 = 0x85EB_CA6B;
/// The second multiplier of [`fmix32`].
pub const FMIX_2: u32 = 0xC2B2_AE35;

/// The murmur3 32-bit finaliser: a bijection on `u32` with full avalanche.
#[inline(always)]
pub const fn fmix32(mut h: u32) -> u32 {
    h ^= h >> 16;
    h = h.wrapping_mul(FMIX_1);
    h ^= h >> 13;
    h = h.wrapping_mul(FMIX_2);
    h ^ (h >> 16)
}

/// The salt `S_l` (low 32 bits of `mix64(seed + (l + 1) G)`) of layer `l`.
pub fn layer_salt(seed: u64, layer: usize) -> u32 {
    mix64(seed.wrapping_add((layer as u64).wrapping_add(1).wrapping_mul(GOLDEN))) as u32
}

/// The odd multiplier `R_i` (low 32 bits of `mix64(mix64(seed ^ P) + (i + 1) G)`, `| 1`).
pub fn input_multiplier(seed: u64, input: usize) -> u32 {
    let base = mix64(seed ^ MULTIPLIER_STREAM);
    mix64(base.wrapping_add((input as u64).wrapping_add(1).wrapping_mul(GOLDEN))) as u32 | 1
}

/// The physical cell `floor(M fmix32(key ^ salt) / 2^32)` in `0..memory` (a 32 x 32-bit
/// product, which vectorises).
#[inline(always)]
pub fn physical_cell(key: u32, salt: u32, memory: u32) -> u32 {
    ((u64::from(fmix32(key ^ salt)) * u64::from(memory)) >> 32) as u32
}

/// The key `sum_i a_i R_i (mod 2^32)` of the cell coordinates `a` under multipliers `r`.
pub fn coordinate_key(multipliers: &[u32], coordinates: &[u64]) -> u32 {
    multipliers
        .iter()
        .zip(coordinates)
        .fold(0u32, |k, (&r, &a)| {
            k.wrapping_add((a as u32).wrapping_mul(r))
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_reference_values() {
        // splitmix64 seeded with 0 yields mix64(G), mix64(2G), ...; the first output of the
        // reference generator (Vigna) is 0xE220A8397B1DCDAF.
        assert_eq!(mix64(GOLDEN), 0xE220_A839_7B1D_CDAF);
        assert_eq!(layer_salt(0, 0), 0x7B1D_CDAF);
        assert_eq!(mix64(0), 0);
        // murmur3's fmix32 of 1 (smhasher's reference implementation).
        assert_eq!(fmix32(1), 0x514E_28B7);
        assert_eq!(fmix32(0), 0);
    }

    #[test]
    fn cells_stay_in_memory_and_spread() {
        let memory = 1000u32;
        let mut hits = vec![0u32; memory as usize];
        for key in 0..100_000u32 {
            let c = physical_cell(key, layer_salt(7, 3), memory);
            assert!(c < memory);
            hits[c as usize] += 1;
        }
        // 100 per cell on average; a uniform hash keeps every cell within +-50 % of it.
        assert!(
            hits.iter().all(|&h| (50..=150).contains(&h)),
            "{:?}",
            hits.iter().max()
        );
    }

    #[test]
    fn multipliers_are_odd_and_seeded() {
        assert!((0..32).all(|i| input_multiplier(5, i) % 2 == 1));
        assert_ne!(input_multiplier(0, 0), input_multiplier(1, 0));
        assert_eq!(coordinate_key(&[3, 5], &[2, 1]), 11);
    }
}
