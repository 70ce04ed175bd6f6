//! Elementary functions for the hot loops, in plain multiplies and adds in a fixed order (no
//! FMA, no libm), so they give the same bits on every processor and compiler, which libm does
//! not promise.

/// `2 / pi`, rounded.
const INV_PIO2: f64 = std::f64::consts::FRAC_2_PI;
/// `pi / 2` in three parts: the first two its leading 33 significant bits each (so that
/// `k PIO2_1` and `k PIO2_2` are exact for `|k| < 2^20`), the third the rest rounded; computed
/// from pi's decimal digits in exact rational arithmetic.
const PIO2_1: f64 = 1.5707963267341256;
const PIO2_2: f64 = 6.077100506303966e-11;
const PIO2_3: f64 = 2.0222662487959506e-21;
/// `1.5 * 2^52`: `(y + ROUND) - ROUND` rounds `|y| < 2^51` to the nearest integer (ties to
/// even, the same for `y` and `-y`), without SSE4.1's `roundsd` or a libm call.
const ROUND: f64 = 6755399441055744.0;
/// Beyond `|x| = 2^19 pi / 2` the quadrant `k` could reach `2^20` and `k PIO2_1` round:
/// [`sin_cos`] hands such arguments (and NaN, infinities) to libm.
pub const SIN_COS_REDUCTION_LIMIT: f64 = 823_549.664_582_643_2;
/// Taylor's coefficients of `sin r = r + r^3 S(r^2)`: `(-1)^i / (2 i + 3)!`, correctly rounded,
/// through `r^17 / 17!`; the first term dropped, `r^19 / 19!`, is below `8.4e-20` on
/// `|r| <= pi / 4`, `2^-63` of `sin r`.
const SIN: [f64; 8] = [
    -0.16666666666666666,
    0.008333333333333333,
    -0.0001984126984126984,
    2.7557319223985893e-06,
    -2.505210838544172e-08,
    1.6059043836821613e-10,
    -7.647163731819816e-13,
    2.8114572543455206e-15,
];
/// Taylor's coefficients of `cos r = 1 - r^2 / 2 + r^4 C(r^2)`: `(-1)^i / (2 i + 4)!`,
/// correctly rounded, through `r^16 / 16!`; the first term dropped, `r^18 / 18!`, is below
/// `2.0e-18` on `|r| <= pi / 4`, `2^-58` of `cos r`.
const COS: [f64; 7] = [
    0.041666666666666664,
    -0.001388888888888889,
    2.48015873015873e-05,
    -2.755731922398589e-07,
    2.08767569878681e-09,
    -1.1470745597729725e-11,
    4.779477332387385e-14,
];

/// `(sin x, cos x)` without libm: Cody and Waite's reduction `r = x - k pi / 2` (`k` the
/// nearest integer to `2 x / pi`, `pi / 2` in three parts, the first product exact), then
/// Taylor polynomials on `|r| <= pi / 4` (by Estrin's scheme: an RK4 stage waits on this
/// latency; the cosine's `1 - r^2 / 2` with its rounding error added back, so that the
/// leading term is exact to the last bit) and the quadrant `k mod 4` by swaps and sign flips.
///
/// Error bound, for `|x| < SIN_COS_REDUCTION_LIMIT` (`2^19 pi / 2`): the reduced `r` carries
/// two roundings (`<= 2^-52 |r|`) and the dropped tail of `pi / 2` (`<= 2^19 * 8.5e-32 =
/// 4.5e-26` absolute), the polynomials' truncation `2^-58` and their evaluation below 1 ulp,
/// so each result
/// is within about 2 ulp of the true value plus `4.5e-26` (`4.4e-16` absolute at most); the
/// test against libm finds at most 2 ulp of difference beyond that `4.5e-26` over `|x| <= 1e5`,
/// near the zeros and for tiny arguments, and at most 1 ulp over the plant's `|x| <= pi`.
/// Exact at 0 (`sin 0 = 0`, `sin -0 = -0`, `cos 0 = 1`) and odd/even exactly: `sin_cos(-x) =
/// (-sin x, cos x)` bit for bit.
/// Other arguments (beyond the limit, NaN, infinities) go to libm's `sin_cos`.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs() >= SIN_COS_REDUCTION_LIMIT || x.is_nan() {
        return x.sin_cos();
    }
    if x == 0.0 {
        return (x, 1.0); // keeps the sign of -0 (the polynomial below would not)
    }
    let y = x * INV_PIO2;
    if y.abs() < 0.5 {
        // k = 0, so r = x exactly and the quadrant is the first (the same bits as the
        // reduction would give): the plant's link angle, |theta2| < pi / 4 in every trial.
        return reduced_sin_cos(x);
    }
    let k = (y + ROUND) - ROUND;
    // x - k PIO2_1 is exact (an exact product, then Sterbenz); two rounded subtractions.
    let r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3;
    let (sin_r, cos_r) = reduced_sin_cos(r);
    // Quadrant q = k mod 4 (two's complement: -1 is 3): sin x = (s, c, -s, -c)[q],
    // cos x = (c, -s, -c, s)[q].
    let q = k as i64 as u64;
    let (a, b) = if q & 1 == 0 {
        (sin_r, cos_r)
    } else {
        (cos_r, sin_r)
    };
    let sin_sign = (q & 2) << 62;
    let cos_sign = ((q + 1) & 2) << 62;
    (
        f64::from_bits(a.to_bits() ^ sin_sign),
        f64::from_bits(b.to_bits() ^ cos_sign),
    )
}

