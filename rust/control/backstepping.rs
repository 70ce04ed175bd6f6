//! Continuous-time (fast-rate) backstepping feedback: rigid arm, eq. (4), and flexible-joint
//! arm, eqs. (56)-(58) (case 1, identical stiffness) and eqs. (74)-(76) (case 2, differing
//! stiffness).
//!
//! The network terms `mu_k = [mu_1k, mu_2k, u_k]` (eq. 59) come from the CMAC at the slow
//! rate and are held between network samples; everything here runs at the fast rate and is
//! affine in `mu_k`.
//!
//! # Case 2: how `mu_2` and `z_3` follow (a decision; the paper gives only eqs. 74-76)
//!
//! Plant, eqs. (51)-(52): `M theta'' = C + K (phi - theta)`,
//! `J phi'' = -D + K (theta - phi) + u`. Eq. (74) makes `mu_1` a desired value for `K phi`,
//! so `z_2 = K phi - mu_1` (N m). We take `mu_2` as a desired value for `K phi'` (N m/s),
//! `z_3 = K phi' - mu_2`, and keep eqs. (57)-(58) otherwise unchanged:
//!
//! ```text
//! mu_1 = mu_1k + K theta  - G_1 z_1             (76)
//! mu_2 = mu_2k + K theta' - z_1 - G_2 z_2       (57, with K theta' for theta')
//! u    = u_k   - z_2      - G_3 z_3             (58)
//! ```
//!
//! Error dynamics (analogue of eqs. 53-55 and 59), with `R_1 = M (Lambda e_2 - theta_d'') + C`
//! and `R_2 = -D + K (theta - phi)`; row 1 substitutes `K phi = z_2 + mu_1` (eq. 75), row 2
//! `K phi' = z_3 + mu_2`, row 3 is `K^-1 J` times `z_3' = K phi'' - mu_2'` (K, J diagonal):
//!
//! ```text
//! M z_1'      = -G_1 z_1 + z_2        + R_1                    + mu_1k
//! z_2'        = -z_1 - G_2 z_2 + z_3  - (mu_1' - K theta')     + mu_2k
//! K^-1 J z_3' = -z_2 - G_3 z_3        + R_2 - K^-1 J mu_2'     + u_k
//! ```
//!
//! so eq. (59) holds with the same coupling matrix `calG = [[G,-I,0],[I,G,-I],[0,I,G]]` and
//! `calM = blockdiag(M, I, K^-1 J)`. `K^-1 J` is diagonal (both are), so `calM` is symmetric
//! positive definite, as section 3.4.2 needs. With `V = 1/2 zeta^T calM zeta` the coupling
//! contributes `z_1^T z_2 - z_2^T z_1 + z_2^T z_3 - z_3^T z_2 = 0`: the cross terms `-z_1`
//! (in `mu_2`) and `-z_2` (in `u`) still cancel, leaving `-z^T Gamma z` with `Gamma = diag(G)`,
//! eq. (61). The paper says only the top-left block of `calM` changes (to `M`); with this
//! choice the bottom-right block also becomes `K^-1 J` (the alternative, `z_3 = phi' - mu_2`,
//! keeps `J` but puts `K` into the off-diagonal blocks of `calG`).
//!
//! For `K = I` case 2 coincides with case 1 exactly. For `K = k I` it is not a pure rescaling
//! of case 1: with gains `(k G_1, G_2, G_3 / k)` and network terms
//! `(k mu_1k, k mu_2k - (k-1) z_1, u_k + (k-1) z_2)` it reproduces case 1's `u` with
//! `zeta' = (z_1, k z_2, k z_3)`; the unit coupling terms do not scale with `k`.

use crate::error::{require_all_finite, Error, Result};
use crate::trajectory::Desired;
use nalgebra::{Vector2, Vector6};

/// Checks that every entry of a 2-vector is finite and `> 0`, naming `name`.
fn require_all_positive(name: &'static str, v: &Vector2<f64>) -> Result<()> {
    match v.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
        None => Ok(()),
        Some(i) => Err(Error::invalid(
            name,
            format!("must be finite and > 0, got {} at index {i}", v[i]),
        )),
    }
}

