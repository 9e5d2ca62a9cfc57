//! `.npy` arrays (C order) of float32, float64 and uint8 through `npyz`, with the dtype and shape
//! checked against what the caller expects.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use npyz::{DType, NpyFile, Order, WriterBuilder};

use super::write_atomically;
use crate::error::{GeomError, Result};
use crate::math::{Point, Real};

/// Element types this crate reads and writes.
pub trait Element: npyz::Deserialize + npyz::AutoSerialize + Copy {
    /// numpy's name for the type, for error messages.
    const NAME: &'static str;
    /// The type string in the `.npy` header (`<f4`, `<f8`, `|u1` …).
    fn type_str() -> String {
        match <Self as npyz::AutoSerialize>::default_dtype() {
            DType::Plain(ts) => ts.to_string(),
            other => format!("{other:?}"),
        }
    }
}
impl Element for f32 {
    const NAME: &'static str = "float32";
}
impl Element for f64 {
    const NAME: &'static str = "float64";
}
impl Element for u8 {
    const NAME: &'static str = "uint8";
}
impl Element for u16 {
    const NAME: &'static str = "uint16";
}
impl Element for i64 {
    const NAME: &'static str = "int64";
}

/// An array read from disk: its shape and C-ordered values.
#[derive(Clone, Debug, PartialEq)]
pub struct Array<T> {
    /// Shape, outermost first.
    pub shape: Vec<usize>,
    /// Values in C order.
    pub data: Vec<T>,
}

fn open(path: &Path) -> Result<NpyFile<BufReader<File>>> {
    let file = File::open(path).map_err(|e| GeomError::io(path, e))?;
    NpyFile::new(BufReader::new(file))
        .map_err(|e| GeomError::format(path, format!("not a valid .npy file ({e})")))
}

fn header_type(npy: &NpyFile<BufReader<File>>) -> String {
    match npy.dtype() {
        DType::Plain(ts) => ts.to_string(),
        other => format!("{other:?}"),
    }
}

/// numpy's name of a header type string, for messages (`|u1` → `uint8 (|u1)`).
fn describe(type_str: &str) -> String {
    let name = match type_str.trim_start_matches(['<', '>', '|', '=']) {
        "f2" => "float16",
        "f4" => "float32",
        "f8" => "float64",
        "u1" => "uint8",
        "i1" => "int8",
        "u2" => "uint16",
        "i2" => "int16",
        "u4" => "uint32",
        "i4" => "int32",
        "u8" => "uint64",
        "i8" => "int64",
        "b1" => "bool",
        _ => return type_str.to_string(),
    };
    format!("{name} ({type_str})")
}

fn read_body<T: Element>(path: &Path, npy: NpyFile<BufReader<File>>) -> Result<Array<T>> {
    if npy.order() != Order::C {
        return Err(GeomError::format(
            path,
            "Fortran-ordered array (expected C order)",
        ));
    }
    let shape: Vec<usize> = npy.shape().iter().map(|&d| d as usize).collect();
    let expected: usize = shape.iter().product();
    let data: Vec<T> = npy.into_vec().map_err(|e| {
        GeomError::format(
            path,
            format!("truncated or unreadable data for shape {shape:?} ({e})"),
        )
    })?;
    if data.len() != expected {
        return Err(GeomError::format(
            path,
            format!("{} values for shape {shape:?}", data.len()),
        ));
    }
    Ok(Array { shape, data })
}

/// Reads an array of exactly element type `T`.
pub fn read_array<T: Element>(path: &Path) -> Result<Array<T>> {
    let npy = open(path)?;
    let found = header_type(&npy);
    if found != T::type_str() {
        return Err(GeomError::format(
            path,
            format!(
                "dtype {}, expected {} ({})",
                describe(&found),
                T::NAME,
                T::type_str()
            ),
        ));
    }
    read_body(path, npy)
}

/// Reads an array of type `T` and checks its shape; `None` in `shape` matches any length.
pub fn read_array_shaped<T: Element>(path: &Path, shape: &[Option<usize>]) -> Result<Array<T>> {
    let a = read_array::<T>(path)?;
    check_shape(path, &a.shape, shape)?;
    Ok(a)
}

fn check_shape(path: &Path, found: &[usize], expected: &[Option<usize>]) -> Result<()> {
    let ok = found.len() == expected.len()
        && found
            .iter()
            .zip(expected)
            .all(|(f, e)| e.is_none_or(|e| e == *f));
    if ok {
        Ok(())
    } else {
        let want: Vec<String> = expected
            .iter()
            .map(|e| e.map_or("N".to_string(), |e| e.to_string()))
            .collect();
        Err(GeomError::format(
            path,
            format!("shape {found:?}, expected [{}]", want.join(", ")),
        ))
    }
}

/// Reads a float32 or float64 `[N, 3]` point array, widened to `f64`. Does not check finiteness
/// (see [`super::read_point_set`]).
pub fn read_points(path: &Path) -> Result<Vec<Point>> {
    let npy = open(path)?;
    let found = header_type(&npy);
    let (shape, flat): (Vec<usize>, Vec<Real>) = if found == f32::type_str() {
        let a = read_body::<f32>(path, npy)?;
        (a.shape, a.data.into_iter().map(Real::from).collect())
    } else if found == f64::type_str() {
        let a = read_body::<f64>(path, npy)?;
        (a.shape, a.data)
    } else {
        return Err(GeomError::format(
            path,
            format!(
                "dtype {}, expected float32 or float64 points of shape [N, 3]",
                describe(&found)
            ),
        ));
    };
    check_shape(path, &shape, &[None, Some(3)])?;
    Ok(flat
        .chunks_exact(3)
        .map(|c| Point::new(c[0], c[1], c[2]))
        .collect())
}

/// Writes a C-ordered array of `T` with the given shape.
pub fn write_array<T: Element>(path: &Path, shape: &[usize], data: &[T]) -> Result<()> {
    let expected: usize = shape.iter().product();
    if expected != data.len() {
        return Err(GeomError::Invalid(format!(
            "{}: {} values for shape {shape:?}",
            path.display(),
            data.len()
        )));
    }
    let shape64: Vec<u64> = shape.iter().map(|&d| d as u64).collect();
    write_atomically(path, |w| {
        let mut writer = npyz::WriteOptions::new()
            .default_dtype()
            .shape(&shape64)
            .writer(w)
            .begin_nd()?;
        writer.extend(data.iter().copied())?;
        writer.finish()
    })
}

/// Writes points as float32 `[N, 3]` (the on-disk precision of particles and states).
pub fn write_points_f32(path: &Path, points: &[Point]) -> Result<()> {
    let flat: Vec<f32> = points
        .iter()
        .flat_map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect();
    write_array(path, &[points.len(), 3], &flat)
}
