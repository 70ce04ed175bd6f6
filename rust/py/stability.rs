//! Python wrappers of the stability analysis (`crate::stability`): eqs. (24), (27), (41)-(50).
//! Conversion and error mapping only; `neuroadaptive.stability` is the public Python API.

use super::plant::PyFlexibleJointArm;
use crate::error::Error;
use crate::stability::{
    Discretization, Extremes, LyapunovMatrix, StabilityAnalysis, StiffnessCase, UltimateBounds,
    WeightUpdate, DEFAULT_THETA2_POINTS,
};
use nalgebra::{Matrix2, Matrix6, Vector6};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The diagonal of `Gamma`: `None` (unit gains), one number for all six, or six numbers.
fn gains(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Vector6<f64>> {
    let Some(obj) = obj else {
        return Ok(Vector6::repeat(1.0));
    };
    if let Ok(v) = obj.extract::<f64>() {
        return Ok(Vector6::repeat(v));
    }
    let v: Vec<f64> = obj.extract().map_err(|_| {
        Error::invalid("gains", "must be one number or six (the diagonal of Gamma)")
    })?;
    if v.len() != 6 {
        let msg = format!(
            "must have 6 entries (the diagonal of Gamma), got {}",
            v.len()
        );
        return Err(Error::invalid("gains", msg).into());
    }
    Ok(Vector6::from_column_slice(&v))
}

/// The validated analysis for a Python `FlexibleJointArm` and keyword arguments.
fn analysis(
    arm: &Bound<'_, PyAny>,
    frequency_hz: f64,
    case: &str,
    gains_obj: Option<&Bound<'_, PyAny>>,
    update: WeightUpdate,
) -> PyResult<StabilityAnalysis> {
    let arm = arm
        .extract::<PyRef<'_, PyFlexibleJointArm>>()
        .map_err(|_| Error::invalid("arm", "must be a FlexibleJointArm"))?
        .inner;
    Ok(StabilityAnalysis::new(
        arm,
        StiffnessCase::parse(case)?,
        gains(gains_obj)?,
        frequency_hz,
        update,
    )?)
}

fn m6<'py>(py: Python<'py>, m: &Matrix6<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((6, 6), |(i, j)| m[(i, j)]).into_pyarray(py)
}

fn m2<'py>(py: Python<'py>, m: &Matrix2<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((2, 2), |(i, j)| m[(i, j)]).into_pyarray(py)
}

fn discretization_dict<'py>(py: Python<'py>, d: &Discretization) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("cal_m", m6(py, &d.cal_m))?;
    out.set_item("A", m6(py, &d.a))?;
    out.set_item("B", m6(py, &d.b))?;
    out.set_item("a_k", m6(py, &d.a_k))?;
    out.set_item("b_k", m6(py, &d.b_k))?;
    out.set_item("m_k", m6(py, &d.m_k))?;
    out.set_item("g_k", m6(py, &d.g_k))?;
    out.set_item("g_k_inv", m6(py, &d.g_k_inv))?;
    out.set_item("period", d.period)?;
    Ok(out)
}

fn lyapunov_dict<'py>(py: Python<'py>, l: &LyapunovMatrix) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("L", m2(py, &l.l))?;
    out.set_item("lambda_min", l.lambda_min)?;
    out.set_item("lambda_max_z", l.lambda_max_z)?;
    out.set_item("lambda_max_g_inv", l.lambda_max_g_inv)?;
    out.set_item("p1", l.p1)?;
    Ok(out)
}

fn extremes_dict<'py>(py: Python<'py>, e: &Extremes) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("lambda_min", e.lambda_min)?;
    out.set_item("theta2_at_lambda_min", e.theta2_at_lambda_min)?;
    out.set_item("lambda_min_at_zero", e.lambda_min_at_zero)?;
    out.set_item("p1_min", e.p1_min)?;
    out.set_item("lambda_max_g_inv", e.lambda_max_g_inv)?;
    Ok(out)
}

/// Extremes over the given `theta2` values, or over a `points` grid in `[0, pi]`, GIL released.
fn extremes(
    py: Python<'_>,
    an: &StabilityAnalysis,
    theta2: Option<Vec<f64>>,
    points: usize,
) -> PyResult<Extremes> {
    Ok(py.detach(|| match theta2 {
        Some(t) => an.extremes(&t),
        None => an.extremes_over_grid(points),
    })?)
}

/// `a_k, b_k, m_k, g_k` (eqs. 24, 27) of `arm` at `theta2` and `frequency_hz`, with
/// `cal_m`, `A`, `B`, `g_k_inv` and `period`, as a dict of (6, 6) arrays.
#[pyfunction]
#[pyo3(signature = (arm, frequency_hz, theta2=0.0, case="identical", gains=None))]
fn stability_discretize<'py>(
    py: Python<'py>,
    arm: &Bound<'py, PyAny>,
    frequency_hz: f64,
    theta2: f64,
    case: &str,
    gains: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let an = analysis(arm, frequency_hz, case, gains, WeightUpdate::PAPER)?;
    discretization_dict(py, &an.discretize(theta2)?)
}

