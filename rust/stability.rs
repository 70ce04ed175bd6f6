//! Stability analysis of the multirate flexible-joint design: the discrete-time error model
//! `a_k, b_k, m_k, g_k` (eqs. 24, 27), the Lyapunov matrix `L` and its smallest eigenvalue
//! (eqs. 41-42), and the ultimate bounds `delta_Z`, `z_b` (eqs. 40, 45-50, section 3.3).
//!
//! # The continuous-time error dynamics (section 3.4)
//!
//! The fast feedback makes the flexible arm's errors `zeta = [z_1, z_2, z_3]` obey eq. (59),
//! `calM zeta' = -calG zeta + calF + mu_k`, rewritten as eq. (62) with the symmetric part
//! `Gamma = 0.5 (calG + calG^T) = blockdiag(G_1, G_2, G_3)` (the coupling `+-I` blocks of
//! `calG` are skew and drop out):
//!
//! ```text
//! A = -calM^-1 Gamma,   B = calM^-1                                       (62)
//! case 1 (3.4.1, K_1 = K_2):  calM = blockdiag(K^-1 M(theta_2), I, J)    (59)
//! case 2 (3.4.2):             calM = blockdiag(M(theta_2),      I, K^-1 J)
//! ```
//!
//! Case 2 follows the fast law of [`crate::control::backstepping`], which takes
//! `z_2 = K phi - mu_1` (eq. 74) and `z_3 = K phi' - mu_2`; its third row is then
//! `K^-1 J z_3' = ...`. The paper says only that "the top-left matrix in calM becomes M";
//! with that law the bottom-right block also becomes `K^-1 J`.
//!
//! # The discrete-time model (section 3.1)
//!
//! With zero-order hold over the network period `h = 1 / f`,
//!
//! ```text
//! a_k = expm(A h),   b_k = int_0^h expm(A s) ds B                         (24)
//! m_k = b_k^-1,      g_k = b_k^-1 a_k                                      (27)
//! ```
//!
//! computed together from one exponential of the augmented matrix,
//! `expm([[A, B], [0, 0]] h) = [[a_k, b_k], [0, I]]`. For any symmetric positive definite
//! `calM` and diagonal positive `Gamma`, `b_k`, `g_k` and `m_k^T g_k^-1 m_k` are symmetric in
//! exact arithmetic (`b_k = f(calM^-1 Gamma) calM^-1` for an analytic `f`); rounding leaves
//! them asymmetric by about `1e-16` relative, so the eigenvalues below are taken of the
//! symmetric parts `(X + X^T) / 2`.
//!
//! # The Lyapunov matrix (section 3.2)
//!
//! ```text
//! L = -[[lambda_max(g_k - m_k^T g_k^-1 m_k) + gamma ||phi||^2,  -nu gamma],
//!       [-nu gamma,  -2 nu + nu^2 gamma + lambda_max(g_k^-1) ||phi||^2]]        (41)
//! L_min = inf_theta lambda(L) > 0                                                (42)
//! ```
//!
//! `M` depends on `theta_2` only, through `cos theta_2`, so the infimum of eq. (42) is taken
//! over a grid of `theta_2` in `[0, pi]`. Section 4.3 evaluates at `theta_2 = 0` only
//! ("the smallest eigenvalues of L are found at theta_2 = 0");
//! [`StabilityAnalysis::extremes_over_grid`] checks that claim.

use crate::error::{require_finite, require_non_negative, require_positive, Error, Result};
use crate::plant::FlexibleJointArm;
use nalgebra::{Const, DimMin, Matrix2, Matrix6, SMatrix, Vector2, Vector6};

/// Largest one-norm of `A h` accepted by [`expm`]: beyond it the scaling-and-squaring needs
/// more than about 40 squarings and every decaying mode has underflowed anyway.
pub const EXPM_NORM_LIMIT: f64 = 1.0e12;

/// Default number of `theta_2` grid points in `[0, pi]` for the infima of eqs. (42), (47):
/// one degree apart.
pub const DEFAULT_THETA2_POINTS: usize = 181;

/// The matrix exponential `expm(x)` of a small fixed-size matrix (nalgebra's Pade
/// scaling-and-squaring, Al-Mohy and Higham's algorithm, as `scipy.linalg.expm`).
///
/// Errors (naming `name`) when an entry is not finite or the one-norm exceeds
/// [`EXPM_NORM_LIMIT`], so the underlying routine can neither panic nor loop for long.
pub fn expm<const N: usize>(
    name: &'static str,
    x: &SMatrix<f64, N, N>,
) -> Result<SMatrix<f64, N, N>>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    if let Some(v) = x.iter().find(|v| !v.is_finite()) {
        return Err(Error::invalid(name, format!("must be finite, got {v}")));
    }
    let norm = x.column_iter().map(|c| c.abs().sum()).fold(0.0, f64::max);
    if norm > EXPM_NORM_LIMIT {
        return Err(Error::invalid(
            name,
            format!("one-norm {norm:e} exceeds {EXPM_NORM_LIMIT:e}: expm would underflow"),
        ));
    }
    let e = x.exp();
    if e.iter().all(|v| v.is_finite()) {
        Ok(e)
    } else {
        Err(Error::invalid(name, "its exponential is not finite"))
    }
}

