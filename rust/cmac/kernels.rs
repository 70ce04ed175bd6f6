//! The indexing hot loop in two versions: portable and AVX2 (chosen at run time by what the
//! processor has). Integer arithmetic only, so both give the same bits, and a test checks each
//! against the definition. (An AVX-512 version was 9 % faster alone but made a whole trial
//! about 3 % slower, the wide registers slowing the code around it; it is not used.)
//!
//! The layers are taken [`LANES`] at a time: their keys stay in registers while every input
//! adds its carries (one compare and one masked add per input), then the lanes are hashed and
//! stored. The residues are laid out for this walk ([`carry_table`]): block `b` holds, input
//! after input, the residues of layers `b LANES .. (b + 1) LANES`, so the loop reads memory in
//! order.

use super::hash;

/// Layers per block of the indexing loop (two AVX2 registers of `u32`).
pub(super) const LANES: usize = 16;

/// The residues `r_{l,i}` (input-major, `n x m`) rearranged in blocks of [`LANES`] layers: for
/// block `b` and input `i`, `table[(b n + i) LANES + j] = r_{b LANES + j, i}`; the lanes past
/// the last layer hold 0 (their results are never stored).
pub(super) fn carry_table(residues: &[u32], inputs: usize, layers: usize) -> Vec<u32> {
    let blocks = layers.div_ceil(LANES);
    let mut table = vec![0u32; blocks * inputs * LANES];
    for (i, row) in residues.chunks_exact(layers).enumerate() {
        for (l, &r) in row.iter().enumerate() {
            table[((l / LANES) * inputs + i) * LANES + l % LANES] = r;
        }
    }
    table
}

/// `salts` padded with zeros to whole blocks of [`LANES`].
pub(super) fn padded(salts: &[u32]) -> Vec<u32> {
    let mut out = salts.to_vec();
    out.resize(salts.len().div_ceil(LANES) * LANES, 0);
    out
}

/// What the indexing loop reads: the residues in its order ([`carry_table`]), each input's
/// threshold `t_i = m - g_i` and multiplier `R_i`, the salts ([`padded`]), the key's base
/// `sum_i b_i R_i` and the memory size `M`.
pub(super) struct Carries<'a> {
    pub table: &'a [u32],
    pub thresholds: &'a [u32],
    pub multipliers: &'a [u32],
    pub salts: &'a [u32],
    pub base: u32,
    pub memory: u32,
}

/// For every layer `l`: `key_l = base + sum_i [r_{l,i} >= t_i] R_i (mod 2^32)` (a layer moves
/// to the next cell along input `i` when its residue reaches the threshold `t_i = m - g_i`),
/// then `cells[l] = physical_cell(key_l, salts[l], memory)`. The portable reference.
fn locate_portable(cells: &mut [u32], c: &Carries<'_>) {
    let n = c.thresholds.len();
    let (blocks, _) = c.table.as_chunks::<LANES>();
    let (salts, _) = c.salts.as_chunks::<LANES>();
    for ((out, block), salt) in cells
        .chunks_mut(LANES)
        .zip(blocks.chunks_exact(n))
        .zip(salts)
    {
        for (j, cell) in out.iter_mut().enumerate() {
            let mut key = c.base;
            for ((residues, &t), &r) in block.iter().zip(c.thresholds).zip(c.multipliers) {
                if residues[j] >= t {
                    key = key.wrapping_add(r);
                }
            }
            *cell = hash::physical_cell(key, salt[j], c.memory);
        }
    }
}