/// Auxiliary (filtered) tracking error, eq. (2): `z = Lambda e_1 + e_2` with
/// `e_1 = theta - theta_d`, `e_2 = theta' - theta_d'`.
#[inline]
pub fn auxiliary_error(
    lambda: &Vector2<f64>,
    theta: &Vector2<f64>,
    theta_dot: &Vector2<f64>,
    desired: &Desired,
) -> Vector2<f64> {
    lambda.component_mul(&(theta - desired.theta)) + (theta_dot - desired.d1)
}

/// Gains of the flexible-joint backstepping design, eqs. (2), (56)-(58): `Lambda`, `G_1`,
/// `G_2`, `G_3`, each a diagonal stored as a 2-vector, each entry finite and `> 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BacksteppingGains {
    lambda: Vector2<f64>,
    g1: Vector2<f64>,
    g2: Vector2<f64>,
    g3: Vector2<f64>,
}

impl BacksteppingGains {
    /// The paper's gains: `Lambda = 1`, `G_1 = G_2 = G_3 = I` (section 4.3).
    pub fn paper() -> Self {
        let one = Vector2::new(1.0, 1.0);
        BacksteppingGains {
            lambda: one,
            g1: one,
            g2: one,
            g3: one,
        }
    }

    /// Gains with every diagonal entry finite and `> 0` (positive definite, as the Lyapunov
    /// analysis of eqs. (59)-(61) requires).
    pub fn new(
        lambda: Vector2<f64>,
        g1: Vector2<f64>,
        g2: Vector2<f64>,
        g3: Vector2<f64>,
    ) -> Result<Self> {
        require_all_positive("lambda", &lambda)?;
        require_all_positive("g1", &g1)?;
        require_all_positive("g2", &g2)?;
        require_all_positive("g3", &g3)?;
        Ok(BacksteppingGains { lambda, g1, g2, g3 })
    }

    /// `Lambda` of eq. (2) (1/s).
    pub fn lambda(&self) -> Vector2<f64> {
        self.lambda
    }

    /// `G_1` of eq. (56).
    pub fn g1(&self) -> Vector2<f64> {
        self.g1
    }

    /// `G_2` of eq. (57).
    pub fn g2(&self) -> Vector2<f64> {
        self.g2
    }

    /// `G_3` of eq. (58).
    pub fn g3(&self) -> Vector2<f64> {
        self.g3
    }
}

impl Default for BacksteppingGains {
    /// [`BacksteppingGains::paper`].
    fn default() -> Self {
        BacksteppingGains::paper()
    }
}

/// Known joint stiffnesses `K` (diagonal, N m/rad) for case 2: every entry finite and `> 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointStiffness(Vector2<f64>);

impl JointStiffness {
    /// Validates `k` (N m/rad): finite and `> 0` per joint.
    pub fn new(k: Vector2<f64>) -> Result<Self> {
        require_all_positive("stiffness", &k)?;
        Ok(JointStiffness(k))
    }

    /// The diagonal of `K` (N m/rad).
    pub fn get(&self) -> Vector2<f64> {
        self.0
    }
}

/// Which backstepping design (section 3.4) the flexible-joint feedback uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stiffness {
    /// Case 1 (section 3.4.1), identical joint stiffnesses: `mu_1` is a desired value for
    /// `phi`, eqs. (56)-(58). The law does not use `K`.
    Identical,
    /// Case 2 (section 3.4.2), differing (known) stiffnesses: `mu_1` is a desired value for
    /// `K phi`, eqs. (74)-(76); see the module docs for `mu_2` and `z_3`.
    Differing(JointStiffness),
}

impl Stiffness {
    /// Case 2 with stiffnesses `k` (N m/rad), validated by [`JointStiffness::new`].
    pub fn differing(k: Vector2<f64>) -> Result<Self> {
        Ok(Stiffness::Differing(JointStiffness::new(k)?))
    }
}

