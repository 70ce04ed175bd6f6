//! Robust modifications of the weight update: what keeps the weights bounded when the error
//! `zeta` carries noise that the network cannot learn (encoder quantisation, filtered
//! velocities), so that learning lasts.
//!
//! Every modification changes the integrand of eq. (12), `f = gamma (phi zeta - nu w)`, on the
//! active cells (or, for projection, the weights after the step), and [`super::Learner`]
//! applies it for every update rule, the delta rule (36) included (`w <- w + f`). The error
//! norm is the Euclidean norm of the whole error vector `zeta` (all outputs, learning or not):
//! the Lyapunov function of the closed loop (eqs. 21-22, 60) is a quadratic form in the whole
//! error, so the regions where its derivative is guaranteed negative, which deadzone and
//! e-modification rely on, are stated in that norm.
//! The normalised rates take their own norms: [`Modification::ErrorNormalized`] that whole
//! norm, [`Modification::LearningErrorNormalized`] the norm over the outputs that learn,
//! [`Modification::OutputErrorNormalized`] each output's own error.

use crate::error::{Error, Result};

/// The named robust modification.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Modification {
    /// Sigma-modification, eq. (36) / (12): leakage `-nu w` on the active cells
    /// (Ioannou and Kokotovic, 1984). Bounded weights at the cost of a bias toward zero:
    /// a cell that stays active settles at `w = phi zeta / nu`. It is the law every other
    /// modification starts from, so in a composition it adds nothing (the empty set).
    Sigma,
    /// e-modification: leakage scaled by the error, `-nu ||zeta|| w` (Narendra and
    /// Annaswamy, 1987), so the leakage fades as the tracking error does.
    EMod,
    /// Deadzone: no update while `||zeta|| < deadzone` (Peterson and Narendra, 1982);
    /// outside it the sigma law (leakage `-nu w`, none with `nu = 0`).
    Deadzone,
    /// Projection onto the box `|w| <= w_max`, weight by weight, after the step: `w <-
    /// clamp(w + step, -w_max, w_max)`. In discrete time the Euclidean projection onto a convex
    /// set is continuous (1-Lipschitz) in the update and never moves a weight farther from any
    /// point of the box, which is the property the Lyapunov argument of the continuous-time
    /// projection operator uses (Ioannou and Sun, 1996, section 8.5). Leakage `-nu w` as sigma
    /// (none with `nu = 0`).
    Projection,
    /// Weight smoothing (Macnab, Neural Computing and Applications, 2019): the differences
    /// between neighbouring active weights are penalised instead of the weights themselves
    /// (see [`super::smoothing`] for the neighbours and the derivation), with gain
    /// `smoothing`; leakage `-nu w` as sigma on top (none with `nu = 0`).
    Smoothing,
    /// Output smoothing along the trajectory: the change of the network output between
    /// consecutive samples, `J_k = 1/2 ||phi_k^T w - phi_{k-1}^T w||^2`, is penalised with gain
    /// `smoothing`: `dw/dt = gamma (phi zeta - nu w - s (phi_k - phi_{k-1}) (y_k - y_{k-1}))`,
    /// `y` computed with the current weights. Only the cells that a layer left or entered
    /// between the two samples move, in opposite directions, so the output at both samples
    /// moves toward their mean and roughness finer than the distance the input travels in
    /// one period (what measurement noise on the inputs teaches) is removed, whichever input
    /// it lies along. Leakage `-nu w` as sigma on top (none with `nu = 0`).
    OutputSmoothing,
    /// Normalised step (NLMS; Widrow and Hoff's normalised LMS, Haykin, *Adaptive Filter
    /// Theory*, ch. 7): the rate of the whole integrand at sample `k` is
    /// `gamma_k = gamma / (epsilon + ||phi_k||^2)`, `||phi_k||^2 = c^2 sum p_i^2` over the
    /// distinct active cells (`p_i` layers on cell `i`). For a CMAC `||phi_k||^2` is `m c^2`
    /// but for collisions, so it sets the step per update by the network's geometry
    /// (`gamma` becomes the fraction of the output error corrected per update), not by the
    /// plant. Its stability argument is LMS's: `0 < gamma < 2` keeps the a-posteriori output
    /// error below the a-priori one for a static target.
    Normalized,
    /// Error-normalised rate: `gamma_k = gamma / (epsilon + ||zeta_k||)` on the whole
    /// integrand (the bounded-step, sign-like law of normalised gradient methods; Ioannou and
    /// Sun, 1996, section 4.3 normalise by the signal size for the same reason). The step of
    /// the error term is at most `gamma ||phi_k||` whatever the plant's error scale, so a
    /// large error cannot blow the weights up in one trial, while near convergence
    /// (`||zeta|| << epsilon`) it is the delta rule with rate `gamma / epsilon`. Stability:
    /// `gamma_k` lies in `(0, gamma / epsilon]`, so every bound of the law with a constant
    /// rate at most `gamma / epsilon` holds, and with [`Modification::Projection`] the weights
    /// are bounded by construction.
    ErrorNormalized,
    /// Credit-assigned CMAC (Su, Tao and Hung, "Credit assigned CMAC and its application to
    /// online learning robust controllers", IEEE Trans. SMC-B 33(2), 2003): each active cell's
    /// share of the correction is set by how often it has been updated, `f_i`: its integrand is
    /// scaled by `m (f_i + 1)^-1 / sum_l (f_(c_l) + 1)^-1` (the sum over the m layers, so the
    /// shares average one and the output moves as with the plain rule), and `f_i` counts the
    /// updates of cell `i`. Cells that have learned little take most of the correction, so
    /// what a well-trained cell holds is disturbed less. The counts are learner state (kept in
    /// checkpoints).
    Credit,
    /// Anti-windup by conditional learning (the conditional integration of a PI controller
    /// with a saturating actuator: Astrom and Hagglund, *Advanced PID Control*, 2006,
    /// section 3.5; for adaptive laws, Karason and Annaswamy, "Adaptive control in the
    /// presence of input constraints", IEEE Trans. AC 39(11), 1994): output `j`'s update is
    /// suspended at sample `k` while the torque it drives is saturated and the update would
    /// drive that torque further into the saturation. No parameter.
    ///
    /// Why: the Lyapunov difference of eqs. (32)-(35) that gives eq. (36) assumes the network's
    /// term reaches the plant, `z_{k+1} = a_k z_k + b_k u_k + ...` (eqs. 23-26). Past `+-u_max`
    /// it does not: the applied torque stays at the limit whatever `u_k`, so the error cannot
    /// respond to the weights, and the error term `gamma phi zeta` of eq. (36) / (12)
    /// integrates toward the weight bound in the direction that deepens the saturation (the
    /// windup of an integrator behind a saturating actuator). Which direction that is: the
    /// network holds `mu_k = -phi_k w` (eq. 30), the error term moves output `j` by
    /// `gamma_k ||phi_k||^2 zeta_j`, and the commanded torque rises with every network term
    /// (`du/du_k = I`, `du/dmu_2k = G_3`, `du/dmu_1k = I + G_3 G_2`, eqs. 56-58 / 74-76; `du/du_k
    /// = I` for the rigid arm, eq. 20), so the update lowers the torque by a positive multiple
    /// of `zeta_j`. With `s_j` the sign of the saturation of output `j`'s torque (`+1` at
    /// `+u_max`, `-1` at `-u_max`, `0` inside), output `j` is suspended when `s_j zeta_j < 0`;
    /// the update that unwinds the saturation (`s_j zeta_j > 0`) runs, as does every update
    /// while the torque is inside its limits, so the law and every bound of the others hold
    /// wherever the plant sees the network's output. The signs come from the caller
    /// ([`super::Learner::update_saturated`]; the multirate controller gives the torque
    /// before saturation at each network sample).
    AntiWindup,
    /// Error-normalised rate over the learning outputs: `gamma_k = gamma / (epsilon +
    /// ||zeta_k||_L)`, `||zeta_k||_L` the Euclidean norm of the outputs that learn (the
    /// caller's `learn` mask; anti-windup's suspensions do not change it), on the whole
    /// integrand. [`Modification::ErrorNormalized`] divides by the norm of all of `zeta`, the
    /// outputs that do not learn included (in the `learning` and `robust` variants of the
    /// flexible arm, mu_1k and mu_2k: four of the six), so an error the network is not asked
    /// to remove slows the outputs that learn; this takes only the error they remove. It
    /// modifies the rate of eq. (36) / (12) as [`Modification::ErrorNormalized`] does (the
    /// normalised gradient laws of Ioannou and Sun, 1996, section 4.3, normalise by the
    /// signal the estimator acts on); with every output learning the two are the same law.
    /// Stability: `gamma_k` lies in `(0, gamma / epsilon]`, so every bound of the law with a
    /// constant rate at most `gamma / epsilon` holds, and the step of a learning output's error
    /// term is at most `gamma ||phi_k||`.
    LearningErrorNormalized,
    /// Error-normalised rate per output: output `j`'s integrand at sample `k` has the rate
    /// `gamma_(k,j) = gamma / (epsilon + |zeta_(k,j)|)` (eq. 36 / 12 with a diagonal rate
    /// matrix `Gamma_k = diag(gamma_(k,j))` in place of the scalar `gamma`; the normalised
    /// gradient law of Ioannou and Sun, 1996, section 4.3, applied to each output's own
    /// estimation error, as the sign-error LMS it tends to for large errors: Haykin,
    /// *Adaptive Filter Theory*, the sign-error algorithm). Each output's error term moves its
    /// weights by at most `gamma ||phi_k||`, whatever the scale of that output's error and of
    /// the others', so a joint with a large error (a slow frictional lag) and one with a small
    /// error learn at rates set by the network, not by each other. Stability: every
    /// `gamma_(k,j)` lies in `(0, gamma / epsilon]`; the columns are separate, so output by
    /// output it is a scalar-rate law, but a rate varying per output and per sample is not the
    /// constant-rate Lyapunov argument of eqs. (32)-(36), so no bound of its own is claimed;
    /// with [`Modification::Projection`] the weights are bounded by construction.
    OutputErrorNormalized,
}

