//! URScript run-time values.

use std::fmt;
use std::sync::Arc;

/// A URScript value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// What a function without `return` yields.
    None,
    /// Integer.
    Int(i64),
    /// Float.
    Float(f64),
    /// Boolean.
    Bool(bool),
    /// String.
    Str(Arc<str>),
    /// A list (joint vectors are lists of six floats).
    List(Vec<Value>),
    /// A pose `p[x, y, z, rx, ry, rz]` (metres, rotation vector).
    Pose([f64; 6]),
    /// A thread handle returned by `run`.
    Thread(usize),
}

impl Value {
    /// The type name used in error messages.
    pub fn type_name(&self) -> &'static str {
        match self {
            Value::None => "none",
            Value::Int(_) => "int",
            Value::Float(_) => "float",
            Value::Bool(_) => "bool",
            Value::Str(_) => "string",
            Value::List(_) => "list",
            Value::Pose(_) => "pose",
            Value::Thread(_) => "thread",
        }
    }

    /// The number, if this is an int or float.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Int(v) => Some(*v as f64),
            Value::Float(v) => Some(*v),
            _ => None,
        }
    }

    /// Six numbers from a list or a pose.
    pub fn as_vector6(&self) -> Option<[f64; 6]> {
        match self {
            Value::Pose(p) => Some(*p),
            Value::List(items) if items.len() == 6 => {
                let mut out = [0.0; 6];
                for (o, v) in out.iter_mut().zip(items) {
                    *o = v.as_f64()?;
                }
                Some(out)
            }
            _ => None,
        }
    }

    /// A list of six floats.
    pub fn from_vector6(v: [f64; 6]) -> Value {
        Value::List(v.iter().map(|x| Value::Float(*x)).collect())
    }
}

fn write_float(f: &mut fmt::Formatter<'_>, v: f64) -> fmt::Result {
    if v.is_nan() {
        write!(f, "nan")
    } else if v.is_infinite() {
        write!(f, "{}", if v > 0.0 { "inf" } else { "-inf" })
    } else {
        write!(f, "{v}")
    }
}

impl fmt::Display for Value {
    /// The text `to_str`, `textmsg` and `socket_send_string` produce: lists as `[a, b]`,
    /// poses as `p[x, y, z, rx, ry, rz]`, booleans `True`/`False`, floats in shortest
    /// round-trip form.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::None => write!(f, "None"),
            Value::Int(v) => write!(f, "{v}"),
            Value::Float(v) => write_float(f, *v),
            Value::Bool(b) => write!(f, "{}", if *b { "True" } else { "False" }),
            Value::Str(s) => write!(f, "{s}"),
            Value::List(items) => {
                write!(f, "[")?;
                for (i, v) in items.iter().enumerate() {
                    if i > 0 {
                        write!(f, ", ")?;
                    }
                    write!(f, "{v}")?;
                }
                write!(f, "]")
            }
            Value::Pose(p) => {
                write!(f, "p[")?;
                for (i, v) in p.iter().enumerate() {
                    if i > 0 {
                        write!(f, ", ")?;
                    }
                    write_float(f, *v)?;
                }
                write!(f, "]")
            }
            Value::Thread(id) => write!(f, "<thread {id}>"),
        }
    }
}