/// `(sin r, cos r)` on `|r| <= pi / 4` by the Taylor polynomials of [`sin_cos`].
#[inline(always)]
fn reduced_sin_cos(r: f64) -> (f64, f64) {
    let z = r * r;
    let z2 = z * z;
    let z4 = z2 * z2;
    let (s, c) = (&SIN, &COS);
    let ps = ((s[0] + s[1] * z) + (s[2] + s[3] * z) * z2)
        + ((s[4] + s[5] * z) + (s[6] + s[7] * z) * z2) * z4;
    let sin_r = r + r * z * ps;
    let pc = ((c[0] + c[1] * z) + (c[2] + c[3] * z) * z2) + ((c[4] + c[5] * z) + c[6] * z2) * z4;
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    (sin_r, w + (((1.0 - w) - hz) + z * z * pc))
}

/// `2^52`: every double at least this large in magnitude is an integer.
const INTEGRAL: f64 = 4_503_599_627_370_496.0;

/// `x` rounded to the nearest integer, ties away from zero: `f64::round` bit for bit (the sign
/// of zero included), without its libm call (x86-64 before SSE4.1 has no rounding
/// instruction): truncation through `i64`, then one step away from zero when the exact
/// remainder is at least 1/2, branch-free (the encoders' readings, 4 a fast step).
#[inline]
pub fn round(x: f64) -> f64 {
    if x.abs() >= INTEGRAL || x.is_nan() {
        return x; // already an integer, or NaN, or infinite
    }
    let t = ((x as i64) as f64).copysign(x);
    let bump = f64::from(u8::from((x - t).abs() >= 0.5)); // x - t is exact
    t + bump.copysign(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_is_f64_round_bit_for_bit() {
        let mut cases = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -2.5,
            0.499_999_999_999_999_94,
            -0.499_999_999_999_999_94,
            INTEGRAL - 0.5,
            -(INTEGRAL - 0.5),
            INTEGRAL,
            1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MIN_POSITIVE,
        ];
        for i in -100_000..=100_000 {
            let x = i as f64;
            cases.extend([x * 0.25, x * 0.1 + 0.05, x * 37.7 + 0.5, x * 1e9 + 0.5]);
        }
        for x in cases {
            assert_eq!(round(x).to_bits(), x.round().to_bits(), "{x}");
        }
        assert!(round(f64::NAN).is_nan());
    }

    /// The distance from `y` to the libm value `want` in units of the last place of `want`,
    /// after the absolute allowance for the dropped tail of `pi / 2` (`TAIL`).
    fn ulps(y: f64, want: f64) -> f64 {
        let ulp = f64::from_bits(want.abs().max(f64::MIN_POSITIVE).to_bits() + 1) - want.abs();
        ((y - want).abs() - TAIL).max(0.0) / ulp
    }

    /// `2^19` times the part of `pi / 2` beyond the three (`8.5e-32`).
    const TAIL: f64 = 4.5e-26;

    fn check(x: f64, worst: &mut f64) {
        let (s, c) = sin_cos(x);
        *worst = worst.max(ulps(s, x.sin())).max(ulps(c, x.cos()));
        let (ns, nc) = sin_cos(-x);
        assert_eq!(
            (ns.to_bits(), nc.to_bits()),
            ((-s).to_bits(), c.to_bits()),
            "odd and even at {x}"
        );
    }

    #[test]
    fn sin_cos_agrees_with_libm_to_2_ulp() {
        // The plant's angles: 1 ulp.
        let mut plant = 0.0f64;
        for i in -200_000..=200_000 {
            check(i as f64 * 1.6e-5, &mut plant);
        }
        assert!(plant <= 1.0, "{plant} ulp");
        let mut worst = 0.0f64;
        // Dense over the plant's angles, then wide, then near the multiples of pi / 2 (where
        // the reduction cancels) and tiny arguments.
        for i in 0..=400_000 {
            check(i as f64 * 2e-5, &mut worst);
            check(i as f64 * 0.25 + 0.1, &mut worst);
            check(1e-300 * i as f64, &mut worst);
        }
        for k in 1..=20_000i32 {
            let x = k as f64 * std::f64::consts::FRAC_PI_2;
            for d in [0.0, 1e-12, -1e-7, 3e-3] {
                check(x + d, &mut worst);
            }
        }
        for x in [
            1e-8,
            std::f64::consts::FRAC_PI_4,
            1.0,
            3.0,
            1e3,
            8e5,
            823_549.0,
        ] {
            check(x, &mut worst);
        }
        assert!(worst <= 2.0, "{worst} ulp");
    }

    #[test]
    fn sin_cos_exact_at_zero_and_falls_back_beyond_its_range() {
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        let (s, c) = sin_cos(-0.0);
        assert!(s == 0.0 && s.is_sign_negative() && c == 1.0);
        for x in [1e6, -3e12, f64::INFINITY, f64::NAN] {
            let (s, c) = sin_cos(x);
            let (ws, wc) = x.sin_cos();
            assert_eq!(
                (s.to_bits(), c.to_bits()),
                (ws.to_bits(), wc.to_bits()),
                "{x}"
            );
        }
    }
}
