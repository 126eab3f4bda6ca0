//! NumPy ⇄ `faer::Mat<f64>` and the scalar-or-matrix parameters of the design functions.
//!
//! Input policy, for every matrix or vector argument (named in every message):
//! * anything `numpy.asarray` accepts (arrays, nested lists, tuples) with a real dtype: float
//!   arrays of any precision and integer arrays are converted to float64; boolean, complex,
//!   object and string dtypes are an `InputTypeError` (a `TypeError`);
//! * any memory layout (Fortran order, slices with strides, negative strides) is read as is
//!   (the entries are copied into a column-major `Mat`);
//! * a wrong dimension or shape is a `ShapeError` (a `ValueError`): "NAME has shape (r, c),
//!   expected (R, C)";
//! * NaN or ±∞ is a `NonFiniteError` (a `ValueError`) naming the entry.
//!
//! A parameter of the paper (`Lambda1`, `Gamma1`, `Qbar`, `Dc`, …) may also be a real scalar
//! `c`, meaning `c·I` of the dimension the parameter has.

use faer::Mat;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyFloat, PyInt};

use crate::errors::{non_finite_err, param_err, shape_err, type_err};

/// A float64 NumPy copy of `m`.
pub fn to_numpy<'py>(py: Python<'py>, m: faer::MatRef<'_, f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]).into_pyarray(py)
}

/// A float64 NumPy vector of `v`.
pub fn vec_to_numpy<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

/// `obj` as a float64 NumPy array of any dimension (the dtype policy of the module docs).
fn as_float_array<'py>(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let py = obj.py();
    let np = py.import("numpy")?;
    let arr = np.call_method1("asarray", (obj,)).map_err(|e| {
        type_err(
            py,
            format!("{name}: cannot be read as an array of real numbers ({e})"),
        )
    })?;
    let dtype = arr.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    match kind.as_str() {
        "f" | "i" | "u" => {}
        _ => {
            let what = match kind.as_str() {
                "b" => "a boolean array",
                "c" => "a complex array (the models are real)",
                "O" => "an object array (ragged rows or non-numbers?)",
                "U" | "S" => "an array of strings",
                _ => "an array of a non-numeric dtype",
            };
            return Err(type_err(
                py,
                format!(
                    "{name}: expected real numbers, got {what} of dtype {}",
                    dtype.str()?
                ),
            ));
        }
    }
    if dtype.str()?.to_cow()? == "float64" {
        Ok(arr)
    } else {
        arr.call_method1("astype", ("float64",))
    }
}

fn shape_of(arr: &Bound<'_, PyAny>) -> PyResult<Vec<usize>> {
    arr.getattr("shape")?.extract()
}

/// Copies a 2-D float64 array into a `Mat`, rejecting non-finite entries.
fn copy_2d(name: &str, arr: &Bound<'_, PyAny>) -> PyResult<Mat<f64>> {
    let ro: PyReadonlyArray2<'_, f64> = arr.extract()?;
    let v = ro.as_array();
    let (r, c) = v.dim();
    let m = Mat::from_fn(r, c, |i, j| v[(i, j)]);
    if let Some((i, j)) = (0..c)
        .flat_map(|j| (0..r).map(move |i| (i, j)))
        .find(|&(i, j)| !m[(i, j)].is_finite())
    {
        return Err(non_finite_err(
            arr.py(),
            format!("{name} has a non-finite entry {} at ({i}, {j})", m[(i, j)]),
        ));
    }
    Ok(m)
}

