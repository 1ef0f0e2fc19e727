//! Argument extraction with named errors (docs/model.md §7, *Errors at the binding*).
//!
//! pyo3's own extraction errors do not name the argument ("'ndarray' object is not an instance
//! of 'ndarray'", "can't convert negative int to unsigned"), so every `_core` function takes its
//! arguments as Python objects and extracts them here: a wrong type raises
//! `irslc._core.InvalidTypeError` (an `InvalidInputError` and a `TypeError`), a wrong value
//! (a negative or too large integer, a wrong dimension) `InvalidInputError`, each message
//! starting with the argument's name. Arrays are not converted: a float32, integer or
//! non-contiguous array is refused with its dtype named (the public Python layer converts).
use super::convert::InvalidInputError;
use numpy::{
    Element, PyArray, PyArrayDescrMethods, PyArrayMethods, PyReadonlyArray, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBool, PyDict, PyFloat, PyList, PyString, PyTuple, PyType};
use pyo3::PyClass;

static INVALID_TYPE: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// The class `irslc._core.InvalidTypeError(InvalidInputError, TypeError)`.
pub fn invalid_type_class(py: Python<'_>) -> PyResult<&Bound<'_, PyType>> {
    let t = INVALID_TYPE.get_or_try_init(py, || -> PyResult<Py<PyType>> {
        let bases = PyTuple::new(
            py,
            [
                py.get_type::<InvalidInputError>(),
                py.get_type::<PyTypeError>(),
            ],
        )?;
        let dict = PyDict::new(py);
        dict.set_item("__module__", "irslc._core")?;
        dict.set_item(
            "__doc__",
            "An argument of the wrong type: a TypeError and an InvalidInputError.",
        )?;
        let ty = py
            .get_type::<PyType>()
            .call1(("InvalidTypeError", bases, dict))?;
        Ok(ty.cast_into::<PyType>()?.unbind())
    })?;
    Ok(t.bind(py))
}

/// An `InvalidTypeError` with this message.
pub fn type_error(py: Python<'_>, msg: String) -> PyErr {
    match invalid_type_class(py) {
        Ok(t) => PyErr::from_type(t.clone(), msg),
        Err(e) => e,
    }
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

fn wrong_type(name: &str, expected: &str, obj: &Bound<'_, PyAny>) -> PyErr {
    type_error(
        obj.py(),
        format!("{name}: expected {expected}, got {}", type_name(obj)),
    )
}

/// A value extracted from one named argument.
pub trait Arg<'py>: Sized {
    fn arg(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<Self>;
}

/// `name`'s value as `T`, or a named error.
pub fn arg<'py, T: Arg<'py>>(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<T> {
    T::arg(name, obj)
}

/// An optional argument: `default` when it is not given (or None).
pub fn opt_arg<'py, T: Arg<'py>>(
    name: &str,
    obj: Option<&Bound<'py, PyAny>>,
    default: T,
) -> PyResult<T> {
    obj.map_or(Ok(default), |o| T::arg(name, o))
}

impl<'py> Arg<'py> for f64 {
    fn arg(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<Self> {
        // a real number: a float, an int (exactly), or a 0-d NumPy real; not a bool, str or
        // complex (a complex is refused, not cut to its real part). A Python float (and
        // np.float64, its subclass) first: the common case, without the attribute lookups
        // of `numpy_kind` (a failed getattr raises and costs microseconds)
        if obj.is_exact_instance_of::<PyFloat>() {
            return obj
                .extract::<f64>()
                .map_err(|_| wrong_type(name, "a real number", obj));
        }
        if is_integer(obj) {
            return obj.extract::<f64>().map_err(|_| {
                InvalidInputError::new_err(format!("{name}: the integer does not fit a float"))
            });
        }
        if obj.is_instance_of::<PyFloat>() || numpy_kind(obj) == Some('f') {
            return obj
                .extract::<f64>()
                .map_err(|_| wrong_type(name, "a real number", obj));
        }
        Err(wrong_type(name, "a real number", obj))
    }
}

/// A Python int or a 0-d NumPy integer (not a bool).
fn is_integer(obj: &Bound<'_, PyAny>) -> bool {
    !obj.is_instance_of::<PyBool>()
        && (obj.is_instance_of::<pyo3::types::PyInt>()
            || matches!(numpy_kind(obj), Some('i' | 'u')))
}

/// The dtype kind of a 0-d NumPy value (a scalar or a 0-d array).
fn numpy_kind(obj: &Bound<'_, PyAny>) -> Option<char> {
    if obj.getattr("ndim").and_then(|n| n.extract::<usize>()).ok() != Some(0) {
        return None;
    }
    obj.getattr("dtype")
        .and_then(|d| d.getattr("kind"))
        .and_then(|k| k.extract::<String>())
        .ok()
        .and_then(|k| k.chars().next())
}

/// A non-negative integer as `u128` (bool refused), or a named error.
fn non_negative(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<u128> {
    if !is_integer(obj) {
        return Err(wrong_type(name, "an integer", obj));
    }
    let v: i128 = obj.call_method0("__index__")?.extract().map_err(|_| {
        InvalidInputError::new_err(format!(
            "{name}: {} is out of range (expected an integer in [0, {}])",
            obj.str().map(|s| s.to_string()).unwrap_or_default(),
            u64::MAX
        ))
    })?;
    if v < 0 {
        return Err(InvalidInputError::new_err(format!(
            "{name}: must be a non-negative integer, got {v}"
        )));
    }
    Ok(v as u128)
}

impl<'py> Arg<'py> for u64 {
    fn arg(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<Self> {
        let v = non_negative(name, obj)?;
        u64::try_from(v).map_err(|_| {
            InvalidInputError::new_err(format!("{name}: {v} is too large (at most {})", u64::MAX))
        })
    }
}

impl<'py> Arg<'py> for usize {
    fn arg(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<Self> {
        let v = non_negative(name, obj)?;
        usize::try_from(v).map_err(|_| {
            InvalidInputError::new_err(format!("{name}: {v} is too large (at most {})", usize::MAX))
        })
    }
}

impl<'py> Arg<'py> for bool {
    fn arg(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<Self> {
        if obj.is_instance_of::<PyBool>() || numpy_kind(obj) == Some('b') {
            return obj.is_truthy();
        }
        Err(wrong_type(name, "True or False", obj))
    }
}

impl<'py> Arg<'py> for String {
    fn arg(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<Self> {
        match obj.cast::<PyString>() {
            Ok(s) => s.extract::<String>(),
            Err(_) => Err(wrong_type(name, "a str", obj)),
        }
    }
}

impl<'py, T: Arg<'py>> Arg<'py> for Option<T> {
    fn arg(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<Self> {
        if obj.is_none() {
            Ok(None)
        } else {
            T::arg(name, obj).map(Some)
        }
    }
}

/// `N` real numbers from a tuple or list of length `N`.
fn reals<const N: usize>(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<[f64; N]> {
    let what = format!("a tuple of {N} real numbers");
    let items: Vec<Bound<'_, PyAny>> = if let Ok(t) = obj.cast::<PyTuple>() {
        t.iter().collect()
    } else if let Ok(l) = obj.cast::<PyList>() {
        l.iter().collect()
    } else {
        return Err(wrong_type(name, &what, obj));
    };
    if items.len() != N {
        return Err(InvalidInputError::new_err(format!(
            "{name}: expected {what}, got {} items",
            items.len()
        )));
    }
    let mut out = [0.0; N];
    for (i, (o, item)) in out.iter_mut().zip(&items).enumerate() {
        *o = f64::arg(&format!("{name}[{i}]"), item)?;
    }
    Ok(out)
}

impl<'py> Arg<'py> for (f64, f64) {
    fn arg(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<Self> {
        let [a, b] = reals::<2>(name, obj)?;
        Ok((a, b))
    }
}

impl<'py> Arg<'py> for (f64, f64, f64, f64) {
    fn arg(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<Self> {
        let [a, b, c, d] = reals::<4>(name, obj)?;
        Ok((a, b, c, d))
    }
}

impl<'py, T: Element, D: numpy::ndarray::Dimension> Arg<'py> for PyReadonlyArray<'py, T, D> {
    fn arg(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<Self> {
        let py = obj.py();
        let want = T::get_dtype(py);
        let dims = D::NDIM.map_or(String::new(), |n| format!("{n}-d "));
        let Ok(untyped) = obj.cast::<PyUntypedArray>() else {
            return Err(wrong_type(
                name,
                &format!("a {dims}{want} numpy array"),
                obj,
            ));
        };
        let got = untyped.dtype();
        if !got.is_equiv_to(&want) {
            return Err(type_error(
                py,
                format!("{name}: expected a {want} array, got {got}"),
            ));
        }
        if let Some(n) = D::NDIM {
            if untyped.ndim() != n {
                return Err(InvalidInputError::new_err(format!(
                    "{name}: expected a {n}-d array, got shape {:?}",
                    untyped.shape()
                )));
            }
        }
        let typed = obj
            .cast::<PyArray<T, D>>()
            .map_err(|_| wrong_type(name, &format!("a {dims}{want} numpy array"), obj))?;
        typed.try_readonly().map_err(|e| {
            InvalidInputError::new_err(format!("{name}: the array cannot be read: {e}"))
        })
    }
}

/// An instance of the `_core` class `C` (named `what` in the message).
pub fn class_arg<'a, 'py, C: PyClass>(
    name: &str,
    obj: &'a Bound<'py, PyAny>,
    what: &str,
) -> PyResult<&'a Bound<'py, C>> {
    obj.cast::<C>().map_err(|_| wrong_type(name, what, obj))
}

/// A `_core` function or method declared from its Python signature, written once.
///
/// Every `_core` argument arrives as a Python object and the body converts it with [`arg`] or
/// [`opt_arg`] under its own name (this module's doc). In
/// `binding! { #[pyfunction] fn f<'py>(py: Python<'py>; a, b, *, c = None) -> R { … } }`
/// what follows the `;` is the Python signature: the macro declares `a` and `b` as
/// `&Bound<'py, PyAny>` and `c` as `Option<&Bound<'py, PyAny>>` (its default is applied by the
/// body), and adds `#[pyo3(signature = (a, b, *, c = None))]`. Before the `;` stand the
/// receiver and `py` as in Rust, or nothing. Around a `#[pymethods] impl` block it reads each
/// method so (pyo3 does not expand a macro inside the block); a method without a `;` in its
/// parameters stays as written.
macro_rules! binding {
    // the signature's names, one by one, into Rust parameters
    (@params $k:tt $py:lifetime $pre:tt [$($p:tt)*] $post:tt * $(, $($rest:tt)*)?) => {
        $crate::python::args::binding!(@params $k $py $pre [$($p)*] $post $($($rest)*)?);
    };
    (@params $k:tt $py:lifetime $pre:tt [$($p:tt)*] $post:tt
        $n:ident = None $(, $($rest:tt)*)?
    ) => {
        $crate::python::args::binding!(@params $k $py $pre
            [$($p)* $n: ::std::option::Option<&::pyo3::Bound<$py, ::pyo3::PyAny>>,]
            $post $($($rest)*)?);
    };
    (@params $k:tt $py:lifetime $pre:tt [$($p:tt)*] $post:tt $n:ident $(, $($rest:tt)*)?) => {
        $crate::python::args::binding!(@params $k $py $pre
            [$($p)* $n: &::pyo3::Bound<$py, ::pyo3::PyAny>,] $post $($($rest)*)?);
    };
    // all declared: the function, or back to its impl block
    (@params [] $py:lifetime [$($pre:tt)*] [$($p:tt)*] [$($post:tt)*]) => {
        $($pre)* ($($p)*) $($post)*
    };
    (@params [$head:tt [$($done:tt)*] [$($rest:tt)*]] $py:lifetime
        [$($pre:tt)*] [$($p:tt)*] [$($post:tt)*]
    ) => {
        $crate::python::args::binding!(@impl $head
            [$($done)* $($pre)* ($($p)*) $($post)*] $($rest)*);
    };
    // a function in the form above; `$k` is where it goes when declared
    (@fn $k:tt
        $(#[$a:meta])*
        fn $name:ident<$py:lifetime>($(&$slf:ident,)? $($pyv:ident: $pyt:ty)?; $($sig:tt)*)
        -> $ret:ty $body:block
    ) => {
        $crate::python::args::binding!(@params $k $py
            [
                $(#[$a])*
                #[pyo3(signature = ($($sig)*))]
                #[allow(clippy::too_many_arguments)]
                fn $name<$py>
            ]
            [$(&$slf,)? $($pyv: $pyt,)?]
            [-> $ret $body]
            $($sig)*);
    };
    // the methods of an impl block, one by one
    (@impl [$($head:tt)*] [$($done:tt)*]) => {
        $($head)* { $($done)* }
    };
    (@impl $head:tt $done:tt
        $(#[$a:meta])*
        fn $name:ident<$py:lifetime>($(&$slf:ident,)? $($pyv:ident: $pyt:ty)?; $($sig:tt)*)
        -> $ret:ty $body:block
        $($rest:tt)*
    ) => {
        $crate::python::args::binding!(@fn [$head $done [$($rest)*]]
            $(#[$a])* fn $name<$py>($(&$slf,)? $($pyv: $pyt)?; $($sig)*) -> $ret $body);
    };
    (@impl $head:tt [$($done:tt)*]
        $(#[$a:meta])* fn $name:ident $params:tt $(-> $ret:ty)? $body:block
        $($rest:tt)*
    ) => {
        $crate::python::args::binding!(@impl $head
            [$($done)* $(#[$a])* fn $name $params $(-> $ret)? $body] $($rest)*);
    };
    ($(#[$a:meta])* impl $ty:ident { $($items:tt)* }) => {
        $crate::python::args::binding!(@impl [$(#[$a])* impl $ty] [] $($items)*);
    };
    ($($f:tt)*) => {
        $crate::python::args::binding!(@fn [] $($f)*);
    };
}
pub(crate) use binding;
