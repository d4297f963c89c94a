//! Values across the boundary: Python objects to TOML (config dicts go through the
//! scenario-file parser), JSON and TOML values to Python objects, and numpy arrays to the
//! crate's state layout.

use nalgebra::{Quaternion, Vector3};
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use quadmppi::state::{State, NX};

/// `ValueError(message)`.
pub fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// `TypeError(message)`.
pub fn type_error(message: impl Into<String>) -> PyErr {
    PyTypeError::new_err(message.into())
}

/// `t` (s) when it is finite, else the ValueError `t must be finite (got nan)`.
pub fn finite_time(t: f64) -> PyResult<f64> {
    if t.is_finite() {
        Ok(t)
    } else {
        Err(value_error(format!(
            "t must be finite (got {})",
            float_text(t)
        )))
    }
}

/// The Python type name of `obj` (`dict`, `numpy.ndarray`, …) for messages.
pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "object".to_string())
}

/// `str(obj)`, for echoing a value back in a message as the CLI echoes what was typed.
pub fn py_str(obj: &Bound<'_, PyAny>) -> String {
    obj.str()
        .map(|s| s.to_string())
        .unwrap_or_else(|_| "?".to_string())
}

/// A Python value as a TOML value, so that a config dict can be parsed by the scenario-file
/// parser: bool, int, float, str, list or tuple, dict with str keys, and anything with a
/// `tolist()` (numpy scalars and arrays). `path` is the dotted key, for messages.
pub fn to_toml(obj: &Bound<'_, PyAny>, path: &str) -> PyResult<toml::Value> {
    // bool before int: Python's bool is an int.
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(toml::Value::Boolean(b.is_true()));
    }
    if obj.is_instance_of::<PyInt>() {
        return match obj.extract::<i64>() {
            Ok(i) => Ok(toml::Value::Integer(i)),
            Err(_) => Err(value_error(format!(
                "{path} must be a whole number a TOML file can hold, -2^63..2^63 (got {})",
                py_str(obj)
            ))),
        };
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(obj.extract::<f64>()?));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(toml::Value::String(s.to_cow()?.into_owned()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        return dict_to_toml(d, path).map(toml::Value::Table);
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut items = Vec::new();
        for (i, item) in obj.try_iter()?.enumerate() {
            items.push(to_toml(&item?, &format!("{path}[{i}]"))?);
        }
        return Ok(toml::Value::Array(items));
    }
    if obj.is_none() {
        return Err(type_error(format!(
            "{path} is None, which a scenario file cannot hold; leave the key out for its default"
        )));
    }
    if obj.hasattr("tolist")? {
        let plain = obj.call_method0("tolist")?;
        if !plain.is(obj) {
            return to_toml(&plain, path);
        }
    }
    Err(type_error(format!(
        "{path} must be a bool, int, float, str, list or dict (got {})",
        type_name(obj)
    )))
}

/// A dict with string keys as a TOML table; `path` is its dotted key ("" at the top).
pub fn dict_to_toml(d: &Bound<'_, PyDict>, path: &str) -> PyResult<toml::Table> {
    let mut table = toml::Table::new();
    for (k, v) in d.iter() {
        let Ok(key) = k.cast::<PyString>() else {
            let place = if path.is_empty() { "config" } else { path };
            return Err(type_error(format!(
                "{place}: keys must be str (got {} {})",
                type_name(&k),
                k.repr().map(|r| r.to_string()).unwrap_or_default()
            )));
        };
        let key = key.to_cow()?.into_owned();
        let child = if path.is_empty() {
            key.clone()
        } else {
            format!("{path}.{key}")
        };
        table.insert(key, to_toml(&v, &child)?);
    }
    Ok(table)
}

/// A TOML value as a Python object (a preset as a config dict).
pub fn toml_to_py<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => s.into_pyobject(py)?.into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => f.into_pyobject(py)?.into_any(),
        toml::Value::Boolean(b) => b.into_pyobject(py)?.to_owned().into_any(),
        toml::Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any(),
        toml::Value::Array(a) => {
            let list = PyList::empty(py);
            for item in a {
                list.append(toml_to_py(py, item)?)?;
            }
            list.into_any()
        }
        toml::Value::Table(t) => {
            let dict = PyDict::new(py);
            for (k, item) in t {
                dict.set_item(k, toml_to_py(py, item)?)?;
            }
            dict.into_any()
        }
    })
}

/// A JSON value as a Python object: what `json.loads` of the CLI's `--json` output gives
/// (NaN, which serde writes as `null`, is `None`).
pub fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => {
            if let Some(u) = n.as_u64() {
                u.into_pyobject(py)?.into_any()
            } else if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else {
                n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any()
            }
        }
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(a) => {
            let list = PyList::empty(py);
            for item in a {
                list.append(json_to_py(py, item)?)?;
            }
            list.into_any()
        }
        Value::Object(o) => {
            let dict = PyDict::new(py);
            for (k, item) in o {
                dict.set_item(k, json_to_py(py, item)?)?;
            }
            dict.into_any()
        }
    })
}

/// A serialisable value as a Python object, through its JSON form.
pub fn to_py<'py>(py: Python<'py>, value: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let v = serde_json::to_value(value)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    json_to_py(py, &v)
}