impl Modification {
    /// Every modification, in order.
    pub const ALL: [Modification; 12] = [
        Modification::Sigma,
        Modification::EMod,
        Modification::Deadzone,
        Modification::Projection,
        Modification::Smoothing,
        Modification::OutputSmoothing,
        Modification::Normalized,
        Modification::ErrorNormalized,
        Modification::Credit,
        Modification::AntiWindup,
        Modification::LearningErrorNormalized,
        Modification::OutputErrorNormalized,
    ];

    /// The name: `sigma`, `e_mod`, `deadzone`, `projection`, `smoothing`, `output_smoothing`,
    /// `normalized`, `error_normalized`, `credit`, `anti_windup`, `learning_error_normalized`,
    /// `output_error_normalized`.
    pub fn name(self) -> &'static str {
        match self {
            Modification::Sigma => "sigma",
            Modification::EMod => "e_mod",
            Modification::Deadzone => "deadzone",
            Modification::Projection => "projection",
            Modification::Smoothing => "smoothing",
            Modification::OutputSmoothing => "output_smoothing",
            Modification::Normalized => "normalized",
            Modification::ErrorNormalized => "error_normalized",
            Modification::Credit => "credit",
            Modification::AntiWindup => "anti_windup",
            Modification::LearningErrorNormalized => "learning_error_normalized",
            Modification::OutputErrorNormalized => "output_error_normalized",
        }
    }

    /// The parameter the modification needs (`> 0`), besides the leakage `nu`.
    pub fn parameter(self) -> Option<&'static str> {
        match self {
            Modification::Sigma
            | Modification::EMod
            | Modification::Credit
            | Modification::AntiWindup => None,
            Modification::Deadzone => Some("deadzone"),
            Modification::Projection => Some("w_max"),
            Modification::Smoothing | Modification::OutputSmoothing => Some("smoothing"),
            Modification::Normalized
            | Modification::ErrorNormalized
            | Modification::LearningErrorNormalized
            | Modification::OutputErrorNormalized => Some("epsilon"),
        }
    }

    /// The modification named `name` (case-insensitive; `-` and `_` alike).
    pub fn from_name(name: &str) -> Result<Modification> {
        super::named(
            "robust",
            name,
            &Modification::ALL,
            Modification::name,
            &[
                ("emod", "e_mod"),
                ("nlms", "normalized"),
                ("normalised", "normalized"),
                ("error_normalised", "error_normalized"),
                ("antiwindup", "anti_windup"),
                ("learning_error_normalised", "learning_error_normalized"),
                ("output_error_normalised", "output_error_normalized"),
            ],
        )
    }

    /// The modification's bit in a [`Robust`] set (sigma: none, the empty set).
    fn bit(self) -> u16 {
        match self {
            Modification::Sigma => 0,
            m => 1 << (m as u16),
        }
    }
}

