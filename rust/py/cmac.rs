//! Python bindings of the hashed CMAC (`rust/cmac/`) and the update laws (`rust/learn.rs`):
//! argument conversion, GIL release around loops, error mapping. No logic.

use crate::cmac::{
    ActiveCells, Cmac, CmacConfig, MAX_LAYERS, MAX_MEMORY, MAX_OUTPUTS, MAX_QUANTIZATION,
};
use crate::learn::robust::SEPARATOR;
use crate::learn::{Learner, Modification, Robust, UpdateRule};
use numpy::{PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use std::path::PathBuf;

/// `obj` as a C-contiguous float64 array of `ndim` dimensions; any failure is a ValueError
/// naming `name`. Complex input is an error, not a cast that drops the imaginary part.
fn float_array<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    ndim: usize,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let py = obj.py();
    let bad = |why: String| PyValueError::new_err(format!("{name}: {why}"));
    let ndim_ok = |arr: Bound<'py, PyArrayDyn<f64>>| {
        if arr.ndim() != ndim {
            return Err(bad(format!(
                "must be a {ndim}-D array, got shape {:?}",
                arr.shape()
            )));
        }
        Ok(arr)
    };
    // A float64 C-contiguous array (the usual case) is taken as it is, with no numpy call.
    if let Ok(arr) = obj.cast::<PyArrayDyn<f64>>() {
        if arr.is_c_contiguous() {
            return ndim_ok(arr.clone());
        }
    }
    let numpy = py.import("numpy")?;
    let raw = numpy
        .call_method1("asarray", (obj,))
        .map_err(|e| bad(format!("must be an array of real numbers ({e})")))?;
    let dtype = raw.getattr("dtype")?;
    if dtype.getattr("kind")?.extract::<String>()? == "c" {
        return Err(bad(format!(
            "must be an array of real numbers, got a complex array (dtype {dtype})"
        )));
    }
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    let arr = numpy
        .call_method("ascontiguousarray", (raw,), Some(&kwargs))
        .map_err(|e| bad(format!("must be an array of real numbers ({e})")))?;
    let arr = arr
        .cast_into::<PyArrayDyn<f64>>()
        .map_err(|_| bad("must be an array of real numbers".into()))?;
    ndim_ok(arr)
}

/// The float64 values of a 1-D argument, borrowed without a copy when `obj` already is a
/// contiguous float64 numpy array (the per-cycle fast path: no Python call, no allocation),
/// else converted once by [`float_array`]. `f` sees the values; a ValueError names `name`.
fn with_floats<R>(
    obj: &Bound<'_, PyAny>,
    name: &str,
    f: impl FnOnce(&[f64]) -> PyResult<R>,
) -> PyResult<R> {
    if let Ok(arr) = obj.cast::<PyArray1<f64>>() {
        if let Ok(view) = arr.try_readonly() {
            if let Ok(xs) = view.as_slice() {
                return f(xs);
            }
        }
    }
    let arr = float_array(obj, name, 1)?;
    let view = arr
        .try_readonly()
        .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))?;
    let xs = view
        .as_slice()
        .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))?;
    f(xs)
}

/// A 1-D float vector copied out of `obj` (for small arguments: bounds, zeta).
fn float_vec(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    let arr = float_array(obj, name, 1)?;
    arr.to_vec()
        .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))
}

/// A count in `1..=max`, as a ValueError naming `name` otherwise.
fn count(value: i128, name: &str, max: usize) -> PyResult<usize> {
    match usize::try_from(value) {
        Ok(u) if (1..=max).contains(&u) => Ok(u),
        _ => Err(PyValueError::new_err(format!(
            "{name}: must be an integer in 1..={max}, got {value}"
        ))),
    }
}

/// The learning mask: all outputs when `None`.
fn learn_mask(learn: Option<&Bound<'_, PyAny>>, outputs: usize) -> PyResult<Vec<bool>> {
    match learn {
        None => Ok(vec![true; outputs]),
        Some(obj) => obj.extract::<Vec<bool>>().map_err(|_| {
            PyValueError::new_err(format!(
                "learn: must be a sequence of {outputs} booleans, got {obj}"
            ))
        }),
    }
}

