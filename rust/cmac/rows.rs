//! Row kernels over the active cells' weight rows (cell-major: row `cell` holds its `k`
//! outputs): the network output and the delta rule. Specialised at compile time for the
//! common widths (1, 2, 3, 4, 6: the output count for the output, the learning outputs' span
//! for the delta rule), with a generic fallback.

/// `out_j = c sum_l w[cells_l, j]` (eq. (36)'s `phi^T w`: a cell hit by two layers counts
/// twice). Summation order, fixed so every call gives the same bits: four partial sums over
/// the layers `l = 0, 1, 2, 3 (mod 4)`, combined as `(s0 + s1) + (s2 + s3)`, then times `c`
/// (the generic fallback sums in layer order).
pub(super) fn sum_rows(w: &[f64], k: usize, cells: &[u32], c: f64, out: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor supports AVX2 (checked on the line above).
        return unsafe { sum_rows_avx2(w, k, cells, c, out) };
    }
    sum_rows_body(w, k, cells, c, out)
}

/// [`sum_rows_body`] compiled for AVX2 (no FMA: every lane rounds as the portable code does).
///
/// # Safety
/// The processor must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sum_rows_avx2(w: &[f64], k: usize, cells: &[u32], c: f64, out: &mut [f64]) {
    sum_rows_body(w, k, cells, c, out)
}

#[inline(always)]
fn sum_rows_body(w: &[f64], k: usize, cells: &[u32], c: f64, out: &mut [f64]) {
    match k {
        1 => sum_fixed::<1>(w, cells, c, out),
        2 => sum_fixed::<2>(w, cells, c, out),
        3 => sum_fixed::<3>(w, cells, c, out),
        4 => sum_fixed::<4>(w, cells, c, out),
        6 => sum_fixed::<6>(w, cells, c, out),
        _ => {
            out.fill(0.0);
            for &cell in cells {
                let at = cell as usize * k;
                for (o, v) in out.iter_mut().zip(&w[at..at + k]) {
                    *o += v;
                }
            }
            for o in out.iter_mut() {
                *o *= c;
            }
        }
    }
}

/// Whether every cell is a row of `rows`, so the row loops (here and in [`crate::learn`]) index
/// without a check per row. One pass of lane-wise maxima over 16 cells at a time (it vectorises; a plain fold does not).
#[inline(always)]
pub(crate) fn in_range(cells: &[u32], rows: usize) -> bool {
    let (blocks, rest) = cells.as_chunks::<16>();
    let mut top = [0u32; 16];
    for block in blocks {
        for (t, &c) in top.iter_mut().zip(block) {
            *t = (*t).max(c);
        }
    }
    let top = top.iter().chain(rest).fold(0, |a, &c| a.max(c));
    (top as usize) < rows || cells.is_empty()
}

#[inline(always)]
fn sum_fixed<const K: usize>(w: &[f64], cells: &[u32], c: f64, out: &mut [f64]) {
    let (rows, _) = w.as_chunks::<K>();
    assert!(
        in_range(cells, rows.len()),
        "active cells outside the memory"
    );
    let mut acc = [[0.0f64; K]; 4];
    let (quads, rest) = cells.as_chunks::<4>();
    for quad in quads {
        for (a, &cell) in acc.iter_mut().zip(quad) {
            // SAFETY: every cell is below rows.len() (asserted above).
            let row = unsafe { rows.get_unchecked(cell as usize) };
            for j in 0..K {
                a[j] += row[j];
            }
        }
    }
    for (a, &cell) in acc.iter_mut().zip(rest) {
        // SAFETY: as above.
        let row = unsafe { rows.get_unchecked(cell as usize) };
        for j in 0..K {
            a[j] += row[j];
        }
    }
    for (j, o) in out.iter_mut().enumerate().take(K) {
        *o = c * ((acc[0][j] + acc[1][j]) + (acc[2][j] + acc[3][j]));
    }
}

/// The columns `lo..hi` of a cell's row that an update with mask `learn` can move: `lo` the
/// first learning output, `hi` the last one plus one (outputs inside the span that do not learn
/// are stepped by zero); `None` when no output learns.
pub(crate) fn learning_span(learn: &[bool]) -> Option<(usize, usize)> {
    let lo = learn.iter().position(|&on| on)?;
    let hi = learn.iter().rposition(|&on| on)? + 1;
    Some((lo, hi))
}