/// The separator of composed names (`"output_smoothing+projection"`).
pub const SEPARATOR: char = '+';

/// Whether the composition named `names` uses `epsilon` (an unknown name: no; the parse that
/// follows reports it).
pub fn uses_epsilon(names: &str) -> bool {
    names
        .split(SEPARATOR)
        .any(|n| Modification::from_name(n).is_ok_and(|m| m.parameter() == Some("epsilon")))
}

/// A set of robust modifications with their parameters. Every parameter must be finite and
/// `>= 0`, each chosen modification's `> 0`; only the chosen modifications' parameters are
/// used. Modifications compose: each acts on its own part of the update (the leakage, the
/// rate, a gradient term, the switch-off, the projection after the step), in one order for
/// every rule ([`super::Learner`]). Two that set the same part are refused: smoothing and
/// output smoothing (one gain), the two normalised rates (one `epsilon`).
#[derive(Clone, Copy, PartialEq)]
pub struct Robust {
    /// The modifications, one bit each ([`Modification::bit`]); empty: sigma.
    set: u16,
    /// Deadzone threshold on `||zeta||` (used by [`Modification::Deadzone`]).
    pub deadzone: f64,
    /// Weight bound (used by [`Modification::Projection`]).
    pub w_max: f64,
    /// Smoothing gain (used by [`Modification::Smoothing`], [`Modification::OutputSmoothing`]).
    pub smoothing: f64,
    /// The normalisation's floor (used by [`Modification::Normalized`],
    /// [`Modification::ErrorNormalized`]).
    pub epsilon: f64,
}

