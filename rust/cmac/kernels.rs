//! The indexing hot loops, written once and compiled twice: portable, and with AVX2 where the
//! processor has it (chosen at run time). Integer arithmetic only, so both give the same bits.

use super::hash;

#[inline(always)]
fn add_carries_body(keys: &mut [u32], residues: &[u32], threshold: u32, r: u32) {
    for (k, &res) in keys.iter_mut().zip(residues) {
        *k = k.wrapping_add(r & u32::from(res >= threshold).wrapping_neg());
    }
}

#[inline(always)]
fn hash_cells_body(cells: &mut [u32], keys: &[u32], salts: &[u32], base: u32, memory: u64) {
    for ((cell, &key), &salt) in cells.iter_mut().zip(keys).zip(salts) {
        *cell = hash::physical_cell(key.wrapping_add(base), salt, memory);
    }
}

/// [`add_carries_body`] compiled for AVX2.
///
/// # Safety
/// The processor must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn add_carries_avx2(keys: &mut [u32], residues: &[u32], threshold: u32, r: u32) {
    add_carries_body(keys, residues, threshold, r)
}

/// [`hash_cells_body`] compiled for AVX2.
///
/// # Safety
/// The processor must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn hash_cells_avx2(cells: &mut [u32], keys: &[u32], salts: &[u32], base: u32, memory: u64) {
    hash_cells_body(cells, keys, salts, base, memory)
}

/// `keys[l] += R` (mod 2^32) for every layer `l` whose offset residue reaches `threshold`:
/// the layers that move to the next cell along this input.
#[inline]
pub(super) fn add_carries(keys: &mut [u32], residues: &[u32], threshold: u32, r: u32) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor supports AVX2 (checked on the line above).
        return unsafe { add_carries_avx2(keys, residues, threshold, r) };
    }
    add_carries_body(keys, residues, threshold, r)
}

/// `cells[l] = physical_cell(keys[l] + base, salts[l], memory)` for every layer.
#[inline]
pub(super) fn hash_cells(cells: &mut [u32], keys: &[u32], salts: &[u32], base: u32, memory: u64) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor supports AVX2 (checked on the line above).
        return unsafe { hash_cells_avx2(cells, keys, salts, base, memory) };
    }
    hash_cells_body(cells, keys, salts, base, memory)
}

/// Hints the processor to fetch `w[at..at + len]` into cache (a no-op elsewhere than x86_64).
#[inline(always)]
pub(super) fn prefetch(w: &[f64], at: usize, len: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let first = w.as_ptr().wrapping_add(at) as *const i8;
        let last = w.as_ptr().wrapping_add(at + len.max(1) - 1) as *const i8;
        // SAFETY: a prefetch is only a hint: it never faults and reads nothing, whatever the
        // address (SSE is part of the x86_64 baseline).
        unsafe {
            _mm_prefetch::<_MM_HINT_T0>(first);
            _mm_prefetch::<_MM_HINT_T0>(last);
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (w, at, len);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn portable_and_dispatched_kernels_agree() {
        let residues: Vec<u32> = (0..403).map(|l| (l * 7) % 403).collect();
        let salts: Vec<u32> = (0..403).map(|l| hash::layer_salt(3, l)).collect();
        let (mut a, mut b) = (vec![5u32; 403], vec![5u32; 403]);
        add_carries(&mut a, &residues, 200, 0x9E37_79B9);
        add_carries_body(&mut b, &residues, 200, 0x9E37_79B9);
        assert_eq!(a, b);
        assert_eq!(a.iter().filter(|&&k| k != 5).count(), 203);
        let (mut ca, mut cb) = (vec![0u32; 403], vec![0u32; 403]);
        hash_cells(&mut ca, &a, &salts, 11, 40_000);
        hash_cells_body(&mut cb, &a, &salts, 11, 40_000);
        assert_eq!(ca, cb);
        assert!(ca.iter().all(|&c| c < 40_000));
    }
}