/// A shape as Python prints it: `(13,)`, `(2, 13)`, `()`.
pub fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        s => format!(
            "({})",
            s.iter()
                .map(|n| n.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// `obj` as a float64 numpy array: itself when it already is one, else `numpy.asarray(obj,
/// dtype=float64)`. `what` names the argument in the TypeError for what cannot be converted.
pub fn float_array<'py>(
    obj: &Bound<'py, PyAny>,
    what: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>() {
        return Ok(a.clone());
    }
    let py = obj.py();
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    let converted = py
        .import("numpy")?
        .call_method("asarray", (obj,), Some(&kwargs))
        .map_err(|_| {
            type_error(format!(
                "{what} must be an array of floats (got {})",
                type_name(obj)
            ))
        })?;
    Ok(converted.cast_into::<PyArrayDyn<f64>>()?)
}

/// The components of a float64 array of any shape and strides, in C order.
pub fn float_values(a: &Bound<'_, PyArrayDyn<f64>>) -> PyResult<Vec<f64>> {
    let ro = a.try_readonly()?;
    Ok(match ro.as_slice() {
        Ok(s) => s.to_vec(),
        Err(_) => ro.as_array().iter().copied().collect(),
    })
}

/// The names of the 13 state components, in the layout's order.
pub const STATE_FIELDS: [&str; NX] = [
    "p.x", "p.y", "p.z", "q.w", "q.x", "q.y", "q.z", "v.x", "v.y", "v.z", "w.x", "w.y", "w.z",
];

/// A float as Python writes it in messages: `nan`, `inf`, `-inf`, `1.5`.
pub fn float_text(v: f64) -> String {
    if v.is_nan() {
        "nan".to_string()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.to_string()
    } else {
        format!("{v:?}")
    }
}

/// A state array (13,) in the crate's layout: p (m, world), q (w, x, y, z; body → world),
/// v (m/s, world), ω (rad/s, body). Refuses another shape, a non-finite component or a
/// quaternion whose norm is not within `QUATERNION_NORM_TOLERANCE` of 1; a near-unit
/// quaternion is normalised.
pub fn state_from_py(obj: &Bound<'_, PyAny>) -> PyResult<State> {
    let mut x = [0.0f64; NX];
    // The fast path: a contiguous float64 array of 13, read in place.
    let direct = obj
        .cast::<PyArray1<f64>>()
        .ok()
        .and_then(|a| a.try_readonly().ok())
        .and_then(|ro| {
            ro.as_slice()
                .ok()
                .filter(|s| s.len() == NX)
                .map(|s| x.copy_from_slice(s))
        });
    if direct.is_none() {
        let a = float_array(obj, "state")?;
        if a.shape() != [NX] {
            return Err(value_error(format!(
                "state must have shape ({NX},) (got {})",
                shape_text(a.shape())
            )));
        }
        x.copy_from_slice(&float_values(&a)?);
    }
    for (i, v) in x.iter().enumerate() {
        if !v.is_finite() {
            return Err(value_error(format!(
                "state[{i}] ({}) must be finite (got {})",
                STATE_FIELDS[i],
                float_text(*v)
            )));
        }
    }
    let state = state_from_array(&x);
    state
        .with_unit_quaternion()
        .map_err(|e| value_error(format!("state[3:7] (q): {e}")))
}

/// The 13 components as a [`State`].
pub fn state_from_array(x: &[f64; NX]) -> State {
    State {
        p: Vector3::new(x[0], x[1], x[2]),
        q: Quaternion::new(x[3], x[4], x[5], x[6]),
        v: Vector3::new(x[7], x[8], x[9]),
        w: Vector3::new(x[10], x[11], x[12]),
    }
}

/// A [`State`] in the 13-component layout.
pub fn state_to_array(s: &State) -> [f64; NX] {
    [
        s.p.x, s.p.y, s.p.z, s.q.w, s.q.i, s.q.j, s.q.k, s.v.x, s.v.y, s.v.z, s.w.x, s.w.y, s.w.z,
    ]
}

/// A fleet's states (B, 13), one row per vehicle in the state layout; refuses another shape
/// or a non-finite component, naming its row and column, or a quaternion far from unit
/// norm, naming its row; near-unit quaternions are normalised.
pub fn states_from_py(obj: &Bound<'_, PyAny>, vehicles: usize) -> PyResult<Vec<State>> {
    let a = float_array(obj, "states")?;
    if a.shape() != [vehicles, NX] {
        return Err(value_error(format!(
            "states must have shape ({vehicles}, {NX}), one row per vehicle (got {})",
            shape_text(a.shape())
        )));
    }
    let values = float_values(&a)?;
    let mut states = Vec::with_capacity(vehicles);
    for (b, row) in values.chunks_exact(NX).enumerate() {
        let mut x = [0.0f64; NX];
        x.copy_from_slice(row);
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(value_error(format!(
                "states[{b}, {i}] ({}) must be finite (got {})",
                STATE_FIELDS[i],
                float_text(x[i])
            )));
        }
        let state = state_from_array(&x);
        states.push(
            state
                .with_unit_quaternion()
                .map_err(|e| value_error(format!("states[{b}, 3:7] (q): {e}")))?,
        );
    }
    Ok(states)
}