/// Calls `each(i, cells[i], row)` for every `i` with the columns `lo..lo + width` of row
/// `cells[i]` of `w` (stride `k`), after one check that every cell is a row of `w` (a
/// vectorised pass, [`in_range`]) in place of a bounds check per row. A cell may repeat: each
/// row is borrowed for its call only.
#[inline(always)]
pub(crate) fn for_each_row(
    w: &mut [f64],
    k: usize,
    (lo, width): (usize, usize),
    cells: &[u32],
    mut each: impl FnMut(usize, u32, &mut [f64]),
) {
    assert!(
        lo + width <= k && in_range(cells, w.len() / k),
        "cells outside the memory"
    );
    let base = w.as_mut_ptr();
    for (i, &cell) in cells.iter().enumerate() {
        // SAFETY: cell < w.len() / k and lo + width <= k (asserted above), so the columns lie
        // inside `w`, which stays borrowed here: this row is the only live reference into it.
        let row =
            unsafe { std::slice::from_raw_parts_mut(base.add(cell as usize * k + lo), width) };
        each(i, cell, row);
    }
}

/// Delta rule, eq. (36), on the distinct active cells: for every layer with multiplicity
/// `p > 0` (its cell's first layer) and every learning output `j`,
/// `w <- w + gamma (p c zeta_j - nu w)`, evaluated as `(1 - gamma nu) w + p (gamma c zeta_j)`.
/// Only the columns of [`learning_span`] are touched: an output inside it that does not learn
/// gets `1 w + p 0`, one outside it keeps its weight. (Every output used to get `1 w + p 0`,
/// which is `w` to the bit except that it turns `-0.0` into `+0.0`.)
#[allow(clippy::too_many_arguments)]
pub(super) fn delta_rows(
    w: &mut [f64],
    k: usize,
    cells: &[u32],
    mult: &[u32],
    c: f64,
    zeta: &[f64],
    gamma: f64,
    nu: f64,
    learn: &[bool],
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor supports AVX2 (checked on the line above).
        return unsafe { delta_rows_avx2(w, k, cells, mult, c, zeta, gamma, nu, learn) };
    }
    delta_rows_body(w, k, cells, mult, c, zeta, gamma, nu, learn)
}

/// [`delta_rows_body`] compiled for AVX2 (no FMA: every lane rounds as the portable code does).
///
/// # Safety
/// The processor must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn delta_rows_avx2(
    w: &mut [f64],
    k: usize,
    cells: &[u32],
    mult: &[u32],
    c: f64,
    zeta: &[f64],
    gamma: f64,
    nu: f64,
    learn: &[bool],
) {
    delta_rows_body(w, k, cells, mult, c, zeta, gamma, nu, learn)
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn delta_rows_body(
    w: &mut [f64],
    k: usize,
    cells: &[u32],
    mult: &[u32],
    c: f64,
    zeta: &[f64],
    gamma: f64,
    nu: f64,
    learn: &[bool],
) {
    let Some((lo, hi)) = learning_span(learn) else {
        return;
    };
    let keep = 1.0 - gamma * nu;
    let gc = gamma * c;
    let (zeta, learn) = (&zeta[lo..hi], &learn[lo..hi]);
    by_width!(hi - lo, W => delta_span::<W>(w, k, lo, cells, mult, keep, gc, zeta, learn));
}

/// [`delta_rows`] on the columns from `lo` of rows of stride `k` (`zeta`, `learn`: those
/// columns'), as arrays of `W` (`W > 0`: the loop unrolls; an output that does not learn gets
/// `1 w + p 0`, which is `w` but for `-0.0 -> +0.0`) or, for `W = 0`, as slices of any width
/// (an output that does not learn is skipped).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn delta_span<const W: usize>(
    w: &mut [f64],
    k: usize,
    lo: usize,
    cells: &[u32],
    mult: &[u32],
    keep: f64,
    gc: f64,
    zeta: &[f64],
    learn: &[bool],
) {
    if W == 0 {
        let mult = &mult[..cells.len()];
        for_each_row(w, k, (lo, zeta.len()), cells, |i, _, row| {
            let p = mult[i];
            if p == 0 {
                return;
            }
            let p = f64::from(p);
            for ((wj, &z), &on) in row.iter_mut().zip(zeta).zip(learn) {
                if on {
                    *wj = keep * *wj + p * (gc * z);
                }
            }
        });
        return;
    }
    let mut a = [1.0; W];
    let mut b = [0.0; W];
    for j in 0..W {
        if learn[j] {
            a[j] = keep;
            b[j] = gc * zeta[j];
        }
    }
    // The rows of the cells with p = 0 are not formed ([`for_each_row`] would form each one:
    // 3 instructions a layer more, measured).
    assert!(
        lo + W <= k && in_range(cells, w.len() / k),
        "active cells outside the memory"
    );
    let base = w.as_mut_ptr();
    for (&cell, &p) in cells.iter().zip(mult) {
        if p == 0 {
            continue;
        }
        // SAFETY: cell < w.len() / k and lo + W <= k (asserted above), so the row's columns
        // lo..lo + W lie inside w, and no other reference into w is live.
        let row = unsafe { &mut *base.add(cell as usize * k + lo).cast::<[f64; W]>() };
        let p = f64::from(p);
        for j in 0..W {
            row[j] = a[j] * row[j] + p * b[j];
        }
    }
}