impl std::fmt::Debug for Robust {
    /// One modification (or none) without `epsilon` prints as the single-modification struct
    /// always did (`Robust { modification: .., deadzone: .., w_max: .., smoothing: .. }`), so
    /// the fingerprints of checkpoints written before composition stay the same.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mods: Vec<Modification> = self.modifications().collect();
        let mut d = f.debug_struct("Robust");
        match mods[..] {
            [] if self.epsilon == 0.0 => d.field("modification", &Modification::Sigma),
            [m] if self.epsilon == 0.0 => d.field("modification", &m),
            _ => d.field("modifications", &mods),
        };
        d.field("deadzone", &self.deadzone)
            .field("w_max", &self.w_max)
            .field("smoothing", &self.smoothing);
        if !(mods.len() <= 1 && self.epsilon == 0.0) {
            d.field("epsilon", &self.epsilon);
        }
        d.finish()
    }
}

impl Default for Robust {
    fn default() -> Self {
        Robust::SIGMA
    }
}

impl Robust {
    /// Sigma-modification, the paper's eq. (36): today's behaviour, bit for bit.
    pub const SIGMA: Robust = Robust {
        set: 0,
        deadzone: 0.0,
        w_max: 0.0,
        smoothing: 0.0,
        epsilon: 0.0,
    };

    /// `modification` with its parameters, validated.
    pub fn new(
        modification: Modification,
        deadzone: f64,
        w_max: f64,
        smoothing: f64,
    ) -> Result<Self> {
        Robust::compose(&[modification], deadzone, w_max, smoothing, 0.0)
    }

    /// The composition of `modifications` (in any order; repeats and sigma add nothing) with
    /// their parameters, validated.
    pub fn compose(
        modifications: &[Modification],
        deadzone: f64,
        w_max: f64,
        smoothing: f64,
        epsilon: f64,
    ) -> Result<Self> {
        let r = Robust {
            set: modifications.iter().fold(0, |s, m| s | m.bit()),
            deadzone,
            w_max,
            smoothing,
            epsilon,
        };
        r.validate()?;
        Ok(r)
    }

    /// The composition named `names`: one name, or names joined by [`SEPARATOR`]
    /// (`"output_smoothing+projection"`), with their parameters, validated.
    pub fn from_names(
        names: &str,
        deadzone: f64,
        w_max: f64,
        smoothing: f64,
        epsilon: f64,
    ) -> Result<Self> {
        let mut mods = [Modification::Sigma; Modification::ALL.len()];
        let mut n = 0;
        for name in names.split(SEPARATOR) {
            if n == mods.len() {
                return Err(Error::invalid(
                    "robust",
                    format!("too many names in {names:?}"),
                ));
            }
            mods[n] = Modification::from_name(name)?;
            n += 1;
        }
        Robust::compose(&mods[..n], deadzone, w_max, smoothing, epsilon)
    }