/// The symmetric part `(x + x^T) / 2`.
pub fn symmetric_part<const N: usize>(x: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    (x + x.transpose()) * 0.5
}

/// The relative asymmetry `max |x - x^T| / max |x|` (0 for the zero matrix).
pub fn asymmetry<const N: usize>(x: &SMatrix<f64, N, N>) -> f64 {
    let scale = x.amax();
    if scale == 0.0 {
        0.0
    } else {
        (x - x.transpose()).amax() / scale
    }
}

/// Smallest and largest eigenvalue of the symmetric part of `x`.
fn eigen_range(x: &Matrix6<f64>) -> (f64, f64) {
    let ev = symmetric_part(x).symmetric_eigenvalues();
    (ev.min(), ev.max())
}

/// Smallest eigenvalue of a symmetric 2x2 matrix, closed form.
pub fn lambda_min_2x2(l: &Matrix2<f64>) -> f64 {
    let mean = 0.5 * (l[(0, 0)] + l[(1, 1)]);
    let half_diff = 0.5 * (l[(0, 0)] - l[(1, 1)]);
    let off = 0.5 * (l[(0, 1)] + l[(1, 0)]);
    mean - half_diff.hypot(off)
}

/// Which flexible-joint backstepping design the error dynamics belong to (section 3.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StiffnessCase {
    /// Case 1, section 3.4.1 (identical joint stiffnesses, `K_1 = K_2`):
    /// `calM = blockdiag(K^-1 M, I, J)`.
    Identical,
    /// Case 2, section 3.4.2 (differing, known stiffnesses) with the fast law of
    /// [`crate::control::backstepping`]: `calM = blockdiag(M, I, K^-1 J)`.
    Differing,
}

impl StiffnessCase {
    /// `"identical"` or `"differing"` (the names `ExperimentConfig.stiffness_case` uses);
    /// errors name the argument `case`.
    pub fn parse(name: &str) -> Result<Self> {
        match name {
            "identical" => Ok(StiffnessCase::Identical),
            "differing" => Ok(StiffnessCase::Differing),
            other => Err(Error::invalid(
                "case",
                format!("must be 'identical' or 'differing', got {other:?}"),
            )),
        }
    }

    /// The name [`StiffnessCase::parse`] accepts.
    pub fn name(&self) -> &'static str {
        match self {
            StiffnessCase::Identical => "identical",
            StiffnessCase::Differing => "differing",
        }
    }
}

/// The weight-update constants of eq. (36) and the basis-function norm bound used in
/// eq. (41): adaptation gain `gamma > 0`, leakage `nu >= 0`, `||phi|| >= 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeightUpdate {
    gamma: f64,
    nu: f64,
    phi_norm: f64,
}

impl WeightUpdate {
    /// Section 4.3: `gamma = 0.2`, `nu = 2`, `||phi|| <= 0.1`.
    pub const PAPER: WeightUpdate = WeightUpdate {
        gamma: 0.2,
        nu: 2.0,
        phi_norm: 0.1,
    };

    /// Validated constants; errors name `gamma`, `nu` or `phi_norm`.
    pub fn new(gamma: f64, nu: f64, phi_norm: f64) -> Result<Self> {
        Ok(WeightUpdate {
            gamma: require_positive("gamma", gamma)?,
            nu: require_non_negative("nu", nu)?,
            phi_norm: require_non_negative("phi_norm", phi_norm)?,
        })
    }

    /// Adaptation gain `gamma` of eq. (36).
    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// Leakage `nu` of eq. (36).
    pub fn nu(&self) -> f64 {
        self.nu
    }

    /// Bound on the basis-function norm `||phi||`.
    pub fn phi_norm(&self) -> f64 {
        self.phi_norm
    }
}

impl Default for WeightUpdate {
    /// [`WeightUpdate::PAPER`].
    fn default() -> Self {
        WeightUpdate::PAPER
    }
}

/// Checks the diagonal of `Gamma`: every entry finite and `> 0`; errors name `gains`.
fn require_gains(gains: &Vector6<f64>) -> Result<()> {
    match gains.iter().position(|g| !(g.is_finite() && *g > 0.0)) {
        None => Ok(()),
        Some(i) => Err(Error::invalid(
            "gains",
            format!("must be finite and > 0, got {} at index {i}", gains[i]),
        )),
    }
}