/// The robust modification(s) `robust` (one name, or a sequence of names that compose; None:
/// sigma) with their parameters (a ValueError names the field).
fn robust_arg(
    robust: Option<&Bound<'_, PyAny>>,
    deadzone: f64,
    w_max: f64,
    smoothing: f64,
    epsilon: f64,
) -> PyResult<Robust> {
    let Some(robust) = robust else {
        return Ok(Robust::from_names(
            Modification::Sigma.name(),
            deadzone,
            w_max,
            smoothing,
            epsilon,
        )?);
    };
    let names = match robust.extract::<String>() {
        Ok(name) => name,
        Err(_) => robust
            .extract::<Vec<String>>()
            .map_err(|_| {
                PyValueError::new_err(format!(
                    "robust: must be a name or a sequence of names, got {robust}"
                ))
            })?
            .join(&SEPARATOR.to_string()),
    };
    Ok(Robust::from_names(
        &names, deadzone, w_max, smoothing, epsilon,
    )?)
}

/// The robust modifications' names as Python sees them: one name, or a tuple of names.
fn robust_names(py: Python<'_>, robust: &Robust) -> PyResult<Py<PyAny>> {
    let names: Vec<&str> = robust.modifications().map(Modification::name).collect();
    Ok(match names[..] {
        [] => Modification::Sigma
            .name()
            .into_pyobject(py)?
            .into_any()
            .unbind(),
        [one] => one.into_pyobject(py)?.into_any().unbind(),
        _ => PyTuple::new(py, names)?.into_any().unbind(),
    })
}

/// A hashed binary CMAC (section 4.4 of Richert, Masaud and Macnab).
///
/// ``n`` inputs, each clamped to ``[lower_i, upper_i]`` (clamps are counted), normalised and
/// quantised into ``quantization`` intervals per layer; ``layers`` layers, layer ``l``
/// displaced along input ``i`` by ``((l d_i) mod m) / m`` of a cell (``d`` coprime with
/// ``m``); one active cell per layer, hashed (deterministically, from ``seed``) into
/// ``memory`` physical cells of ``outputs`` weights each. Binary basis of value
/// ``c = norm / sqrt(layers)``: ``output_j = c * sum over layers of w[cell_l, j]``.
#[pyclass(name = "Cmac", module = "neuroadaptive._core")]
pub struct PyCmac {
    inner: Cmac,
    /// Scratch cells of `active`, `collisions` and `delta_update(x, ...)`.
    active: ActiveCells,
    /// The cells of the last `output(x)`, which `delta_update(None, ...)` updates.
    last: ActiveCells,
    /// Whether `last` holds an input's cells (false until the first `output`).
    has_last: bool,
    /// `[true; outputs]`: the default learning mask, built once.
    all_outputs: Vec<bool>,
    /// The delta rule with the last non-sigma modification asked of `delta_update`.
    robust_delta: Option<Learner>,
}

impl PyCmac {
    fn from_core(inner: Cmac) -> PyCmac {
        let active = inner.active_cells();
        PyCmac {
            last: active.clone(),
            has_last: false,
            all_outputs: vec![true; inner.outputs()],
            inner,
            active,
            robust_delta: None,
        }
    }

    /// Indexes `x` into the scratch active cells.
    fn index(&mut self, x: &Bound<'_, PyAny>) -> PyResult<()> {
        let (inner, active) = (&mut self.inner, &mut self.active);
        with_floats(x, "x", |xs| Ok(inner.index(xs, active)?))
    }
}