/// Measured (or estimated) flexible-joint state: link angles `theta`, rotor angles `phi`
/// (after gear reduction, rad) and their velocities (rad/s), e.g. encoder angles and filtered
/// velocities.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlexMeasurement {
    /// Link angles `theta` (rad).
    pub theta: Vector2<f64>,
    /// Link velocities `theta'` (rad/s).
    pub theta_dot: Vector2<f64>,
    /// Rotor angles `phi` after the gear reduction (rad).
    pub phi: Vector2<f64>,
    /// Rotor velocities `phi'` (rad/s).
    pub phi_dot: Vector2<f64>,
}

impl FlexMeasurement {
    /// A measurement with every entry finite (errors name the offending field).
    pub fn new(
        theta: Vector2<f64>,
        theta_dot: Vector2<f64>,
        phi: Vector2<f64>,
        phi_dot: Vector2<f64>,
    ) -> Result<Self> {
        require_all_finite("theta", theta.as_slice())?;
        require_all_finite("theta_dot", theta_dot.as_slice())?;
        require_all_finite("phi", phi.as_slice())?;
        require_all_finite("phi_dot", phi_dot.as_slice())?;
        Ok(FlexMeasurement {
            theta,
            theta_dot,
            phi,
            phi_dot,
        })
    }
}

/// The six network outputs `mu_k = [mu_1k, mu_2k, u_k]` of eq. (59), held between network
/// samples. Units follow the case: case 1 rad, rad/s, N m; case 2 N m, N m/s, N m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NetworkTerms {
    /// Network part of the first virtual control, eq. (56)/(76).
    pub mu1k: Vector2<f64>,
    /// Network part of the second virtual control, eq. (57).
    pub mu2k: Vector2<f64>,
    /// Network part of the torque, eq. (58).
    pub uk: Vector2<f64>,
}

impl NetworkTerms {
    /// All six outputs zero: plain backstepping, no network.
    pub fn zero() -> Self {
        let z = Vector2::zeros();
        NetworkTerms {
            mu1k: z,
            mu2k: z,
            uk: z,
        }
    }

    /// From the CMAC's six outputs in the order `[mu_1k(2), mu_2k(2), u_k(2)]`.
    pub fn from_vector(v: &Vector6<f64>) -> Self {
        NetworkTerms {
            mu1k: Vector2::new(v[0], v[1]),
            mu2k: Vector2::new(v[2], v[3]),
            uk: Vector2::new(v[4], v[5]),
        }
    }

    /// The six outputs in the order `[mu_1k(2), mu_2k(2), u_k(2)]`.
    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.mu1k[0],
            self.mu1k[1],
            self.mu2k[0],
            self.mu2k[1],
            self.uk[0],
            self.uk[1],
        )
    }
}

impl Default for NetworkTerms {
    /// [`NetworkTerms::zero`].
    fn default() -> Self {
        NetworkTerms::zero()
    }
}

/// Output of the flexible-joint feedback.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlexFeedback {
    /// Commanded torque `u`, eq. (58), before saturation (N m).
    pub u: Vector2<f64>,
    /// Backstepping errors `zeta = [z_1, z_2, z_3]` of eq. (59) (the signal the CMAC learns
    /// from), in the order `z_1(2), z_2(2), z_3(2)`.
    pub zeta: Vector6<f64>,
    /// First virtual control `mu_1`, eq. (56) or (76) with the network part.
    pub mu1: Vector2<f64>,
    /// Second virtual control `mu_2`, eq. (57).
    pub mu2: Vector2<f64>,
}

impl FlexFeedback {
    /// `z_1 = Lambda e_1 + e_2`, eq. (2).
    pub fn z1(&self) -> Vector2<f64> {
        Vector2::new(self.zeta[0], self.zeta[1])
    }

    /// `z_2 = phi - mu_1` (case 1) or `K phi - mu_1` (case 2, eq. 74).
    pub fn z2(&self) -> Vector2<f64> {
        Vector2::new(self.zeta[2], self.zeta[3])
    }