/// A 2-D real matrix argument (shape not checked).
pub fn matrix(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Mat<f64>> {
    let arr = as_float_array(name, obj)?;
    let shape = shape_of(&arr)?;
    if shape.len() != 2 {
        return Err(shape_err(obj.py(), name, &shape, "a 2-D array"));
    }
    copy_2d(name, &arr)
}

/// A square 2-D real matrix argument.
pub fn square_matrix(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Mat<f64>> {
    let m = matrix(name, obj)?;
    if m.nrows() != m.ncols() {
        return Err(shape_err(
            obj.py(),
            name,
            &[m.nrows(), m.ncols()],
            "a square array",
        ));
    }
    Ok(m)
}

/// A 1-D real vector argument of length `len` (`None`: any length), finite.
pub fn vector(name: &str, obj: &Bound<'_, PyAny>, len: Option<usize>) -> PyResult<Vec<f64>> {
    let py = obj.py();
    let arr = as_float_array(name, obj)?;
    let shape = shape_of(&arr)?;
    match (shape.as_slice(), len) {
        ([k], Some(n)) if *k != n => return Err(shape_err(py, name, &shape, &format!("({n},)"))),
        ([_], _) => {}
        (_, Some(n)) => return Err(shape_err(py, name, &shape, &format!("({n},)"))),
        (_, None) => return Err(shape_err(py, name, &shape, "a 1-D array")),
    }
    let v: Vec<f64> = arr.call_method0("tolist")?.extract()?;
    if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(non_finite_err(
            py,
            format!("{name} has a non-finite entry {x} at ({i},)"),
        ));
    }
    Ok(v)
}

/// A matrix argument of the given shape.
pub fn matrix_of(
    name: &str,
    obj: &Bound<'_, PyAny>,
    rows: usize,
    cols: usize,
) -> PyResult<Mat<f64>> {
    let m = matrix(name, obj)?;
    check_shape(obj.py(), name, &m, rows, cols)?;
    Ok(m)
}

/// A `ShapeError` unless `m` is `rows×cols`.
pub fn check_shape(
    py: Python<'_>,
    name: &str,
    m: &Mat<f64>,
    rows: usize,
    cols: usize,
) -> PyResult<()> {
    if (m.nrows(), m.ncols()) != (rows, cols) {
        return Err(shape_err(
            py,
            name,
            &[m.nrows(), m.ncols()],
            &format!("({rows}, {cols})"),
        ));
    }
    Ok(())
}

/// A real scalar (Python `int`/`float`, a NumPy scalar or a 0-d array), or `None`.
fn scalar(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Option<f64>> {
    let py = obj.py();
    if obj.is_instance_of::<PyBool>() {
        return Err(type_err(
            py,
            format!("{name}: expected a real number or a matrix, got a bool"),
        ));
    }
    if obj.is_instance_of::<PyFloat>() || obj.is_instance_of::<PyInt>() {
        let v: f64 = obj.extract()?;
        return finite_scalar(py, name, v).map(Some);
    }
    let arr = as_float_array(name, obj)?;
    if shape_of(&arr)?.is_empty() {
        let v: f64 = arr.call_method0("item")?.extract()?;
        return finite_scalar(py, name, v).map(Some);
    }
    Ok(None)
}

fn finite_scalar(py: Python<'_>, name: &str, v: f64) -> PyResult<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(non_finite_err(py, format!("{name} = {v} is not finite")))
    }
}

/// A real scalar argument (`gamma`, `alpha`).
pub fn real(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    scalar(name, obj)?.ok_or_else(|| type_err(obj.py(), format!("{name}: expected a real number")))
}

/// A real keyword argument that may be omitted or `None`.
pub fn optional_real(name: &str, obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<f64>> {
    match obj {
        Some(v) if !v.is_none() => real(name, v).map(Some),
        _ => Ok(None),
    }
}

/// A square `dim×dim` parameter: a matrix, or a scalar `c` meaning `c·I`.
pub fn square_param(name: &str, obj: &Bound<'_, PyAny>, dim: usize) -> PyResult<Mat<f64>> {
    match scalar(name, obj)? {
        Some(c) => Ok(Mat::<f64>::identity(dim, dim) * faer::Scale(c)),
        None => matrix_of(name, obj, dim, dim),
    }
}

/// A `rows×cols` parameter that may be the scalar 0 (the zero matrix).
pub fn rect_param(
    name: &str,
    obj: &Bound<'_, PyAny>,
    rows: usize,
    cols: usize,
) -> PyResult<Mat<f64>> {
    match scalar(name, obj)? {
        Some(0.0) => Ok(Mat::zeros(rows, cols)),
        Some(c) => Err(param_err(
            obj.py(),
            format!(
                "{name} is {rows}×{cols}: a scalar stands for a multiple of the identity only \
                 for square parameters (0 means the zero matrix), got {c}"
            ),
        )),
        None => matrix_of(name, obj, rows, cols),
    }
}

/// A list of poles (`poles` of `observer_place`): anything `numpy.asarray` reads as a 1-D
/// array of numbers, each a Python/NumPy real or complex number; complex poles come with their
/// conjugates listed too, as in `scipy.signal.place_poles`. Returns `(re, im)` in the order
/// given; the checks on the list itself (count, conjugates, repeats, finiteness) are the Rust
/// design's.
pub fn poles(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<(f64, f64)>> {
    let py = obj.py();
    let np = py.import("numpy")?;
    let arr = np.call_method1("asarray", (obj,)).map_err(|e| {
        type_err(
            py,
            format!("{name}: cannot be read as a list of numbers ({e})"),
        )
    })?;
    let dtype = arr.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "f" | "i" | "u" | "c") {
        return Err(type_err(
            py,
            format!(
                "{name}: expected real or complex numbers, got an array of dtype {}",
                dtype.str()?
            ),
        ));
    }
    let shape = shape_of(&arr)?;
    if shape.len() != 1 {
        return Err(shape_err(
            py,
            name,
            &shape,
            "a 1-D list of poles (complex numbers, conjugates both listed)",
        ));
    }
    let arr = arr.call_method1("astype", ("complex128",))?;
    let re: Vec<f64> = arr.getattr("real")?.call_method0("tolist")?.extract()?;
    let im: Vec<f64> = arr.getattr("imag")?.call_method0("tolist")?.extract()?;
    Ok(re.into_iter().zip(im).collect())
}