#[pymethods]
impl PyCmac {
    /// Builds a CMAC with zero weights. Every argument is validated: a bad one raises
    /// ValueError naming it and its allowed range.
    #[new]
    #[pyo3(signature = (lower, upper, outputs = 6, layers = 400, quantization = 10, memory = 40_000, norm = 0.1, seed = 0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        lower: &Bound<'_, PyAny>,
        upper: &Bound<'_, PyAny>,
        outputs: i128,
        layers: i128,
        quantization: i128,
        memory: i128,
        norm: f64,
        seed: i128,
    ) -> PyResult<PyCmac> {
        let lower = float_vec(lower, "lower")?;
        let upper = float_vec(upper, "upper")?;
        let seed = u64::try_from(seed).map_err(|_| {
            PyValueError::new_err(format!(
                "seed: must be an integer in 0..=18446744073709551615, got {seed}"
            ))
        })?;
        let cfg = CmacConfig {
            lower,
            upper,
            outputs: count(outputs, "outputs", MAX_OUTPUTS)?,
            layers: count(layers, "layers", MAX_LAYERS)?,
            quantization: count(quantization, "quantization", MAX_QUANTIZATION)?,
            memory: count(memory, "memory", MAX_MEMORY)?,
            norm,
            seed,
        };
        Ok(PyCmac::from_core(Cmac::new(cfg)?))
    }

    /// The memory cell of each layer for input ``x``: int64 array of shape ``(layers,)``.
    fn active<'py>(
        &mut self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        self.index(x)?;
        let cells: Vec<i64> = self.active.cells().iter().map(|&c| i64::from(c)).collect();
        Ok(PyArray1::from_vec(py, cells))
    }

    /// Hash collisions of input ``x``: the number of layers whose cell is also another
    /// layer's cell (two layers sharing one cell count 2).
    fn collisions(&mut self, x: &Bound<'_, PyAny>) -> PyResult<usize> {
        self.index(x)?;
        Ok(self.active.collisions())
    }

    /// The network output for input ``x``, shape ``(outputs,)``; with ``out`` (a contiguous
    /// float64 array of that shape) the output is written there and ``out`` is returned, so a
    /// control loop allocates nothing. The active cells of ``x`` are kept:
    /// ``delta_update(None, zeta, gamma, nu)`` then updates them without indexing ``x`` again.
    #[pyo3(signature = (x, out = None))]
    fn output<'py>(
        &mut self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        out: Option<Bound<'py, PyArray1<f64>>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let out = match out {
            Some(a) => a,
            None => PyArray1::zeros(py, self.inner.outputs(), false),
        };
        let (inner, last) = (&mut self.inner, &mut self.last);
        self.has_last = false;
        {
            let mut view = out
                .try_readwrite()
                .map_err(|e| PyValueError::new_err(format!("out: {e}")))?;
            let y = view
                .as_slice_mut()
                .map_err(|e| PyValueError::new_err(format!("out: {e}")))?;
            with_floats(x, "x", |xs| Ok(inner.index(xs, last)?))?;
            inner.output(last, y)?;
        }
        self.has_last = true;
        Ok(out)
    }

    /// Outputs for every row of ``X`` (shape ``(N, inputs)``), shape ``(N, outputs)``; the GIL
    /// is released while the rows are evaluated. Bit for bit equal to ``output`` row by row.
    #[pyo3(name = "output_batch")]
    fn output_batch<'py>(
        &mut self,
        py: Python<'py>,
        #[pyo3(from_py_with = batch_arg)] x: Bound<'py, PyArrayDyn<f64>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows = x.shape()[0];
        if x.shape()[1] != self.inner.inputs() {
            return Err(PyValueError::new_err(format!(
                "X: must have shape (N, {}), got {:?}",
                self.inner.inputs(),
                x.shape()
            )));
        }
        let x = x.readonly();
        let xs = x
            .as_slice()
            .map_err(|e| PyValueError::new_err(format!("X: {e}")))?;
        let k = self.inner.outputs();
        let mut out = vec![0.0; rows * k];
        let inner = &mut self.inner;
        py.detach(|| inner.output_batch(xs, &mut out))?;
        PyArray1::from_vec(py, out).reshape([rows, k])
    }

    /// Delta rule, eq. (36), on the cells active for ``x``:
    /// ``dw = gamma (phi^T zeta - nu w)`` for the outputs with ``learn[j]`` true (default all),
    /// computed for all active cells at once from the weights before the update (a cell that
    /// two layers hit has ``phi = 2c``). Leakage acts on active cells only.
    ///
    /// ``x=None`` updates the cells of the last ``output(x)`` without indexing again (the
    /// same cells, so the same weights bit for bit as passing that ``x``); ValueError if
    /// ``output`` was never called. ``zeta`` as a contiguous float64 array is read in place.
    ///
    /// ``robust`` picks the robust modification (``ROBUST_MODIFICATIONS``), or a tuple of
    /// them that compose: ``"sigma"`` (the leakage above, the default), ``"e_mod"``
    /// (leakage ``nu ||zeta|| w``), ``"deadzone"`` (no update while ``||zeta|| <
    /// deadzone``), ``"projection"`` (weights clamped to ``|w| <= w_max``), ``"smoothing"``
    /// (neighbouring active weights pulled together with gain ``smoothing``),
    /// ``"output_smoothing"`` (the output's change between consecutive calls penalised with
    /// gain ``smoothing``), ``"normalized"`` (rate ``gamma / (epsilon + ||phi||^2)``),
    /// ``"error_normalized"`` (rate ``gamma / (epsilon + ||zeta||)``),
    /// ``"learning_error_normalized"`` (rate ``gamma / (epsilon + ||zeta_L||)``, the norm over
    /// the outputs that ``learn``), ``"output_error_normalized"`` (output ``j``'s rate
    /// ``gamma / (epsilon + |zeta_j|)``) or ``"credit"`` (each cell's share by how often it
    /// was updated); ``||zeta||`` is the Euclidean norm of all of zeta. ``"anti_windup"``
    /// suspends output ``j``'s update while the torque it drives is saturated and the update
    /// would deepen the saturation: ``saturation`` gives, per output, the sign of that
    /// saturation (+1 at +u_max, -1 at -u_max, 0 inside; None: nothing saturated), and output
    /// ``j`` is suspended when ``saturation[j] * zeta[j] < 0``.
    #[pyo3(signature = (x, zeta, gamma, nu, learn = None, *, robust = None, deadzone = 0.0, w_max = 0.0, smoothing = 0.0, epsilon = 0.0, saturation = None))]
    #[allow(clippy::too_many_arguments)]
    fn delta_update(
        &mut self,
        x: Option<&Bound<'_, PyAny>>,
        zeta: &Bound<'_, PyAny>,
        gamma: f64,
        nu: f64,
        learn: Option<&Bound<'_, PyAny>>,
        robust: Option<&Bound<'_, PyAny>>,
        deadzone: f64,
        w_max: f64,
        smoothing: f64,
        epsilon: f64,
        saturation: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let robust = robust_arg(robust, deadzone, w_max, smoothing, epsilon)?;
        let saturation = saturation.map(|s| float_vec(s, "saturation")).transpose()?;
        let mask;
        let learn: &[bool] = match learn {
            None => &self.all_outputs,
            Some(obj) => {
                mask = learn_mask(Some(obj), self.inner.outputs())?;
                &mask
            }
        };
        let active = match x {
            Some(x) => {
                let (inner, scratch) = (&mut self.inner, &mut self.active);
                with_floats(x, "x", |xs| Ok(inner.index(xs, scratch)?))?;
                &self.active
            }
            None if self.has_last => &self.last,
            None => {
                return Err(PyValueError::new_err(
                    "x: None means the cells of the last output(x), but output was never \
                     called on this Cmac",
                ))
            }
        };
        let (inner, robust_delta) = (&mut self.inner, &mut self.robust_delta);
        with_floats(zeta, "zeta", |zeta| {
            if robust.is_sigma() && saturation.is_none() {
                inner.delta_update(active, zeta, gamma, nu, learn)?;
                return Ok(());
            }
            if robust_delta.as_ref().map(|l| *l.robust()) != Some(robust) {
                *robust_delta = Some(Learner::with_robust(UpdateRule::Delta, robust, inner)?);
            }
            if let Some(l) = robust_delta.as_mut() {
                let s = saturation.as_deref();
                l.update_saturated(inner, active, zeta, gamma, nu, 1.0, learn, s, None)?;
            }
            Ok(())
        })
    }

    /// The weights, a copy of shape ``(memory, outputs)``; assign an array of that shape with
    /// finite values to replace them.
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        PyArray1::from_slice(py, self.inner.weights())
            .reshape([self.inner.memory(), self.inner.outputs()])
    }

    #[setter]
    fn set_weights(&mut self, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let arr = float_array(value, "weights", 2)?;
        let want = [self.inner.memory(), self.inner.outputs()];
        if arr.shape() != want {
            return Err(PyValueError::new_err(format!(
                "weights: must have shape ({}, {}), got {:?}",
                want[0],
                want[1],
                arr.shape()
            )));
        }
        let arr = arr.readonly();
        let w = arr
            .as_slice()
            .map_err(|e| PyValueError::new_err(format!("weights: {e}")))?;
        self.inner.set_weights(w)?;
        Ok(())
    }

    /// Sets every weight to zero.
    fn clear_weights(&mut self) {
        self.inner.clear_weights();
    }

    /// Writes the network (weights, bounds, sizes, displacement vector, seed, format version,
    /// checksum) to ``path`` atomically.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let inner = &self.inner;
        py.detach(|| inner.save(&path))?;
        Ok(())
    }

    /// Reads a network written by ``save``; its outputs equal the saved network's bit for bit.
    /// A truncated or corrupted file raises ValueError.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<PyCmac> {
        let inner = py.detach(|| Cmac::load(&path))?;
        Ok(PyCmac::from_core(inner))
    }

    /// Sets the clamp counts to zero.
    fn reset_clamp_counts(&mut self) {
        self.inner.reset_clamp_counts();
    }

    /// Total number of clamped input components since construction or the last reset.
    #[getter]
    fn clamp_count(&self) -> u64 {
        self.inner.clamp_count()
    }

    /// Number of times each input was clamped, shape ``(inputs,)``.
    #[getter]
    fn clamp_counts<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        PyArray1::from_slice(py, self.inner.clamp_counts())
    }

    /// ``max |w|`` over the whole memory.
    #[getter]
    fn max_abs_weight(&self) -> f64 {
        self.inner.max_abs_weight()
    }

    /// Number of inputs.
    #[getter]
    fn inputs(&self) -> usize {
        self.inner.inputs()
    }

    /// Number of outputs.
    #[getter]
    fn outputs(&self) -> usize {
        self.inner.outputs()
    }

    /// Number of layers ``m``.
    #[getter]
    fn layers(&self) -> usize {
        self.inner.layers()
    }

    /// Intervals per input per layer ``q``.
    #[getter]
    fn quantization(&self) -> usize {
        self.inner.quantization()
    }

    /// Physical memory cells ``M``.
    #[getter]
    fn memory(&self) -> usize {
        self.inner.memory()
    }

    /// ``||phi||`` without collisions.
    #[getter]
    fn norm(&self) -> f64 {
        self.inner.norm()
    }

    /// Hash seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed()
    }

    /// Lower input bounds, shape ``(inputs,)``.
    #[getter]
    fn lower<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.lower())
    }

    /// Upper input bounds, shape ``(inputs,)``.
    #[getter]
    fn upper<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.upper())
    }

    /// The displacement vector ``d`` (components coprime with ``layers``), shape ``(inputs,)``.
    #[getter]
    fn displacement<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        PyArray1::from_slice(py, self.inner.displacement())
    }

    /// Layer offsets ``((l d_i) mod m) / m`` in cell widths, shape ``(layers, inputs)``.
    #[getter]
    fn offsets<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (m, n) = (self.inner.layers(), self.inner.inputs());
        let o: Vec<f64> = (0..m)
            .flat_map(|l| (0..n).map(move |i| (l, i)))
            .filter_map(|(l, i)| self.inner.offset(l, i))
            .collect();
        PyArray1::from_vec(py, o).reshape([m, n])
    }

    /// The binary basis value ``c = norm / sqrt(layers)``.
    #[getter]
    fn basis_value(&self) -> f64 {
        self.inner.basis_value()
    }

    fn __repr__(&self) -> String {
        let c = &self.inner;
        format!(
            "Cmac(inputs={}, outputs={}, layers={}, quantization={}, memory={}, norm={}, seed={})",
            c.inputs(),
            c.outputs(),
            c.layers(),
            c.quantization(),
            c.memory(),
            c.norm(),
            c.seed()
        )
    }
}

