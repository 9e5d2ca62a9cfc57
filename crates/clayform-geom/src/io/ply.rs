//! PLY point clouds and meshes: ASCII and binary little-endian, vertices with `x y z` and optional
//! `red green blue` (uchar) and `nx ny nz`, plus triangle faces for meshes. The files open in
//! Open3D (`o3d.io.read_point_cloud` / `read_triangle_mesh`) as they are.

use std::io::{BufRead, BufReader, Write};
use std::path::Path;

use super::write_atomically;
use crate::error::{GeomError, Result};
use crate::math::{Point, Real, Vector};
use crate::pointcloud::PointCloud;

/// Encoding of the body of a PLY file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlyFormat {
    /// Human-readable text.
    Ascii,
    /// Binary, little-endian (compact; what Open3D writes by default).
    BinaryLittleEndian,
}

/// Writes a point cloud (colours and normals if present).
pub fn write_ply(path: &Path, cloud: &PointCloud, format: PlyFormat) -> Result<()> {
    write_mesh_ply(path, cloud, &[], format)
}

/// Writes a triangle mesh: `cloud` holds the vertices, `faces` index into it.
pub fn write_mesh_ply(
    path: &Path,
    cloud: &PointCloud,
    faces: &[[u32; 3]],
    format: PlyFormat,
) -> Result<()> {
    cloud.check_consistent().map_err(|e| e.in_file(path))?;
    let n = cloud.len();
    if let Some(f) = faces.iter().find(|f| f.iter().any(|&i| i as usize >= n)) {
        return Err(GeomError::Invalid(format!(
            "{}: face {f:?} indexes past {n} vertices",
            path.display()
        )));
    }
    write_atomically(path, |w| {
        let fmt = match format {
            PlyFormat::Ascii => "ascii",
            PlyFormat::BinaryLittleEndian => "binary_little_endian",
        };
        writeln!(w, "ply\nformat {fmt} 1.0\ncomment written by clayform")?;
        writeln!(w, "element vertex {n}")?;
        writeln!(w, "property float x\nproperty float y\nproperty float z")?;
        if cloud.normals.is_some() {
            writeln!(w, "property float nx\nproperty float ny\nproperty float nz")?;
        }
        if cloud.colors.is_some() {
            writeln!(
                w,
                "property uchar red\nproperty uchar green\nproperty uchar blue"
            )?;
        }
        if !faces.is_empty() {
            writeln!(w, "element face {}", faces.len())?;
            writeln!(w, "property list uchar int vertex_indices")?;
        }
        writeln!(w, "end_header")?;
        for i in 0..n {
            let p = cloud.points[i];
            let mut floats = vec![p.x as f32, p.y as f32, p.z as f32];
            if let Some(nr) = &cloud.normals {
                floats.extend([nr[i].x as f32, nr[i].y as f32, nr[i].z as f32]);
            }
            let rgb = cloud.colors.as_ref().map(|c| c[i]);
            match format {
                PlyFormat::Ascii => {
                    let mut line: Vec<String> = floats.iter().map(|f| f.to_string()).collect();
                    if let Some(c) = rgb {
                        line.extend(c.iter().map(|b| b.to_string()));
                    }
                    writeln!(w, "{}", line.join(" "))?;
                }
                PlyFormat::BinaryLittleEndian => {
                    for f in floats {
                        w.write_all(&f.to_le_bytes())?;
                    }
                    if let Some(c) = rgb {
                        w.write_all(&c)?;
                    }
                }
            }
        }
        for f in faces {
            match format {
                PlyFormat::Ascii => writeln!(w, "3 {} {} {}", f[0], f[1], f[2])?,
                PlyFormat::BinaryLittleEndian => {
                    w.write_all(&[3u8])?;
                    for &i in f {
                        w.write_all(&(i as i32).to_le_bytes())?;
                    }
                }
            }
        }
        Ok(())
    })
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    fn decode(self, b: &[u8]) -> Real {
        match self {
            Scalar::I8 => b[0] as i8 as Real,
            Scalar::U8 => b[0] as Real,
            Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as Real,
            Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as Real,
            Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as Real,
            Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as Real,
            Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as Real,
            Scalar::F64 => f64::from_le_bytes(b[..8].try_into().expect("8 bytes")),
        }
    }
}

