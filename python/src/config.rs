//! `Config`: a resolved, validated configuration, loaded like the command line loads one and
//! changed by dotted key through the same path as its `--set key=value`.

use biofilm_dpd::config::Config;
use biofilm_dpd::config::presets::{LoadError, PRESETS, load, preset, read_file, unknown_preset};
use pyo3::exceptions::{PyFileNotFoundError, PyKeyError, PyOSError, PyTypeError, PyUserWarning, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// The error of a library call as Python's `ValueError`, with the library's one-line message.
pub(crate) fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A load error as the Python exception of its kind, with the library's one-line message.
fn load_error(e: LoadError) -> PyErr {
    match e {
        LoadError::UnknownPreset(m) => PyValueError::new_err(m),
        LoadError::NotFound(m) => PyFileNotFoundError::new_err(m),
        LoadError::Unreadable(m) => PyOSError::new_err(m),
        LoadError::Invalid(e) => value_error(e),
    }
}

/// The TOML value at dotted `key` of `config`, if the key exists.
fn lookup(config: &Config, key: &str) -> Option<toml::Value> {
    let mut value = toml::Value::Table(toml::from_str(&config.to_toml()).expect("own TOML parses"));
    for part in key.split('.') {
        value = match value {
            toml::Value::Table(mut t) => t.remove(part)?,
            _ => return None,
        };
    }
    Some(value)
}

/// A TOML value as the Python value it reads as (tables as dicts).
fn to_python<'py>(py: Python<'py>, value: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        toml::Value::String(s) => PyString::new(py, s).into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => PyFloat::new(py, *f).into_any(),
        toml::Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        toml::Value::Datetime(d) => PyString::new(py, &d.to_string()).into_any(),
        toml::Value::Array(a) => {
            let items = a.iter().map(|v| to_python(py, v)).collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, v) in t {
                d.set_item(k, to_python(py, v)?)?;
            }
            d.into_any()
        }
    })
}

/// A Python value as a TOML value (bool, int, float, str, and lists or tuples of them).
fn to_toml(value: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if value.is_instance_of::<PyBool>() {
        Ok(toml::Value::Boolean(value.extract()?))
    } else if value.is_instance_of::<PyInt>() {
        Ok(toml::Value::Integer(value.extract()?))
    } else if value.is_instance_of::<PyFloat>() {
        Ok(toml::Value::Float(value.extract()?))
    } else if value.is_instance_of::<PyString>() {
        Ok(toml::Value::String(value.extract()?))
    } else if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        Ok(toml::Value::Array(value.try_iter()?.map(|v| to_toml(&v?)).collect::<PyResult<_>>()?))
    } else if let Ok(f) = value.extract::<f64>() {
        // numpy scalars and other numbers.
        Ok(toml::Value::Float(f))
    } else {
        Err(PyTypeError::new_err(format!(
            "a config value must be a bool, int, float, str or a list of them, not {}",
            value.get_type().name()?
        )))
    }
}

/// The `--set` text of `key` = `value`: a string as written (the command line reads it as TOML
/// where it parses as TOML, else as a string), any other value as its TOML.
fn set_item_text(key: &str, value: &Bound<'_, PyAny>) -> PyResult<String> {
    if value.is_instance_of::<PyString>() {
        return Ok(format!("{key}={}", value.extract::<String>()?));
    }
    let text = match to_toml(value)? {
        toml::Value::Float(f) if f.is_nan() => "nan".to_string(),
        v => v.to_string(),
    };
    Ok(format!("{key}={text}"))
}

/// Every dotted key of a TOML table that holds a value (not a table), in file order.
fn keys_of(prefix: &str, table: &toml::Table, out: &mut Vec<String>) {
    for (k, v) in table {
        let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match v {
            toml::Value::Table(t) => keys_of(&key, t, out),
            _ => out.push(key),
        }
    }
}

/// A resolved and validated run configuration (what `biofilm-dpd config` prints).
///
/// Load one with `Config.preset(name)`, `Config.load(spec)` (a preset name or a TOML path, as
/// the command line takes), `Config.from_toml(path)` or `Config.from_str(text)`. Read and change
/// a parameter by dotted key: `cfg["dpd.dt"]`, `cfg["dpd.dt"] = 0.005`. A change goes through
/// the command line's `--set key=value` path, so it is checked against the same ranges and a bad
/// value raises `ValueError` with the command line's message; the configuration is unchanged
/// after an error. An unknown key raises `KeyError`.
#[pyclass(name = "Config", module = "biofilm_dpd", eq)]
#[derive(Clone, PartialEq)]
pub struct PyConfig {
    pub(crate) inner: Config,
}