/// The discrete-time error model at one `theta_2` and period `h`: the continuous `A`, `B`
/// of eq. (62) and `a_k, b_k` (eq. 24), `m_k, g_k` (eq. 27) and `g_k^-1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Discretization {
    /// The global inertia matrix `calM` (eq. 59).
    pub cal_m: Matrix6<f64>,
    /// `A = -calM^-1 Gamma` (eq. 62).
    pub a: Matrix6<f64>,
    /// `B = calM^-1` (eq. 62).
    pub b: Matrix6<f64>,
    /// `a_k = expm(A h)` (eq. 24).
    pub a_k: Matrix6<f64>,
    /// `b_k = int_0^h expm(A s) ds B` (eq. 24).
    pub b_k: Matrix6<f64>,
    /// `m_k = b_k^-1` (eq. 27).
    pub m_k: Matrix6<f64>,
    /// `g_k = b_k^-1 a_k` (eq. 27).
    pub g_k: Matrix6<f64>,
    /// `g_k^-1 = a_k^-1 b_k`, solved from `a_k` directly rather than by inverting `g_k`.
    pub g_k_inv: Matrix6<f64>,
    /// The network period `h` (s).
    pub period: f64,
}

impl Discretization {
    /// Discretizes `calM zeta' = -Gamma zeta + mu_k` with `Gamma = diag(gains)` over the
    /// period `h` (s), eqs. (24), (27), via `expm([[A, B], [0, 0]] h)`.
    ///
    /// Errors name `cal_m` (not finite, not symmetric, not positive definite), `gains`
    /// (an entry not finite and `> 0`) or `frequency_hz` (`h` not finite and `> 0`, or so
    /// long that `a_k` is singular to working precision).
    pub fn new(cal_m: &Matrix6<f64>, gains: &Vector6<f64>, h: f64) -> Result<Self> {
        if let Some(v) = cal_m.iter().find(|v| !v.is_finite()) {
            return Err(Error::invalid("cal_m", format!("must be finite, got {v}")));
        }
        if asymmetry(cal_m) > 1e-12 {
            return Err(Error::invalid("cal_m", "must be symmetric"));
        }
        require_gains(gains)?;
        if !(h.is_finite() && h > 0.0) {
            return Err(Error::invalid(
                "frequency_hz",
                format!("must give a finite period h > 0, got h = {h}"),
            ));
        }
        let chol = cal_m
            .cholesky()
            .ok_or_else(|| Error::invalid("cal_m", "must be positive definite"))?;
        let b = symmetric_part(&chol.inverse());
        let a = -b * Matrix6::from_diagonal(gains);

        let mut aug = SMatrix::<f64, 12, 12>::zeros();
        aug.fixed_view_mut::<6, 6>(0, 0).copy_from(&(a * h));
        aug.fixed_view_mut::<6, 6>(0, 6).copy_from(&(b * h));
        let norm = aug.column_iter().map(|c| c.abs().sum()).fold(0.0, f64::max);
        if norm.is_nan() || norm > EXPM_NORM_LIMIT {
            return Err(Error::invalid(
                "frequency_hz",
                format!("too low: ||A h|| = {norm:e} exceeds {EXPM_NORM_LIMIT:e}"),
            ));
        }
        let e = expm("frequency_hz", &aug)?;
        let a_k: Matrix6<f64> = e.fixed_view::<6, 6>(0, 0).into_owned();
        let b_k: Matrix6<f64> = e.fixed_view::<6, 6>(0, 6).into_owned();

        let singular = || {
            Error::invalid(
                "frequency_hz",
                format!("too low: a_k is singular to working precision at h = {h} s"),
            )
        };
        let m_k = b_k.lu().try_inverse().ok_or_else(singular)?;
        let g_k = m_k * a_k;
        let g_k_inv = a_k.lu().solve(&b_k).ok_or_else(singular)?;
        let all_finite = [&m_k, &g_k, &g_k_inv]
            .iter()
            .all(|x| x.iter().all(|v| v.is_finite()));
        if !all_finite {
            return Err(singular());
        }
        Ok(Discretization {
            cal_m: *cal_m,
            a,
            b,
            a_k,
            b_k,
            m_k,
            g_k,
            g_k_inv,
            period: h,
        })
    }

    /// `m_k^T g_k^-1 m_k`, the weight of the Lyapunov candidate (32).
    pub fn lyapunov_weight(&self) -> Matrix6<f64> {
        self.m_k.transpose() * self.g_k_inv * self.m_k
    }