    /// `z_3 = phi' - mu_2` (case 1) or `K phi' - mu_2` (case 2).
    pub fn z3(&self) -> Vector2<f64> {
        Vector2::new(self.zeta[4], self.zeta[5])
    }
}

/// Flexible-joint backstepping feedback. With `z_1 = Lambda e_1 + e_2` (eq. 2):
///
/// Case 1, [`Stiffness::Identical`], eqs. (56)-(58):
/// `mu_1 = mu_1k + theta - G_1 z_1`, `z_2 = phi - mu_1`,
/// `mu_2 = mu_2k + theta' - z_1 - G_2 z_2`, `z_3 = phi' - mu_2`, `u = u_k - z_2 - G_3 z_3`.
///
/// Case 2, [`Stiffness::Differing`], eqs. (74)-(76): `mu_1 = mu_1k + K theta - G_1 z_1`,
/// `z_2 = K phi - mu_1`, `mu_2 = mu_2k + K theta' - z_1 - G_2 z_2`, `z_3 = K phi' - mu_2`,
/// `u = u_k - z_2 - G_3 z_3` (module docs: why).
///
/// In both cases `du/du_k = I`, `du/dmu_2k = G_3`, `du/dmu_1k = I + G_3 G_2`. Pure arithmetic,
/// no allocation; non-finite inputs give non-finite outputs (the simulator detects them).
#[inline]
pub fn flexible_feedback(
    gains: &BacksteppingGains,
    stiffness: &Stiffness,
    measured: &FlexMeasurement,
    desired: &Desired,
    mu_k: &NetworkTerms,
) -> FlexFeedback {
    let z1 = auxiliary_error(&gains.lambda, &measured.theta, &measured.theta_dot, desired);
    // Scale of the rotor-side quantities: 1 (case 1) or K (case 2).
    let k = match stiffness {
        Stiffness::Identical => Vector2::new(1.0, 1.0),
        Stiffness::Differing(k) => k.get(),
    };
    let mu1 = mu_k.mu1k + k.component_mul(&measured.theta) - gains.g1.component_mul(&z1);
    let z2 = k.component_mul(&measured.phi) - mu1;
    let mu2 = mu_k.mu2k + k.component_mul(&measured.theta_dot) - z1 - gains.g2.component_mul(&z2);
    let z3 = k.component_mul(&measured.phi_dot) - mu2;
    let u = mu_k.uk - z2 - gains.g3.component_mul(&z3);
    FlexFeedback {
        u,
        zeta: Vector6::new(z1[0], z1[1], z2[0], z2[1], z3[0], z3[1]),
        mu1,
        mu2,
    }
}

/// Gains of the rigid-arm feedback, eqs. (2) and (4): `Lambda` and `G`, diagonals stored as
/// 2-vectors, each entry finite and `> 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidGains {
    lambda: Vector2<f64>,
    g: Vector2<f64>,
}

impl RigidGains {
    /// `Lambda = 1`, `G = I`, the paper's unit gains.
    pub fn paper() -> Self {
        let one = Vector2::new(1.0, 1.0);
        RigidGains {
            lambda: one,
            g: one,
        }
    }

    /// Gains with every entry finite and `> 0`.
    pub fn new(lambda: Vector2<f64>, g: Vector2<f64>) -> Result<Self> {
        require_all_positive("lambda", &lambda)?;
        require_all_positive("g", &g)?;
        Ok(RigidGains { lambda, g })
    }

    /// `Lambda` of eq. (2) (1/s).
    pub fn lambda(&self) -> Vector2<f64> {
        self.lambda
    }

    /// `G` of eq. (4).
    pub fn g(&self) -> Vector2<f64> {
        self.g
    }
}

impl Default for RigidGains {
    /// [`RigidGains::paper`].
    fn default() -> Self {
        RigidGains::paper()
    }
}