#[derive(Clone, Debug)]
enum Property {
    Scalar(String, Scalar),
    List(String, Scalar, Scalar),
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
}

/// A mesh read from PLY: vertices (with attributes) and triangles (polygons fanned).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlyMesh {
    /// Vertices.
    pub vertices: PointCloud,
    /// Triangles.
    pub faces: Vec<[u32; 3]>,
}

/// Reads the vertices of a PLY file as a point cloud.
pub fn read_ply(path: &Path) -> Result<PointCloud> {
    read_mesh_ply(path).map(|m| m.vertices)
}

/// Reads a PLY file's vertices and faces.
pub fn read_mesh_ply(path: &Path) -> Result<PlyMesh> {
    let file = std::fs::File::open(path).map_err(|e| GeomError::io(path, e))?;
    let mut r = BufReader::new(file);
    let bad = |m: String| GeomError::format(path, m);
    let (format, elements) = read_header(&mut r).map_err(bad)?;
    let mut body = Body::new(r, format);
    let mut mesh = PlyMesh::default();
    for el in &elements {
        let is_vertex = el.name == "vertex";
        let is_face = el.name == "face";
        let names: Vec<&str> = el
            .properties
            .iter()
            .map(|p| match p {
                Property::Scalar(n, _) | Property::List(n, _, _) => n.as_str(),
            })
            .collect();
        let col = |n: &str| names.iter().position(|&x| x == n);
        let xyz = [col("x"), col("y"), col("z")];
        let nrm = [col("nx"), col("ny"), col("nz")];
        let rgb = [col("red"), col("green"), col("blue")];
        if is_vertex && xyz.iter().any(Option::is_none) {
            return Err(bad("vertex element lacks x, y or z".into()));
        }
        let has_n = nrm.iter().all(Option::is_some);
        let has_c = rgb.iter().all(Option::is_some);
        let mut values = vec![0.0 as Real; el.properties.len()];
        for row in 0..el.count {
            let mut list: Vec<Real> = Vec::new();
            for (k, p) in el.properties.iter().enumerate() {
                let ctx = |e: String| bad(format!("{} {row}: {e}", el.name));
                match p {
                    Property::Scalar(_, t) => values[k] = body.scalar(*t).map_err(ctx)?,
                    Property::List(_, ct, t) => {
                        let len = body.scalar(*ct).map_err(ctx)?;
                        if !(0.0..=1e6).contains(&len) {
                            return Err(bad(format!("{} {row}: bad list length {len}", el.name)));
                        }
                        list.clear();
                        for _ in 0..len as usize {
                            list.push(body.scalar(*t).map_err(ctx)?);
                        }
                    }
                }
            }
            body.end_row()
                .map_err(|e| bad(format!("{} {row}: {e}", el.name)))?;
            if is_vertex {
                let g = |c: [Option<usize>; 3]| c.map(|i| values[i.expect("checked")]);
                let [x, y, z] = g(xyz);
                mesh.vertices.points.push(Point::new(x, y, z));
                if has_n {
                    let [a, b, c] = g(nrm);
                    mesh.vertices
                        .normals
                        .get_or_insert_with(Vec::new)
                        .push(Vector::new(a, b, c));
                }
                if has_c {
                    let [a, b, c] = g(rgb);
                    mesh.vertices
                        .colors
                        .get_or_insert_with(Vec::new)
                        .push([a as u8, b as u8, c as u8]);
                }
            } else if is_face && list.len() >= 3 {
                for t in 1..list.len() - 1 {
                    mesh.faces
                        .push([list[0] as u32, list[t] as u32, list[t + 1] as u32]);
                }
            }
        }
    }
    let n = mesh.vertices.len();
    if mesh
        .faces
        .iter()
        .any(|f| f.iter().any(|&i| i as usize >= n))
    {
        return Err(bad(format!("a face indexes past the {n} vertices")));
    }
    Ok(mesh)
}