    /// The eq. (41) matrix `L` for the weight-update constants `update`, with the
    /// eigenvalues of the (symmetric parts of the) matrices it is built from.
    pub fn lyapunov(&self, update: &WeightUpdate) -> LyapunovMatrix {
        let weight = self.lyapunov_weight();
        let (_, lambda_max_z) = eigen_range(&(self.g_k - weight));
        let (_, lambda_max_g_inv) = eigen_range(&self.g_k_inv);
        let (p1, _) = eigen_range(&weight);
        let (gamma, nu, phi2) = (update.gamma, update.nu, update.phi_norm.powi(2));
        let l11 = lambda_max_z + gamma * phi2;
        let l22 = -2.0 * nu + nu * nu * gamma + lambda_max_g_inv * phi2;
        let l = -Matrix2::new(l11, -nu * gamma, -nu * gamma, l22);
        LyapunovMatrix {
            l,
            lambda_min: lambda_min_2x2(&l),
            lambda_max_z,
            lambda_max_g_inv,
            p1,
        }
    }
}

/// The Lyapunov matrix `L` of eq. (41) at one `theta_2`, and the eigenvalues it uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LyapunovMatrix {
    /// `L` (eq. 41), symmetric by construction.
    pub l: Matrix2<f64>,
    /// The smaller eigenvalue of `L`; eq. (42) needs it `> 0`.
    pub lambda_min: f64,
    /// `lambda_max(g_k - m_k^T g_k^-1 m_k)` (of its symmetric part).
    pub lambda_max_z: f64,
    /// `lambda_max(g_k^-1)` (of its symmetric part), used in eq. (41) and section 3.3.
    pub lambda_max_g_inv: f64,
    /// `lambda_min(m_k^T g_k^-1 m_k)`, whose infimum is `P_1,min` of eq. (47).
    pub p1: f64,
}

/// Infima and suprema over a set of `theta_2` values, as eqs. (42), (47) and section 3.3 need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extremes {
    /// `L_min = inf lambda_min(L)` (eq. 42).
    pub lambda_min: f64,
    /// The `theta_2` (rad) where `L_min` is attained (the first one, on ties).
    pub theta2_at_lambda_min: f64,
    /// `lambda_min(L)` at `theta_2 = 0`, the value section 4.3 and Table 3 report.
    pub lambda_min_at_zero: f64,
    /// `P_1,min = inf lambda_min(m_k^T g_k^-1 m_k)` (eq. 47).
    pub p1_min: f64,
    /// `sup lambda_max(g_k^-1)` (section 3.3, with `d_max`).
    pub lambda_max_g_inv: f64,
}

/// The analysis for one arm, design case, feedback gains, network frequency and
/// weight-update constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StabilityAnalysis {
    arm: FlexibleJointArm,
    case: StiffnessCase,
    gains: Vector6<f64>,
    period: f64,
    update: WeightUpdate,
}

impl StabilityAnalysis {
    /// Validates the inputs: `gains` is the diagonal of `Gamma = blockdiag(G_1, G_2, G_3)`
    /// (each entry finite and `> 0`), `frequency_hz` the network frequency (finite, `> 0`).
    /// Case 1 needs equal joint stiffnesses (else `K^-1 M` is not symmetric, section 3.4.1);
    /// the error names `stiffness`.
    pub fn new(
        arm: FlexibleJointArm,
        case: StiffnessCase,
        gains: Vector6<f64>,
        frequency_hz: f64,
        update: WeightUpdate,
    ) -> Result<Self> {
        require_positive("frequency_hz", frequency_hz)?;
        require_gains(&gains)?;
        let k = arm.stiffness();
        if case == StiffnessCase::Identical && (k[0] - k[1]).abs() > 1e-12 * k[0].max(k[1]) {
            return Err(Error::invalid(
                "stiffness",
                format!(
                    "case 'identical' (section 3.4.1) needs equal joint stiffnesses, got \
                     ({}, {}); use case 'differing'",
                    k[0], k[1]
                ),
            ));
        }
        Ok(StabilityAnalysis {
            arm,
            case,
            gains,
            period: 1.0 / frequency_hz,
            update,
        })
    }

    /// Section 4.3's setting: Table 1 with a point-mass payload of `payload_kg` (0.175 m
    /// from joint 2), case 1, unit gains `Gamma = I`, `gamma = 0.2`, `nu = 2`, `||phi|| = 0.1`.
    pub fn paper(payload_kg: f64, frequency_hz: f64) -> Result<Self> {
        Self::new(
            FlexibleJointArm::paper(payload_kg)?,
            StiffnessCase::Identical,
            Vector6::repeat(1.0),
            frequency_hz,
            WeightUpdate::PAPER,
        )
    }