/// [`locate_portable`] in AVX2: per block of 16 layers (two registers of 8), one compare and
/// one masked add per input, then `fmix32` and the range reduction on all lanes at once.
///
/// # Safety
/// The processor must support AVX2; `table` and `salts` hold whole blocks for every block of
/// `cells` (as [`carry_table`] and [`padded`] make them).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn locate_avx2(cells: &mut [u32], c: &Carries<'_>) {
    use std::arch::x86_64::*;
    let n = c.thresholds.len();
    let (blocks, _) = c.table.as_chunks::<LANES>();
    let (salts, _) = c.salts.as_chunks::<LANES>();
    let c1 = _mm256_set1_epi32(hash::FMIX_1 as i32);
    let c2 = _mm256_set1_epi32(hash::FMIX_2 as i32);
    let mem = _mm256_set1_epi64x(i64::from(c.memory));
    for ((out, block), salt) in cells
        .chunks_mut(LANES)
        .zip(blocks.chunks_exact(n))
        .zip(salts)
    {
        let mut key = [_mm256_set1_epi32(c.base as i32); 2];
        for ((residues, &t), &r) in block.iter().zip(c.thresholds).zip(c.multipliers) {
            let (t, r) = (_mm256_set1_epi32(t as i32), _mm256_set1_epi32(r as i32));
            for (half, k) in key.iter_mut().enumerate() {
                // SAFETY: `residues` is 16 u32; each half reads 8 of them.
                let res = unsafe { _mm256_loadu_si256(residues.as_ptr().add(8 * half).cast()) };
                // res >= t (unsigned) exactly where max(res, t) == res.
                let carry = _mm256_cmpeq_epi32(_mm256_max_epu32(res, t), res);
                *k = _mm256_add_epi32(*k, _mm256_and_si256(carry, r));
            }
        }
        let mut lanes = [0u32; LANES];
        for (half, &k) in key.iter().enumerate() {
            // SAFETY: `salt` is 16 u32; each half reads 8 of them.
            let s = unsafe { _mm256_loadu_si256(salt.as_ptr().add(8 * half).cast()) };
            let mut h = _mm256_xor_si256(k, s);
            h = _mm256_xor_si256(h, _mm256_srli_epi32::<16>(h));
            h = _mm256_mullo_epi32(h, c1);
            h = _mm256_xor_si256(h, _mm256_srli_epi32::<13>(h));
            h = _mm256_mullo_epi32(h, c2);
            h = _mm256_xor_si256(h, _mm256_srli_epi32::<16>(h));
            let even = _mm256_srli_epi64::<32>(_mm256_mul_epu32(h, mem));
            let odd = _mm256_mul_epu32(_mm256_srli_epi64::<32>(h), mem);
            let cell = _mm256_blend_epi32::<0b1010_1010>(even, odd);
            // SAFETY: `lanes` is 16 u32; each half writes 8 of them.
            unsafe { _mm256_storeu_si256(lanes.as_mut_ptr().add(8 * half).cast(), cell) };
        }
        out.copy_from_slice(&lanes[..out.len()]);
    }
}

/// The physical cell of every layer (see [`locate_portable`]); `table` from [`carry_table`],
/// `salts` from [`padded`].
#[inline]
pub(super) fn locate(cells: &mut [u32], c: &Carries<'_>) {
    let blocks = cells.len().div_ceil(LANES);
    assert!(
        c.table.len() >= blocks * c.thresholds.len() * LANES
            && c.salts.len() >= blocks * LANES
            && c.multipliers.len() == c.thresholds.len(),
        "carry table, salts and multipliers must cover every block"
    );
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor supports AVX2 (checked on the line above) and the tables cover
        // every block (asserted above).
        return unsafe { locate_avx2(cells, c) };
    }
    locate_portable(cells, c)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every compiled variant gives the cells of the definition, for layer counts that fill
    /// the last block and that do not.
    #[test]
    fn every_variant_matches_the_definition() {
        for &(m, n) in &[(403usize, 3usize), (400, 14), (7, 2), (16, 1)] {
            let residues: Vec<u32> = (0..n)
                .flat_map(|i| (0..m).map(move |l| ((l * (2 * i + 1)) % m) as u32))
                .collect();
            let salts: Vec<u32> = (0..m).map(|l| hash::layer_salt(3, l)).collect();
            let r: Vec<u32> = (0..n).map(|i| hash::input_multiplier(3, i)).collect();
            let t: Vec<u32> = (0..n).map(|i| (m - (37 * i + 5) % m) as u32).collect();
            let expect: Vec<u32> = (0..m)
                .map(|l| {
                    let key = (0..n).fold(11u32, |k, i| {
                        if residues[i * m + l] >= t[i] {
                            k.wrapping_add(r[i])
                        } else {
                            k
                        }
                    });
                    hash::physical_cell(key, salts[l], 40_000)
                })
                .collect();
            let (table, salts) = (carry_table(&residues, n, m), padded(&salts));
            let c = Carries {
                table: &table,
                thresholds: &t,
                multipliers: &r,
                salts: &salts,
                base: 11,
                memory: 40_000,
            };
            let mut cells = vec![0u32; m];
            locate_portable(&mut cells, &c);
            assert_eq!(cells, expect, "portable, m = {m}");
            cells.fill(0);
            locate(&mut cells, &c);
            assert_eq!(cells, expect, "dispatched, m = {m}");
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                cells.fill(0);
                // SAFETY: AVX2 is checked on the line above; the tables come from
                // `carry_table` and `padded`.
                unsafe { locate_avx2(&mut cells, &c) };
                assert_eq!(cells, expect, "AVX2, m = {m}");
            }
        }
    }
}