impl PyConfig {
    /// Applies `key=value` changes through `Config::with_overrides_noted` (the `--set` path): an
    /// unknown key is a `KeyError` with the library's message, any other error a `ValueError`;
    /// each key fitted to a changed one (panel times past a shorter `run.duration`, say) is told
    /// in a `UserWarning`, as the command line tells it in a `warning:` line.
    fn set_all(&mut self, items: Vec<(String, Bound<'_, PyAny>)>) -> PyResult<()> {
        let texts = items.iter().map(|(k, v)| set_item_text(k, v)).collect::<PyResult<Vec<_>>>()?;
        let unknown = items.iter().find(|(k, _)| k.contains('=') || lookup(&self.inner, k).is_none());
        match (self.inner.with_overrides_noted(&texts), unknown) {
            (Ok((c, notes)), None) => {
                let py = items.first().map(|(_, v)| v.py());
                if let Some(py) = py {
                    for note in notes {
                        let message = std::ffi::CString::new(note).expect("a note has no NUL");
                        PyErr::warn(py, &py.get_type::<PyUserWarning>(), &message, 1)?;
                    }
                }
                self.inner = c;
                Ok(())
            }
            (Ok(_), Some((key, _))) => Err(PyKeyError::new_err(format!("unknown key `{key}`"))),
            (Err(e), None) => Err(value_error(e)),
            (Err(e), Some(_)) => Err(PyKeyError::new_err(e.to_string())),
        }
    }
}

#[pymethods]
impl PyConfig {
    /// The default configuration (the paper's parameters, a channel without biofilm).
    #[new]
    fn new() -> Self {
        PyConfig { inner: Config::default() }
    }

    /// The preset called `name` (see `presets()`); `ValueError` naming the presets otherwise.
    #[staticmethod]
    fn preset(name: &str) -> PyResult<Self> {
        match preset(name) {
            Some(inner) => Ok(PyConfig { inner }),
            None => Err(load_error(unknown_preset(name))),
        }
    }

    /// A preset by name, or else a TOML file by path: the command line's `CONFIG` argument,
    /// with its errors.
    #[staticmethod]
    fn load(spec: &str) -> PyResult<Self> {
        load(spec).map(|inner| PyConfig { inner }).map_err(load_error)
    }

    /// The TOML file at `path` (keys left out take their defaults), validated.
    /// `FileNotFoundError` naming the path when it does not exist, `ValueError` for invalid
    /// contents (the message names the path, the line and the key).
    #[staticmethod]
    fn from_toml(path: std::path::PathBuf) -> PyResult<Self> {
        read_file(&path).map(|inner| PyConfig { inner }).map_err(load_error)
    }

    /// A TOML document given as text; `source` names it in error messages.
    #[staticmethod]
    #[pyo3(signature = (text, source = "<string>"))]
    fn from_str(text: &str, source: &str) -> PyResult<Self> {
        Config::from_toml(text, source).map(|inner| PyConfig { inner }).map_err(value_error)
    }

    /// The fully resolved TOML (every key), as `biofilm-dpd config` prints it.
    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    /// A copy of this configuration (changes to one do not show in the other).
    fn copy(&self) -> Self {
        self.clone()
    }

    /// Pickles as its TOML (for multiprocessing and copies across processes).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        Ok((py.get_type::<PyConfig>().getattr("from_str")?, (self.inner.to_toml(),)))
    }

    fn __copy__(&self) -> Self {
        self.clone()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.clone()
    }

    /// Every dotted key that holds a value, in the order of `to_toml()`.
    fn keys(&self) -> Vec<String> {
        let table: toml::Table = toml::from_str(&self.inner.to_toml()).expect("own TOML parses");
        let mut out = Vec::new();
        keys_of("", &table, &mut out);
        out
    }

    /// The value at a dotted key (float, int, bool, str or list; a section as a dict).
    fn __getitem__<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        let value = lookup(&self.inner, key).ok_or_else(|| {
            PyKeyError::new_err(format!("unknown key `{key}`; see Config.keys() or `biofilm-dpd config <PRESET>`"))
        })?;
        to_python(py, &value)
    }

    /// Sets a dotted key as `--set key=value` does; on error nothing changes.
    fn __setitem__(&mut self, key: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        self.set_all(vec![(key.to_string(), value.clone())])
    }

    /// Sets several dotted keys at once, as several `--set` options do: the ranges are checked
    /// on the result, so keys that must change together (e.g. `run.duration` and
    /// `output.panel_times`) can. `items` is a dict or an iterable of (key, value) pairs; keyword
    /// arguments cannot hold dots, so there are none. On error nothing changes.
    fn update(&mut self, items: &Bound<'_, PyAny>) -> PyResult<()> {
        let pairs = match items.cast::<PyDict>() {
            Ok(d) => d.items().into_any(),
            Err(_) => items.clone(),
        };
        let mut all = Vec::new();
        for pair in pairs.try_iter()? {
            let (key, value): (String, Bound<'_, PyAny>) = pair?.extract()?;
            all.push((key, value));
        }
        self.set_all(all)
    }

    fn __contains__(&self, key: &str) -> bool {
        lookup(&self.inner, key).is_some()
    }

    fn __repr__(&self) -> String {
        let c = &self.inner;
        format!(
            "Config(seed={}, geometry={}x{}, dpd.dt={}, dpd.body_force={}, biofilm.enabled={}, biofilm.k4={}, run.equilibration={}, run.duration={})",
            c.seed,
            c.geometry.length,
            c.geometry.width,
            c.dpd.dt,
            c.dpd.body_force,
            c.biofilm.enabled,
            c.biofilm.k4,
            c.run.equilibration,
            c.run.duration
        )
    }
}

/// The presets: (name, one-line description) pairs, as `biofilm-dpd presets` lists them.
#[pyfunction]
pub fn presets() -> Vec<(&'static str, &'static str)> {
    PRESETS.to_vec()
}