    /// The modifications, in [`Modification::ALL`]'s order (none for sigma).
    pub fn modifications(&self) -> impl Iterator<Item = Modification> + '_ {
        Modification::ALL
            .into_iter()
            .filter(|&m| m.bit() != 0 && self.set & m.bit() != 0)
    }

    /// The names joined by [`SEPARATOR`] in [`Modification::ALL`]'s order (`"sigma"` for
    /// none): what [`Robust::from_names`] reads back.
    pub fn name(&self) -> String {
        let names: Vec<&str> = self.modifications().map(Modification::name).collect();
        if names.is_empty() {
            Modification::Sigma.name().to_string()
        } else {
            names.join(&SEPARATOR.to_string())
        }
    }

    /// Whether `m` is in the set (sigma: whether the set is empty).
    pub fn has(&self, m: Modification) -> bool {
        match m.bit() {
            0 => self.set == 0,
            bit => self.set & bit != 0,
        }
    }

    /// Checks the parameters and the composition; the error names the field.
    pub fn validate(&self) -> Result<()> {
        // Two modifications that share a parameter set the same part of the update (the two
        // smoothings one gain, the normalised rates one rate and one `epsilon`).
        let all = Modification::ALL;
        for (i, &a) in all.iter().enumerate() {
            for &b in &all[i + 1..] {
                let shared = a.parameter().is_some() && a.parameter() == b.parameter();
                if !(shared && self.has(a) && self.has(b)) {
                    continue;
                }
                return Err(Error::invalid(
                    "robust",
                    format!(
                        "{:?} and {:?} share their parameter and do not compose",
                        a.name(),
                        b.name()
                    ),
                ));
            }
        }
        for (name, v) in [
            ("deadzone", self.deadzone),
            ("w_max", self.w_max),
            ("smoothing", self.smoothing),
            ("epsilon", self.epsilon),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid(
                    name,
                    format!("must be finite and >= 0, got {v}"),
                ));
            }
            if let Some(m) = self.modifications().find(|m| m.parameter() == Some(name)) {
                if v <= 0.0 {
                    return Err(Error::invalid(
                        name,
                        format!("must be > 0 with robust = {:?}, got {v}", m.name()),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Whether this is plain sigma-modification (the fast path of the delta rule).
    pub fn is_sigma(&self) -> bool {
        self.set == 0
    }

    /// The leakage rate on the active weights at error norm `norm`: `nu ||zeta||` for
    /// e-modification, `nu` otherwise.
    pub fn leakage(&self, nu: f64, norm: f64) -> f64 {
        if self.has(Modification::EMod) {
            nu * norm
        } else {
            nu
        }
    }

    /// The rate of the integrand at a sample: `gamma` divided by the normalisation, if any
    /// (`phi2` = `||phi_k||^2`, `norm` = the error norm of [`Robust::rate_norm`]). With
    /// [`Modification::OutputErrorNormalized`] the rate is per output
    /// ([`Robust::output_rate`]) and this is `gamma`.
    pub fn rate(&self, gamma: f64, phi2: f64, norm: f64) -> f64 {
        if self.has(Modification::Normalized) {
            gamma / (self.epsilon + phi2)
        } else if self.has(Modification::ErrorNormalized)
            || self.has(Modification::LearningErrorNormalized)
        {
            gamma / (self.epsilon + norm)
        } else {
            gamma
        }
    }

    /// The error norm the rate is normalised by, from `zeta`, the caller's `learn` mask and
    /// `norm` = `||zeta||` (all outputs): the norm over the outputs that learn with
    /// [`Modification::LearningErrorNormalized`], else `norm`.
    pub fn rate_norm(&self, zeta: &[f64], learn: &[bool], norm: f64) -> f64 {
        if self.has(Modification::LearningErrorNormalized) {
            zeta.iter()
                .zip(learn)
                .filter(|(_, &on)| on)
                .map(|(z, _)| z * z)
                .sum::<f64>()
                .sqrt()
        } else {
            norm
        }
    }

    /// Whether the rate is per output ([`Modification::OutputErrorNormalized`]).
    pub fn per_output_rate(&self) -> bool {
        self.has(Modification::OutputErrorNormalized)
    }

    /// Output `j`'s rate with [`Modification::OutputErrorNormalized`] at its error `zeta_j`:
    /// `gamma / (epsilon + |zeta_j|)`.
    pub fn output_rate(&self, gamma: f64, zeta_j: f64) -> f64 {
        gamma / (self.epsilon + zeta_j.abs())
    }

    /// Whether the update is switched off at error norm `norm` (inside the deadzone).
    pub fn in_deadzone(&self, norm: f64) -> bool {
        self.has(Modification::Deadzone) && norm < self.deadzone
    }

    /// The projection bound, if any.
    pub fn bound(&self) -> Option<f64> {
        self.has(Modification::Projection).then_some(self.w_max)
    }

    /// The smoothing gain, if any.
    pub fn smoothing_gain(&self) -> Option<f64> {
        self.has(Modification::Smoothing).then_some(self.smoothing)
    }

    /// The output-smoothing gain, if any.
    pub fn output_smoothing_gain(&self) -> Option<f64> {
        self.has(Modification::OutputSmoothing)
            .then_some(self.smoothing)
    }

    /// Whether each cell's share is credit-assigned ([`Modification::Credit`]).
    pub fn credit(&self) -> bool {
        self.has(Modification::Credit)
    }

    /// Whether output `j`'s update is suspended ([`Modification::AntiWindup`]) when its
    /// torque's saturation has sign `saturation` (`+1`, `-1`, `0` inside the limits) and its
    /// error is `zeta`: the update would drive the torque further into the saturation,
    /// `saturation zeta < 0`.
    pub fn suspends(&self, saturation: f64, zeta: f64) -> bool {
        self.has(Modification::AntiWindup) && saturation * zeta < 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_bad_values_name_the_field() {
        for m in Modification::ALL {
            assert_eq!(Modification::from_name(m.name()).unwrap(), m);
        }
        assert_eq!(
            Modification::from_name("E-Mod").unwrap(),
            Modification::EMod
        );
        let e = Modification::from_name("leaky").unwrap_err().to_string();
        assert!(e.starts_with("robust:") && e.contains("smoothing"), "{e}");
        let cases = [
            (Modification::Deadzone, 0.0, 0.0, 0.0, "deadzone"),
            (Modification::Projection, 0.0, 0.0, 0.0, "w_max"),
            (Modification::Smoothing, 0.0, 0.0, 0.0, "smoothing"),
            (Modification::Sigma, -1.0, 0.0, 0.0, "deadzone"),
            (Modification::Sigma, 0.0, f64::NAN, 0.0, "w_max"),
            (Modification::EMod, 0.0, 0.0, f64::INFINITY, "smoothing"),
        ];
        for (m, d, w, s, field) in cases {
            match Robust::new(m, d, w, s) {
                Err(Error::InvalidArgument { name, .. }) => assert_eq!(name, field),
                other => panic!("{field}: {other:?}"),
            }
        }
        assert!(Robust::new(Modification::Projection, 0.0, 0.5, 0.0).is_ok());
    }

    #[test]
    fn each_modification_uses_its_own_parameter() {
        let r = Robust::new(Modification::EMod, 0.0, 0.0, 0.0).unwrap();
        assert_eq!(r.leakage(0.1, 3.0), 0.1 * 3.0);
        assert!(!r.in_deadzone(0.0));
        let d = Robust::new(Modification::Deadzone, 0.5, 0.0, 0.0).unwrap();
        assert!(d.in_deadzone(0.49) && !d.in_deadzone(0.5));
        assert_eq!(d.leakage(0.1, 3.0), 0.1);
        assert_eq!(Robust::SIGMA.bound(), None);
        assert!(Robust::SIGMA.is_sigma());
    }

    #[test]
    fn compositions_parse_name_and_refuse_shared_parameters() {
        let r = Robust::from_names("projection+output_smoothing", 0.0, 1.0, 2.0, 0.0).unwrap();
        assert!(r.has(Modification::Projection) && r.has(Modification::OutputSmoothing));
        assert!(!r.is_sigma() && !r.has(Modification::Sigma));
        assert_eq!(r.name(), "projection+output_smoothing");
        assert_eq!(r.bound(), Some(1.0));
        assert_eq!(r.output_smoothing_gain(), Some(2.0));
        assert_eq!(
            Robust::from_names("sigma+sigma", 0.0, 0.0, 0.0, 0.0).unwrap(),
            Robust::SIGMA
        );
        assert_eq!(Robust::SIGMA.name(), "sigma");
        let e = Robust::from_names("smoothing+output_smoothing", 0.0, 0.0, 1.0, 0.0);
        assert!(e.unwrap_err().to_string().contains("do not compose"));
        let e = Robust::from_names("projection+credit", 0.0, 0.0, 0.0, 0.0);
        assert!(e.unwrap_err().to_string().starts_with("w_max:"));
        let e = Robust::from_names("nlms", 0.0, 0.0, 0.0, 0.0);
        assert!(e.unwrap_err().to_string().starts_with("epsilon:"));
        let n = Robust::from_names("error_normalised", 0.0, 0.0, 0.0, 0.5).unwrap();
        assert_eq!(n.rate(1.0, 9.0, 1.5), 0.5);
        let n = Robust::from_names("normalized", 0.0, 0.0, 0.0, 0.5).unwrap();
        assert_eq!(n.rate(1.0, 1.5, 9.0), 0.5);
        assert_eq!(Robust::SIGMA.rate(0.3, 1.5, 9.0), 0.3);
    }

    #[test]
    fn the_normalised_rates_take_their_own_norms_and_refuse_each_other() {
        let names = [
            "normalized",
            "error_normalized",
            "learning_error_normalized",
            "output_error_normalized",
        ];
        for a in names {
            let r = Robust::from_names(a, 0.0, 0.0, 0.0, 0.0);
            assert!(r.unwrap_err().to_string().starts_with("epsilon:"), "{a}");
            for b in names.iter().filter(|&&b| b != a) {
                let e = Robust::from_names(&format!("{a}+{b}"), 0.0, 0.0, 0.0, 0.5);
                assert!(
                    e.unwrap_err().to_string().contains("do not compose"),
                    "{a} {b}"
                );
            }
        }
        let (z, learn) = ([3.0, -4.0, 12.0], [false, true, true]);
        let whole = Robust::from_names("error_normalised", 0.0, 0.0, 0.0, 0.5).unwrap();
        assert_eq!(whole.rate_norm(&z, &learn, 13.0), 13.0);
        let l = Robust::from_names("learning_error_normalised", 0.0, 0.0, 0.0, 0.5).unwrap();
        assert_eq!(l.rate_norm(&z, &learn, 13.0), (16.0f64 + 144.0).sqrt());
        assert_eq!(l.rate_norm(&z, &[false; 3], 13.0), 0.0);
        assert_eq!(l.rate(1.0, 9.0, 1.5), 0.5);
        assert!(!l.per_output_rate());
        let o = Robust::from_names("output_error_normalised", 0.0, 0.0, 0.0, 0.5).unwrap();
        assert!(o.per_output_rate());
        assert_eq!(o.rate(0.3, 1.5, 9.0), 0.3);
        assert_eq!(o.output_rate(1.0, -1.5), 0.5);
        assert_eq!(o.name(), "output_error_normalized");
    }

    #[test]
    fn one_modification_prints_as_before_composition() {
        // The derived Debug of the single-modification struct: what checkpoint fingerprints
        // (the configuration's Debug rendering) of earlier versions hold.
        let r = Robust::new(Modification::OutputSmoothing, 0.0, 0.0, 5.0).unwrap();
        assert_eq!(
            format!("{r:?}"),
            "Robust { modification: OutputSmoothing, deadzone: 0.0, w_max: 0.0, smoothing: 5.0 }"
        );
        assert_eq!(
            format!("{:?}", Robust::SIGMA),
            "Robust { modification: Sigma, deadzone: 0.0, w_max: 0.0, smoothing: 0.0 }"
        );
        let c = Robust::from_names("output_smoothing+projection", 0.0, 1.0, 5.0, 0.0).unwrap();
        assert_eq!(
            format!("{c:?}"),
            "Robust { modifications: [Projection, OutputSmoothing], deadzone: 0.0, w_max: 1.0, \
             smoothing: 5.0, epsilon: 0.0 }"
        );
    }
}