/// `X` as a 2-D float64 array.
fn batch_arg<'py>(obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    float_array(obj, "X", 2)
}

/// A weight-update rule applied to one ``Cmac``, keeping the past integrand samples.
///
/// ``rule`` is one of ``delta`` (eq. 36), ``rectangle``, ``trapezoid``,
/// ``adams_bashforth_2``, ``adams_bashforth_3``, ``simpson`` (eq. 12 integrated over the
/// network period ``h``; see the Rust docs of ``UpdateRule`` for each formula and its
/// start-up fallback).
#[pyclass(name = "Learner", module = "neuroadaptive._core")]
pub struct PyLearner {
    cmac: Py<PyCmac>,
    learner: Learner,
    active: ActiveCells,
}

#[pymethods]
impl PyLearner {
    /// A learner for ``rule`` on ``cmac`` with the robust modification ``robust`` (a name, or
    /// a tuple of names that compose) and its parameters (see ``Cmac.delta_update``).
    #[new]
    #[pyo3(signature = (rule, cmac, *, robust = None, deadzone = 0.0, w_max = 0.0, smoothing = 0.0, epsilon = 0.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        rule: &str,
        cmac: Bound<'_, PyCmac>,
        robust: Option<&Bound<'_, PyAny>>,
        deadzone: f64,
        w_max: f64,
        smoothing: f64,
        epsilon: f64,
    ) -> PyResult<PyLearner> {
        let rule = UpdateRule::from_name(rule)?;
        let robust = robust_arg(robust, deadzone, w_max, smoothing, epsilon)?;
        let (learner, active) = {
            let c = cmac.borrow();
            (
                Learner::with_robust(rule, robust, &c.inner)?,
                c.inner.active_cells(),
            )
        };
        Ok(PyLearner {
            cmac: cmac.unbind(),
            learner,
            active,
        })
    }

    /// One update at the cells active for ``x`` with error ``zeta``, rates ``gamma``, ``nu``
    /// and network period ``h`` (> 0; unused by the delta rule), for the outputs with
    /// ``learn[j]`` true (default all); ``saturation`` as in ``Cmac.delta_update`` (the sign
    /// of each output's torque's saturation, for ``"anti_windup"``; None: nothing saturated);
    /// ``magnitude`` each output's error size (>= 0) for the modifications that measure one,
    /// e.g. the RMS of the errors over the period, while the update learns along ``zeta``
    /// (None: ``|zeta_j|``).
    #[pyo3(signature = (x, zeta, gamma, nu, h, learn = None, *, saturation = None, magnitude = None))]
    #[allow(clippy::too_many_arguments)]
    fn update(
        &mut self,
        py: Python<'_>,
        x: &Bound<'_, PyAny>,
        zeta: &Bound<'_, PyAny>,
        gamma: f64,
        nu: f64,
        h: f64,
        learn: Option<&Bound<'_, PyAny>>,
        saturation: Option<&Bound<'_, PyAny>>,
        magnitude: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let mut c = self.cmac.bind(py).try_borrow_mut()?;
        let zeta = float_vec(zeta, "zeta")?;
        let saturation = saturation.map(|s| float_vec(s, "saturation")).transpose()?;
        let magnitude = magnitude.map(|m| float_vec(m, "magnitude")).transpose()?;
        let learn = learn_mask(learn, c.inner.outputs())?;
        let x = float_array(x, "x", 1)?;
        let x = x.readonly();
        let xs = x
            .as_slice()
            .map_err(|e| PyValueError::new_err(format!("x: {e}")))?;
        c.inner.index(xs, &mut self.active)?;
        let (z, s, m) = (&zeta, saturation.as_deref(), magnitude.as_deref());
        self.learner
            .update_saturated(&mut c.inner, &self.active, z, gamma, nu, h, &learn, s, m)?;
        Ok(())
    }

    /// Forgets the stored integrand samples.
    fn reset(&mut self) {
        self.learner.reset();
    }

    /// The rule's name.
    #[getter]
    fn rule(&self) -> &'static str {
        self.learner.rule().name()
    }

    /// The robust modification's name, or a tuple of the names of a composition.
    #[getter]
    fn robust(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        robust_names(py, self.learner.robust())
    }

    /// Number of integrand samples stored (at most what the rule uses).
    #[getter]
    fn samples(&self) -> usize {
        self.learner.stored_samples()
    }

    /// The network this learner updates.
    #[getter]
    fn cmac(&self, py: Python<'_>) -> Py<PyCmac> {
        self.cmac.clone_ref(py)
    }

    fn __repr__(&self) -> String {
        format!(
            "Learner(rule={:?}, robust={:?})",
            self.learner.rule().name(),
            self.learner.robust().name()
        )
    }
}

/// Adds `Cmac` and `Learner` to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyCmac>()?;
    m.add_class::<PyLearner>()?;
    m.add("UPDATE_RULES", UpdateRule::ALL.map(|r| r.name()).to_vec())?;
    m.add(
        "ROBUST_MODIFICATIONS",
        Modification::ALL.map(|r| r.name()).to_vec(),
    )?;
    Ok(())
}