/// The same for an explicit global inertia matrix `cal_m` (6, 6), symmetric positive definite.
#[pyfunction]
#[pyo3(signature = (cal_m, frequency_hz, gains=None))]
fn stability_discretize_global_inertia<'py>(
    py: Python<'py>,
    cal_m: PyReadonlyArray2<'py, f64>,
    frequency_hz: f64,
    gains: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let view = cal_m.as_array();
    if view.shape() != [6, 6] {
        let msg = format!("must have shape (6, 6), got {:?}", view.shape());
        return Err(Error::invalid("cal_m", msg).into());
    }
    let m = Matrix6::from_fn(|i, j| view[(i, j)]);
    crate::error::require_positive("frequency_hz", frequency_hz)?;
    let g = self::gains(gains)?;
    discretization_dict(py, &Discretization::new(&m, &g, 1.0 / frequency_hz)?)
}

/// `L` (eq. 41) at `theta2` and its eigenvalue data, as a dict.
#[pyfunction]
#[pyo3(signature = (arm, frequency_hz, theta2=0.0, case="identical", gains=None, gamma=0.2,
    nu=2.0, phi_norm=0.1))]
#[allow(clippy::too_many_arguments)]
fn stability_lyapunov<'py>(
    py: Python<'py>,
    arm: &Bound<'py, PyAny>,
    frequency_hz: f64,
    theta2: f64,
    case: &str,
    gains: Option<&Bound<'py, PyAny>>,
    gamma: f64,
    nu: f64,
    phi_norm: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let an = analysis(
        arm,
        frequency_hz,
        case,
        gains,
        WeightUpdate::new(gamma, nu, phi_norm)?,
    )?;
    lyapunov_dict(py, &an.lyapunov(theta2)?)
}

/// Infima of eqs. (42), (47) over `theta2` (a list) or a `points` grid in `[0, pi]`.
#[pyfunction]
#[pyo3(signature = (arm, frequency_hz, theta2=None, points=DEFAULT_THETA2_POINTS,
    case="identical", gains=None, gamma=0.2, nu=2.0, phi_norm=0.1))]
#[allow(clippy::too_many_arguments)]
fn stability_extremes<'py>(
    py: Python<'py>,
    arm: &Bound<'py, PyAny>,
    frequency_hz: f64,
    theta2: Option<Vec<f64>>,
    points: usize,
    case: &str,
    gains: Option<&Bound<'py, PyAny>>,
    gamma: f64,
    nu: f64,
    phi_norm: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let an = analysis(
        arm,
        frequency_hz,
        case,
        gains,
        WeightUpdate::new(gamma, nu, phi_norm)?,
    )?;
    extremes_dict(py, &extremes(py, &an, theta2, points)?)
}

/// Ultimate bounds (eqs. 40, 45, 50; section 3.3) as a dict, or None when `L_min <= 0`.
#[pyfunction]
#[pyo3(signature = (arm, frequency_hz, w_norm=1.0, d_max=0.0, theta2=None,
    points=DEFAULT_THETA2_POINTS, case="identical", gains=None, gamma=0.2, nu=2.0,
    phi_norm=0.1))]
#[allow(clippy::too_many_arguments)]
fn stability_ultimate_bounds<'py>(
    py: Python<'py>,
    arm: &Bound<'py, PyAny>,
    frequency_hz: f64,
    w_norm: f64,
    d_max: f64,
    theta2: Option<Vec<f64>>,
    points: usize,
    case: &str,
    gains: Option<&Bound<'py, PyAny>>,
    gamma: f64,
    nu: f64,
    phi_norm: f64,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    let an = analysis(
        arm,
        frequency_hz,
        case,
        gains,
        WeightUpdate::new(gamma, nu, phi_norm)?,
    )?;
    let e = extremes(py, &an, theta2, points)?;
    let Some(b) = UltimateBounds::new(&e, an.update(), w_norm, d_max)? else {
        return Ok(None);
    };
    let out = PyDict::new(py);
    out.set_item("R", (b.r[0], b.r[1]))?;
    out.set_item("D", b.d)?;
    out.set_item("L_min", b.l_min)?;
    out.set_item("P1_min", b.p1_min)?;
    out.set_item("delta_Z", b.delta_z)?;
    out.set_item("z_b", b.z_b)?;
    out.set_item("z_bound", b.z_bound)?;
    Ok(Some(out))
}

/// Adds the stability functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(stability_discretize, m)?)?;
    m.add_function(wrap_pyfunction!(stability_discretize_global_inertia, m)?)?;
    m.add_function(wrap_pyfunction!(stability_lyapunov, m)?)?;
    m.add_function(wrap_pyfunction!(stability_extremes, m)?)?;
    m.add_function(wrap_pyfunction!(stability_ultimate_bounds, m)?)?;
    Ok(())
}