    /// The network period `h = 1 / frequency_hz` (s).
    pub fn period(&self) -> f64 {
        self.period
    }

    /// The weight-update constants.
    pub fn update(&self) -> &WeightUpdate {
        &self.update
    }

    /// The design case.
    pub fn case(&self) -> StiffnessCase {
        self.case
    }

    /// The global inertia matrix `calM(theta_2)` of eq. (59) (case 1) or section 3.4.2
    /// (case 2, see the module docs). Errors name `theta2` when it is not finite.
    pub fn global_inertia(&self, theta2: f64) -> Result<Matrix6<f64>> {
        require_finite("theta2", theta2)?;
        let m = self.arm.mass_matrix(theta2);
        let k = self.arm.stiffness();
        let j = self.arm.rotor_inertia();
        let (top, bottom) = match self.case {
            StiffnessCase::Identical => (m / k[0], j),
            StiffnessCase::Differing => (m, j.component_div(&k)),
        };
        let mut cal_m = Matrix6::zeros();
        cal_m.fixed_view_mut::<2, 2>(0, 0).copy_from(&top);
        cal_m[(2, 2)] = 1.0;
        cal_m[(3, 3)] = 1.0;
        cal_m[(4, 4)] = bottom[0];
        cal_m[(5, 5)] = bottom[1];
        Ok(cal_m)
    }

    /// `a_k, b_k, m_k, g_k` at `theta_2` (eqs. 24, 27).
    pub fn discretize(&self, theta2: f64) -> Result<Discretization> {
        Discretization::new(&self.global_inertia(theta2)?, &self.gains, self.period)
    }

    /// `L` and `lambda_min(L)` at `theta_2` (eq. 41).
    pub fn lyapunov(&self, theta2: f64) -> Result<LyapunovMatrix> {
        Ok(self.discretize(theta2)?.lyapunov(&self.update))
    }

    /// The infima of eqs. (42), (47) and the supremum of `lambda_max(g_k^-1)` over the given
    /// `theta_2` values (rad; at least one, each finite).
    pub fn extremes(&self, theta2: &[f64]) -> Result<Extremes> {
        if theta2.is_empty() {
            return Err(Error::invalid("theta2", "needs at least one value"));
        }
        let at_zero = self.lyapunov(0.0)?.lambda_min;
        let mut out = Extremes {
            lambda_min: f64::INFINITY,
            theta2_at_lambda_min: theta2[0],
            lambda_min_at_zero: at_zero,
            p1_min: f64::INFINITY,
            lambda_max_g_inv: f64::NEG_INFINITY,
        };
        for &t in theta2 {
            let l = self.lyapunov(t)?;
            if l.lambda_min < out.lambda_min {
                out.lambda_min = l.lambda_min;
                out.theta2_at_lambda_min = t;
            }
            out.p1_min = out.p1_min.min(l.p1);
            out.lambda_max_g_inv = out.lambda_max_g_inv.max(l.lambda_max_g_inv);
        }
        Ok(out)
    }

    /// [`StabilityAnalysis::extremes`] over `points` equally spaced `theta_2` in `[0, pi]`
    /// (`points >= 2`; `M` depends on `cos theta_2` only, so this covers every `theta_2`).
    pub fn extremes_over_grid(&self, points: usize) -> Result<Extremes> {
        if points < 2 {
            return Err(Error::invalid(
                "points",
                format!("must be >= 2, got {points}"),
            ));
        }
        let step = std::f64::consts::PI / (points - 1) as f64;
        let grid: Vec<f64> = (0..points).map(|i| i as f64 * step).collect();
        self.extremes(&grid)
    }
}

/// The ultimate bounds of section 3.2 (eqs. 40, 45, 47, 50) with the approximation-error
/// terms of section 3.3.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UltimateBounds {
    /// `R` of eq. (40) / section 3.3.
    pub r: Vector2<f64>,
    /// `D` of eq. (40) / section 3.3.
    pub d: f64,
    /// `L_min` used (eq. 42).
    pub l_min: f64,
    /// `P_1,min` used (eq. 47).
    pub p1_min: f64,
    /// `delta_Z`, the ultimate bound on `||Z|| = ||(||z_k||, ||w~_k||)||` (eq. 45).
    pub delta_z: f64,
    /// `z_b = delta_Z / sqrt(P_1,min gamma)` (eq. 50).
    pub z_b: f64,
    /// The bound on `||z_k||`: `max(z_b, delta_Z)` (the note after eq. 50).
    pub z_bound: f64,
}