fn read_header(r: &mut impl BufRead) -> std::result::Result<(PlyFormat, Vec<Element>), String> {
    let mut line = String::new();
    let mut next = |line: &mut String| -> std::result::Result<(), String> {
        line.clear();
        match r.read_line(line) {
            Ok(0) => Err("unexpected end of file in the header".into()),
            Ok(_) => Ok(()),
            Err(e) => Err(format!("unreadable header ({e})")),
        }
    };
    next(&mut line)?;
    if line.trim_end() != "ply" {
        return Err("not a PLY file (no 'ply' magic)".into());
    }
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        next(&mut line)?;
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["format", f, _] => {
                format = Some(match *f {
                    "ascii" => PlyFormat::Ascii,
                    "binary_little_endian" => PlyFormat::BinaryLittleEndian,
                    other => return Err(format!("unsupported PLY format {other}")),
                })
            }
            ["comment", ..] | ["obj_info", ..] | [] => {}
            ["element", name, count] => elements.push(Element {
                name: name.to_string(),
                count: count
                    .parse()
                    .map_err(|_| format!("bad element count '{count}'"))?,
                properties: Vec::new(),
            }),
            ["property", "list", ct, t, name] => {
                let el = elements.last_mut().ok_or("property before any element")?;
                let ct = Scalar::parse(ct).ok_or(format!("unknown type '{ct}'"))?;
                let t = Scalar::parse(t).ok_or(format!("unknown type '{t}'"))?;
                el.properties.push(Property::List(name.to_string(), ct, t));
            }
            ["property", t, name] => {
                let el = elements.last_mut().ok_or("property before any element")?;
                let t = Scalar::parse(t).ok_or(format!("unknown type '{t}'"))?;
                el.properties.push(Property::Scalar(name.to_string(), t));
            }
            ["end_header"] => break,
            _ => return Err(format!("unexpected header line '{}'", line.trim_end())),
        }
    }
    let format = format.ok_or("missing 'format' line")?;
    Ok((format, elements))
}

/// Reader of the body, one scalar at a time, in either encoding.
struct Body<R> {
    r: R,
    format: PlyFormat,
    tokens: std::vec::IntoIter<String>,
}

impl<R: BufRead> Body<R> {
    fn new(r: R, format: PlyFormat) -> Self {
        Body {
            r,
            format,
            tokens: Vec::new().into_iter(),
        }
    }

    fn scalar(&mut self, t: Scalar) -> std::result::Result<Real, String> {
        match self.format {
            PlyFormat::BinaryLittleEndian => {
                let mut buf = [0u8; 8];
                self.r
                    .read_exact(&mut buf[..t.size()])
                    .map_err(|_| "file truncated".to_string())?;
                Ok(t.decode(&buf))
            }
            PlyFormat::Ascii => {
                if self.tokens.len() == 0 {
                    let mut line = String::new();
                    loop {
                        line.clear();
                        let n = self
                            .r
                            .read_line(&mut line)
                            .map_err(|e| format!("unreadable ({e})"))?;
                        if n == 0 {
                            return Err("file truncated".into());
                        }
                        if !line.trim().is_empty() {
                            break;
                        }
                    }
                    self.tokens = line
                        .split_whitespace()
                        .map(str::to_string)
                        .collect::<Vec<_>>()
                        .into_iter();
                }
                let tok = self.tokens.next().expect("refilled");
                tok.parse::<Real>()
                    .map_err(|_| format!("'{tok}' is not a number"))
            }
        }
    }

    fn end_row(&mut self) -> std::result::Result<(), String> {
        if self.format == PlyFormat::Ascii && self.tokens.len() != 0 {
            return Err("too many values on the line".into());
        }
        Ok(())
    }
}