/// Rigid-arm feedback, eq. (4) with the network output as a held term:
/// `u = u_k - G z`, `z = Lambda e_1 + e_2` (eq. 2). Returns `(u, z)`; `u` before saturation.
#[inline]
pub fn rigid_feedback(
    gains: &RigidGains,
    theta: &Vector2<f64>,
    theta_dot: &Vector2<f64>,
    desired: &Desired,
    uk: &Vector2<f64>,
) -> (Vector2<f64>, Vector2<f64>) {
    let z = auxiliary_error(&gains.lambda, theta, theta_dot, desired);
    (uk - gains.g.component_mul(&z), z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::Sinusoid;
    use approx::assert_relative_eq;

    fn v(a: f64, b: f64) -> Vector2<f64> {
        Vector2::new(a, b)
    }

    fn gains() -> BacksteppingGains {
        BacksteppingGains::new(v(1.5, 0.8), v(2.0, 0.5), v(1.2, 3.0), v(0.7, 1.1)).unwrap()
    }

    fn meas() -> FlexMeasurement {
        FlexMeasurement::new(v(0.3, -0.2), v(0.5, 0.1), v(0.35, -0.1), v(0.4, 0.3)).unwrap()
    }

    fn desired() -> Desired {
        let mut d = Desired::at_rest(v(0.25, -0.15));
        d.d1 = v(0.6, -0.05);
        // Higher derivatives must not enter the feedback.
        d.d2 = v(9.0, -7.0);
        d.d3 = v(3.0, 2.0);
        d.d4 = v(-5.0, 4.0);
        d
    }

    fn net() -> NetworkTerms {
        NetworkTerms {
            mu1k: v(0.01, -0.02),
            mu2k: v(0.03, 0.04),
            uk: v(0.1, -0.2),
        }
    }

    fn close(a: Vector2<f64>, b: Vector2<f64>, tol: f64) {
        assert!((a - b).amax() < tol, "{a:?} vs {b:?}");
    }

    #[test]
    fn case1_hand_computed() {
        // Joint 1: e1 = 0.05, e2 = -0.1, z1 = 1.5*0.05 - 0.1 = -0.025;
        // mu1 = 0.01 + 0.3 + 2*0.025 = 0.36; z2 = 0.35 - 0.36 = -0.01;
        // mu2 = 0.03 + 0.5 + 0.025 + 1.2*0.01 = 0.567; z3 = 0.4 - 0.567 = -0.167;
        // u = 0.1 + 0.01 + 0.7*0.167 = 0.2269.
        let f = flexible_feedback(&gains(), &Stiffness::Identical, &meas(), &desired(), &net());
        close(f.z1(), v(-0.025, 0.11), 1e-15);
        close(f.mu1, v(0.36, -0.275), 1e-15);
        close(f.z2(), v(-0.01, 0.175), 1e-15);
        close(f.mu2, v(0.567, -0.495), 1e-15);
        close(f.z3(), v(-0.167, 0.795), 1e-15);
        close(f.u, v(0.2269, -1.2495), 1e-15);
    }

    #[test]
    fn case2_hand_computed() {
        // K = diag(4, 2.5). Joint 1: z1 = -0.025; mu1 = 0.01 + 4*0.3 + 0.05 = 1.26;
        // z2 = 4*0.35 - 1.26 = 0.14; mu2 = 0.03 + 4*0.5 + 0.025 - 1.2*0.14 = 1.887;
        // z3 = 4*0.4 - 1.887 = -0.287; u = 0.1 - 0.14 + 0.7*0.287 = 0.1609.
        let k = Stiffness::differing(v(4.0, 2.5)).unwrap();
        let f = flexible_feedback(&gains(), &k, &meas(), &desired(), &net());
        close(f.z1(), v(-0.025, 0.11), 1e-15);
        close(f.mu1, v(1.26, -0.575), 1e-14);
        close(f.z2(), v(0.14, 0.325), 1e-14);
        close(f.mu2, v(1.887, -0.795), 1e-14);
        close(f.z3(), v(-0.287, 1.545), 1e-14);
        close(f.u, v(0.1609, -2.2245), 1e-14);
    }

    #[test]
    fn zero_errors_on_the_trajectory() {
        // mu_k = 0, theta = theta_d, theta' = theta_d', phi = theta, phi' = theta':
        // z1 = 0, mu1 = theta, z2 = 0, mu2 = theta', z3 = 0, u = 0 (both cases; in case 2
        // mu1 = K theta, mu2 = K theta').
        let traj = Sinusoid::paper();
        for &t in &[0.0, 3.1, 7.7, 15.0] {
            let d = traj.sample(t);
            let m = FlexMeasurement {
                theta: d.theta,
                theta_dot: d.d1,
                phi: d.theta,
                phi_dot: d.d1,
            };
            for case in [
                Stiffness::Identical,
                Stiffness::differing(v(4.0, 2.5)).unwrap(),
            ] {
                let f = flexible_feedback(&gains(), &case, &m, &d, &NetworkTerms::zero());
                assert!(f.zeta.amax() < 1e-15, "{:?}", f.zeta);
                assert!(f.u.amax() < 1e-15);
                let k = match case {
                    Stiffness::Identical => v(1.0, 1.0),
                    Stiffness::Differing(k) => k.get(),
                };
                close(f.mu1, k.component_mul(&d.theta), 1e-15);
                close(f.mu2, k.component_mul(&d.d1), 1e-15);
            }
        }
    }

    #[test]
    fn affine_in_network_terms() {
        // Derived: dz2/dmu1k = -I, dz3/dmu1k = -G2, dz3/dmu2k = -I, so
        // du/duk = I, du/dmu2k = G3, du/dmu1k = I + G3 G2 (both cases).
        let g = gains();
        for case in [
            Stiffness::Identical,
            Stiffness::differing(v(4.0, 2.5)).unwrap(),
        ] {
            let f0 = flexible_feedback(&g, &case, &meas(), &desired(), &NetworkTerms::zero());
            let fk = flexible_feedback(&g, &case, &meas(), &desired(), &net());
            let n = net();
            let predicted = f0.u
                + n.uk
                + g.g3.component_mul(&n.mu2k)
                + (v(1.0, 1.0) + g.g3.component_mul(&g.g2)).component_mul(&n.mu1k);
            close(fk.u, predicted, 1e-14);
            close(fk.z2(), f0.z2() - n.mu1k, 1e-14);
            close(
                fk.z3(),
                f0.z3() - g.g2.component_mul(&n.mu1k) - n.mu2k,
                1e-14,
            );
            assert_eq!(fk.z1(), f0.z1());
            // Unit perturbations, column by column: the Jacobian du/dmu_k is diagonal.
            for j in 0..6 {
                let mut e = Vector6::zeros();
                e[j] = 1.0;
                let fj = flexible_feedback(
                    &g,
                    &case,
                    &meas(),
                    &desired(),
                    &NetworkTerms::from_vector(&e),
                );
                let du = fj.u - f0.u;
                let joint = j % 2;
                let expected = match j / 2 {
                    0 => 1.0 + g.g3[joint] * g.g2[joint],
                    1 => g.g3[joint],
                    _ => 1.0,
                };
                assert_relative_eq!(du[joint], expected, epsilon = 1e-13);
                assert!(du[1 - joint].abs() < 1e-13);
            }
        }
    }

    #[test]
    fn case2_with_unit_stiffness_is_case1() {
        let g = gains();
        let a = flexible_feedback(&g, &Stiffness::Identical, &meas(), &desired(), &net());
        let b = flexible_feedback(
            &g,
            &Stiffness::differing(v(1.0, 1.0)).unwrap(),
            &meas(),
            &desired(),
            &net(),
        );
        assert_eq!(a, b);
    }

    #[test]
    fn case2_with_scalar_stiffness_is_scaled_case1() {
        // Module docs: case 2 with K = k I, gains (k G1, G2, G3/k) and network terms
        // (k mu1k, k mu2k - (k-1) z1, uk + (k-1) z2) gives case 1's u, zeta' = (z1, k z2, k z3),
        // mu1' = k mu1, mu2' = k mu2.
        let g = gains();
        let n = net();
        let c1 = flexible_feedback(&g, &Stiffness::Identical, &meas(), &desired(), &n);
        for k in [4.0, 0.3, 2.5] {
            let g2 = BacksteppingGains::new(g.lambda(), g.g1() * k, g.g2(), g.g3() / k).unwrap();
            let n2 = NetworkTerms {
                mu1k: n.mu1k * k,
                mu2k: n.mu2k * k - c1.z1() * (k - 1.0),
                uk: n.uk + c1.z2() * (k - 1.0),
            };
            let c2 = flexible_feedback(
                &g2,
                &Stiffness::differing(v(k, k)).unwrap(),
                &meas(),
                &desired(),
                &n2,
            );
            close(c2.u, c1.u, 1e-13);
            close(c2.z1(), c1.z1(), 1e-15);
            close(c2.z2(), c1.z2() * k, 1e-13);
            close(c2.z3(), c1.z3() * k, 1e-13);
            close(c2.mu1, c1.mu1 * k, 1e-13);
            close(c2.mu2, c1.mu2 * k, 1e-13);
            // And it is NOT the plain case-1 law with K: the coupling terms do not scale.
            let plain = flexible_feedback(
                &g,
                &Stiffness::differing(v(k, k)).unwrap(),
                &meas(),
                &desired(),
                &n,
            );
            assert!((plain.u - c1.u).amax() > 1e-3);
        }
    }

    /// A smooth arbitrary state path `[theta, theta', theta'', phi, phi']` at time `t`.
    fn path(t: f64) -> [Vector2<f64>; 5] {
        let theta = v(0.3 * (1.3 * t).sin(), -0.2 * (0.7 * t).cos());
        let theta_dot = v(0.39 * (1.3 * t).cos(), 0.14 * (0.7 * t).sin());
        let theta_ddot = v(-0.507 * (1.3 * t).sin(), 0.098 * (0.7 * t).cos());
        let phi = theta + v(0.05 * (2.1 * t).sin(), 0.02 * (3.0 * t).cos());
        let phi_dot = theta_dot + v(0.105 * (2.1 * t).cos(), -0.06 * (3.0 * t).sin());
        [theta, theta_dot, theta_ddot, phi, phi_dot]
    }

    #[test]
    fn error_dynamics_rows_1_and_2() {
        // Along any path, with C := M theta'' - K (phi - theta) so that eq. (51) holds and
        // R_1 = M (Lambda e_2 - theta_d'') + C, rows 1-2 of eq. (59) must hold:
        //   case 1: K^-1 M z1' = -G1 z1 + z2 + K^-1 R_1 + mu1k          (53 with 56)
        //   case 2:      M z1' = -G1 z1 + z2 +      R_1 + mu1k          (75 with 76)
        //   both:          z2' = -z1 - G2 z2 + z3 - (mu1' - S theta') + mu2k
        // with S = I (case 1, here with K = 4 I) or S = K (case 2). Derivatives of z1, z2, mu1 by central differences.
        let g = gains();
        let n = net();
        let mass = nalgebra::Matrix2::new(0.22, 0.023, 0.023, 0.012);
        let traj = Sinusoid::new(v(0.4, 0.2), v(7.0, 5.0), v(0.3, -0.6)).unwrap();
        let cases = [
            (Stiffness::Identical, v(4.0, 4.0), true),
            (
                Stiffness::differing(v(4.0, 2.5)).unwrap(),
                v(4.0, 2.5),
                false,
            ),
        ];
        for (case, k, scaled) in cases {
            let fb = |t: f64| {
                let [th, thd, _, ph, phd] = path(t);
                let m = FlexMeasurement {
                    theta: th,
                    theta_dot: thd,
                    phi: ph,
                    phi_dot: phd,
                };
                flexible_feedback(&g, &case, &m, &traj.sample(t), &n)
            };
            let h = 1e-5;
            for &t in &[0.0, 0.9, 2.4, 5.1] {
                let (f, fm, fp) = (fb(t), fb(t - h), fb(t + h));
                let z1_dot = (fp.z1() - fm.z1()) / (2.0 * h);
                let z2_dot = (fp.z2() - fm.z2()) / (2.0 * h);
                let mu1_dot = (fp.mu1 - fm.mu1) / (2.0 * h);
                let [th, thd, thdd, ph, _] = path(t);
                let d = traj.sample(t);
                let c = mass * thdd - k.component_mul(&(ph - th));
                let e2 = thd - d.d1;
                let r1 = mass * (g.lambda().component_mul(&e2) - d.d2) + c;
                let kinv = k.map(|x| 1.0 / x);
                // mu_1 is a desired phi (case 1) or K phi (case 2).
                let rotor_scale = if scaled { v(1.0, 1.0) } else { k };
                let (lhs1, r1) = if scaled {
                    (
                        kinv.component_mul(&(mass * z1_dot)),
                        kinv.component_mul(&r1),
                    )
                } else {
                    (mass * z1_dot, r1)
                };
                let rhs1 = -g.g1().component_mul(&f.z1()) + f.z2() + r1 + n.mu1k;
                close(lhs1, rhs1, 1e-8);
                let rhs2 = -f.z1() - g.g2().component_mul(&f.z2()) + f.z3()
                    - (mu1_dot - rotor_scale.component_mul(&thd))
                    + n.mu2k;
                close(z2_dot, rhs2, 1e-8);
            }
        }
    }

    #[test]
    fn rigid_hand_computed() {
        // z = Lambda e1 + e2 = (-0.025, 0.11); u = uk - G z with G = (2, 0.5), uk = (0.1, -0.2).
        let g = RigidGains::new(v(1.5, 0.8), v(2.0, 0.5)).unwrap();
        let (u, z) = rigid_feedback(&g, &v(0.3, -0.2), &v(0.5, 0.1), &desired(), &v(0.1, -0.2));
        close(z, v(-0.025, 0.11), 1e-15);
        close(u, v(0.15, -0.255), 1e-15);
        let (u0, z0) = rigid_feedback(
            &RigidGains::paper(),
            &v(0.25, -0.15),
            &v(0.6, -0.05),
            &desired(),
            &Vector2::zeros(),
        );
        assert_eq!((u0, z0), (Vector2::zeros(), Vector2::zeros()));
    }

    #[test]
    fn network_terms_round_trip() {
        let x = Vector6::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0);
        let n = NetworkTerms::from_vector(&x);
        assert_eq!(n.mu1k, v(1.0, 2.0));
        assert_eq!(n.mu2k, v(3.0, 4.0));
        assert_eq!(n.uk, v(5.0, 6.0));
        assert_eq!(n.to_vector(), x);
    }

    #[test]
    fn rejects_bad_arguments() {
        let one = v(1.0, 1.0);
        let e = BacksteppingGains::new(one, one, v(1.0, 0.0), one).unwrap_err();
        assert_eq!(
            e.to_string(),
            "g2: must be finite and > 0, got 0 at index 1"
        );
        assert!(BacksteppingGains::new(v(-1.0, 1.0), one, one, one).is_err());
        assert!(BacksteppingGains::new(one, one, one, v(f64::NAN, 1.0)).is_err());
        assert!(BacksteppingGains::new(one, v(f64::INFINITY, 1.0), one, one).is_err());
        assert!(RigidGains::new(one, v(0.0, 1.0)).is_err());
        assert!(Stiffness::differing(v(4.0, -4.0))
            .unwrap_err()
            .to_string()
            .starts_with("stiffness:"));
        let e = FlexMeasurement::new(one, one, v(0.0, f64::NAN), one).unwrap_err();
        assert!(e.to_string().starts_with("phi: must be finite"));
        assert_eq!(BacksteppingGains::default(), BacksteppingGains::paper());
        assert_eq!(BacksteppingGains::paper().g3(), one);
    }
}