impl UltimateBounds {
    /// The bounds for ideal-weight norm `w_norm = ||w||` and approximation-error bound
    /// `d_max` (both finite, `>= 0`; the paper gives no values), from the extremes over
    /// `theta_2` and the weight-update constants:
    ///
    /// ```text
    /// R = [2 nu gamma ||w|| + 2 d_max, (nu - nu^2 gamma) ||w|| + 2 lambda_max(g_k^-1) d_max]
    /// D = gamma nu^2 ||w||^2 + d_max^2 lambda_max(g_k^-1)                    (40), 3.3
    /// delta_Z = ||R|| / (2 L_min) + sqrt(||R||^2 / (4 L_min^2) + D / L_min)  (45)
    /// z_b = delta_Z / sqrt(P_1,min gamma)                                    (50)
    /// ```
    ///
    /// `R` and `D` are as printed. Eq. (45) is the positive root of `s_d = 0` (eq. 44);
    /// the printed (45) closes the square root before `D / L_min`, a typesetting slip.
    /// `Ok(None)` when `L_min <= 0`: eq. (42) fails and there is no bound.
    pub fn new(
        extremes: &Extremes,
        update: &WeightUpdate,
        w_norm: f64,
        d_max: f64,
    ) -> Result<Option<Self>> {
        require_non_negative("w_norm", w_norm)?;
        require_non_negative("d_max", d_max)?;
        let l_min = extremes.lambda_min;
        if l_min.is_nan() || l_min <= 0.0 {
            return Ok(None);
        }
        let (gamma, nu) = (update.gamma, update.nu);
        let g_inv = extremes.lambda_max_g_inv;
        let r = Vector2::new(
            2.0 * nu * gamma * w_norm + 2.0 * d_max,
            (nu - nu * nu * gamma) * w_norm + 2.0 * g_inv * d_max,
        );
        let d = gamma * nu * nu * w_norm * w_norm + d_max * d_max * g_inv;
        let rn = r.norm();
        let delta_z = rn / (2.0 * l_min) + (rn * rn / (4.0 * l_min * l_min) + d / l_min).sqrt();
        let z_b = delta_z / (extremes.p1_min * gamma).sqrt();
        Ok(Some(UltimateBounds {
            r,
            d,
            l_min,
            p1_min: extremes.p1_min,
            delta_z,
            z_b,
            z_bound: z_b.max(delta_z),
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Matrix3, SymmetricEigen};

    /// Section 4.3's analysis, as the paper runs it.
    fn paper(payload: f64, f: f64) -> StabilityAnalysis {
        StabilityAnalysis::paper(payload, f).unwrap()
    }

    #[test]
    fn expm_matches_closed_forms() {
        // Rotation generator: expm([[0, w], [-w, 0]] t) = [[cos, sin], [-sin, cos]].
        let w: f64 = 2.7;
        let r = expm("x", &Matrix2::new(0.0, w, -w, 0.0)).unwrap();
        assert_relative_eq!(
            r,
            Matrix2::new(w.cos(), w.sin(), -w.sin(), w.cos()),
            epsilon = 1e-14
        );
        // Jordan block: expm([[l, 1], [0, l]]) = e^l [[1, 1], [0, 1]].
        let l: f64 = -1.3;
        let j = expm("x", &Matrix2::new(l, 1.0, 0.0, l)).unwrap();
        assert_relative_eq!(
            j,
            Matrix2::new(1.0, 1.0, 0.0, 1.0) * l.exp(),
            epsilon = 1e-14
        );
        // Nilpotent: expm(N) = I + N + N^2 / 2.
        let n = Matrix3::new(0.0, 2.0, 3.0, 0.0, 0.0, 5.0, 0.0, 0.0, 0.0);
        let e = expm("x", &n).unwrap();
        assert_relative_eq!(e, Matrix3::identity() + n + n * n * 0.5, epsilon = 1e-13);
        // Large norm (scaling and squaring): a stiff diagonal.
        let d = Matrix2::new(-400.0, 0.0, 0.0, 3.0);
        let e = expm("x", &d).unwrap();
        assert_relative_eq!(e[(0, 0)], (-400.0f64).exp(), max_relative = 1e-12);
        assert_relative_eq!(e[(1, 1)], 3.0f64.exp(), max_relative = 1e-13);
        assert!(expm("x", &Matrix2::new(f64::NAN, 0.0, 0.0, 0.0)).is_err());
        assert!(expm("x", &Matrix2::new(1e13, 0.0, 0.0, 0.0)).is_err());
    }

    /// The spectral closed form for `Gamma = I`: with `calM^-1 = Q diag(s) Q^T`,
    /// `a_k = Q diag(e^{-s h}) Q^T`, `b_k = I - a_k`, `g_k^-1 = Q diag(e^{s h} - 1) Q^T`.
    #[test]
    fn zero_order_hold_matches_spectral_closed_form() {
        for (payload, f) in [(0.0, 25.0), (0.0, 50.0), (0.5, 100.0), (1.0, 200.0)] {
            let an = paper(payload, f);
            let d = an.discretize(0.0).unwrap();
            let eig = SymmetricEigen::new(d.b);
            let q = eig.eigenvectors;
            let h = an.period();
            let diag = |f: &dyn Fn(f64) -> f64| {
                q * Matrix6::from_diagonal(&eig.eigenvalues.map(f)) * q.transpose()
            };
            let a_k = diag(&|s| (-s * h).exp());
            let g_inv = diag(&|s| (s * h).exp_m1());
            assert_relative_eq!(d.a_k, a_k, epsilon = 1e-13);
            assert_relative_eq!(d.b_k, Matrix6::identity() - a_k, epsilon = 1e-13);
            // g_k^-1 spans ten decades at 25 Hz: compare relative to its size.
            let rel = (d.g_k_inv - g_inv).amax() / g_inv.amax();
            assert!(rel < 1e-8, "payload {payload}, {f} Hz: rel {rel:e}");
            assert!(asymmetry(&d.g_k) < 1e-10 && asymmetry(&d.b_k) < 1e-12);
        }
    }

    #[test]
    fn table3_no_payload_row_matches_the_paper() {
        // Table 3, payload 0: -3.2e7, -565, 0.70, 1.9 at 25/50/100/200 Hz.
        let ours: Vec<f64> = [25.0, 50.0, 100.0, 200.0]
            .iter()
            .map(|&f| paper(0.0, f).lyapunov(0.0).unwrap().lambda_min)
            .collect();
        assert_relative_eq!(ours[0], -3.2e7, max_relative = 0.03);
        assert_relative_eq!(ours[1], -565.0, max_relative = 0.01);
        assert_relative_eq!(ours[2], 0.70, max_relative = 0.01);
        assert_relative_eq!(ours[3], 1.9, max_relative = 0.02);
    }

    #[test]
    fn a_k_eigenvalues_inside_unit_interval_and_m_k_positive() {
        // Section 3.1: a_k has positive eigenvalues below one, b_k (so m_k) positive ones.
        for payload in [0.0, 0.5, 1.0] {
            for f in [25.0, 50.0, 100.0, 200.0] {
                let d = paper(payload, f).discretize(0.3).unwrap();
                let (lo, hi) = eigen_range(&d.a_k);
                assert!(lo > 0.0 && hi < 1.0, "a_k eigenvalues in ({lo}, {hi})");
                assert!(eigen_range(&d.m_k).0 > 0.0);
                // m_k a_k = g_k and m_k b_k = I (eq. 27).
                assert_relative_eq!(d.m_k * d.b_k, Matrix6::identity(), epsilon = 1e-9);
                assert_relative_eq!(d.g_k * d.g_k_inv, Matrix6::identity(), epsilon = 1e-6);
            }
        }
    }

    #[test]
    fn case2_with_equal_stiffness_is_case1_with_scaled_gains() {
        // K = k I: calM_2 = S calM_1 with S = blockdiag(k I, I, I / k), blockwise scalar, so
        // case 2 with gains Gamma is case 1 with gains S^-1 Gamma, except that b_k, m_k, g_k
        // carry S: a_2 = a_1', b_2 = b_1' S^-1, m_2 = S m_1', g_2 = S g_1'.
        let k = 4.0;
        let arm = FlexibleJointArm::paper(0.5).unwrap();
        let ones = Vector6::repeat(1.0);
        let s = Vector6::new(k, k, 1.0, 1.0, 1.0 / k, 1.0 / k);
        let two = StabilityAnalysis::new(
            arm,
            StiffnessCase::Differing,
            ones,
            50.0,
            WeightUpdate::PAPER,
        )
        .unwrap()
        .discretize(0.4)
        .unwrap();
        let one = StabilityAnalysis::new(
            arm,
            StiffnessCase::Identical,
            ones.component_div(&s),
            50.0,
            WeightUpdate::PAPER,
        )
        .unwrap()
        .discretize(0.4)
        .unwrap();
        let sm = Matrix6::from_diagonal(&s);
        assert_relative_eq!(two.a_k, one.a_k, epsilon = 1e-12);
        assert_relative_eq!(
            two.b_k,
            one.b_k * sm.try_inverse().unwrap(),
            epsilon = 1e-12
        );
        assert_relative_eq!(two.m_k, sm * one.m_k, max_relative = 1e-10);
        assert_relative_eq!(two.g_k, sm * one.g_k, max_relative = 1e-9, epsilon = 1e-9);
    }

    #[test]
    fn case2_with_unit_stiffness_equals_case1() {
        let mut p = crate::plant::FlexibleJointParams::paper(0.0);
        p.stiffness = Vector2::new(1.0, 1.0);
        let arm = FlexibleJointArm::new(p).unwrap();
        let ones = Vector6::repeat(1.0);
        let mk = |c| StabilityAnalysis::new(arm, c, ones, 100.0, WeightUpdate::PAPER).unwrap();
        let one = mk(StiffnessCase::Identical).lyapunov(0.7).unwrap();
        let two = mk(StiffnessCase::Differing).lyapunov(0.7).unwrap();
        assert_relative_eq!(one.l, two.l, max_relative = 1e-12);
    }

    #[test]
    fn l_is_symmetric_and_lambda_min_is_its_smaller_eigenvalue() {
        let l = paper(0.5, 100.0).lyapunov(0.0).unwrap();
        assert_eq!(l.l[(0, 1)], l.l[(1, 0)]);
        let ev = l.l.symmetric_eigenvalues();
        assert_relative_eq!(l.lambda_min, ev.min(), max_relative = 1e-12);
        // Off-diagonal nu gamma = 0.4.
        assert_relative_eq!(l.l[(0, 1)], 0.4);
    }

    #[test]
    fn infimum_over_theta2_is_at_zero() {
        // Section 4.3: "the smallest eigenvalues of L are found at theta_2 = 0".
        for payload in [0.0, 0.5, 1.0] {
            let e = paper(payload, 100.0).extremes_over_grid(37).unwrap();
            assert_eq!(e.theta2_at_lambda_min, 0.0);
            assert_eq!(e.lambda_min, e.lambda_min_at_zero);
        }
    }

    #[test]
    fn ultimate_bounds() {
        let an = paper(0.0, 200.0);
        let e = an.extremes_over_grid(19).unwrap();
        let b = UltimateBounds::new(&e, an.update(), 1.0, 0.0)
            .unwrap()
            .unwrap();
        // R = [0.8, 1.2], D = 0.8 for ||w|| = 1, d_max = 0.
        assert_relative_eq!(b.r, Vector2::new(0.8, 1.2), epsilon = 1e-15);
        assert_relative_eq!(b.d, 0.8, epsilon = 1e-15);
        // delta_Z is the positive root of s_d (eq. 44): -L x^2 + ||R|| x + D = 0.
        let x = b.delta_z;
        assert!((-b.l_min * x * x + b.r.norm() * x + b.d).abs() < 1e-12);
        assert_relative_eq!(b.z_b, x / (e.p1_min * 0.2).sqrt(), max_relative = 1e-15);
        // No bound where eq. (42) fails.
        let bad = paper(0.0, 50.0).extremes_over_grid(3).unwrap();
        assert!(UltimateBounds::new(&bad, an.update(), 1.0, 0.0)
            .unwrap()
            .is_none());
        assert!(UltimateBounds::new(&e, an.update(), -1.0, 0.0).is_err());
    }

    #[test]
    fn bad_inputs_name_the_argument() {
        let msg = |r: Result<StabilityAnalysis>| r.unwrap_err().to_string();
        assert!(msg(StabilityAnalysis::paper(-0.1, 50.0)).starts_with("payload:"));
        assert!(msg(StabilityAnalysis::paper(0.0, 0.0)).starts_with("frequency_hz:"));
        assert!(msg(StabilityAnalysis::paper(0.0, f64::NAN)).starts_with("frequency_hz:"));
        let mut p = crate::plant::FlexibleJointParams::paper(0.0);
        p.stiffness = Vector2::new(4.0, 5.0);
        let arm = FlexibleJointArm::new(p).unwrap();
        let ones = Vector6::repeat(1.0);
        let r = StabilityAnalysis::new(
            arm,
            StiffnessCase::Identical,
            ones,
            50.0,
            WeightUpdate::PAPER,
        );
        assert!(msg(r).starts_with("stiffness:"));
        let r = StabilityAnalysis::new(
            arm,
            StiffnessCase::Differing,
            -ones,
            50.0,
            WeightUpdate::PAPER,
        );
        assert!(msg(r).starts_with("gains:"));
        assert!(WeightUpdate::new(0.0, 1.0, 0.1)
            .unwrap_err()
            .to_string()
            .starts_with("gamma:"));
        assert!(StiffnessCase::parse("same").is_err());
        // Far too low a frequency: a_k underflows, reported against frequency_hz.
        let e = paper(0.0, 1e-3).discretize(0.0).unwrap_err().to_string();
        assert!(e.starts_with("frequency_hz:"), "{e}");
        assert!(paper(0.0, 50.0).discretize(f64::INFINITY).is_err());
    }
}
