//! File formats: round trips, independent decoders (Python's numpy and a PNG/PLY parse by hand
//! where Python is absent), and one-line errors naming the file.

use std::path::{Path, PathBuf};
use std::process::Command;

use clayform_geom::io::npy::{self, read_array, read_array_shaped, write_array, write_points_f32};
use clayform_geom::io::ply::{PlyFormat, read_mesh_ply, read_ply, write_mesh_ply, write_ply};
use clayform_geom::io::png::{DepthImage, RgbImage, read_depth, read_rgb, write_depth, write_rgb};
use clayform_geom::io::read_point_set;
use clayform_geom::{Point, PointCloud, Vector};

#[path = "../../../tests/common/scratch.rs"]
mod scratch;

fn tmp(name: &str) -> PathBuf {
    scratch::path("geom-formats", name)
}

fn numpy() -> Option<()> {
    let ok = Command::new("python3")
        .args(["-c", "import numpy"])
        .output()
        .ok()?
        .status
        .success();
    ok.then_some(())
}

fn python(code: &str) -> String {
    let out = Command::new("python3").args(["-c", code]).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap().trim().to_string()
}

fn cloud() -> PointCloud {
    let points: Vec<Point> = (0..17)
        .map(|i| Point::new(i as f64 * 0.25, -(i as f64) * 0.5, 1.0 + i as f64))
        .collect();
    PointCloud {
        colors: Some((0..17).map(|i| [i as u8, 255 - i as u8, 7]).collect()),
        normals: Some(
            (0..17)
                .map(|i| Vector::new(0.0, (i % 2) as f64, 1.0))
                .collect(),
        ),
        points,
    }
}

#[test]
fn npy_round_trips_each_dtype_and_checks_shape() {
    let p = tmp("a.npy");
    write_array::<f32>(&p, &[2, 3], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.5]).unwrap();
    let a = read_array::<f32>(&p).unwrap();
    assert_eq!(a.shape, vec![2, 3]);
    assert_eq!(a.data[5], 6.5);
    assert_eq!(read_points(&p).len(), 2);
    let e = read_array::<u8>(&p).unwrap_err().to_string();
    assert!(e.contains("a.npy") && e.contains("dtype"), "{e}");
    let e = read_array_shaped::<f32>(&p, &[Some(3), None])
        .unwrap_err()
        .to_string();
    assert!(e.contains("shape [2, 3]"), "{e}");

    let q = tmp("b.npy");
    let grid: Vec<u8> = (0..(4 * 5 * 6)).map(|i| (i % 251) as u8).collect();
    write_array(&q, &[4, 5, 6], &grid).unwrap();
    assert_eq!(read_array::<u8>(&q).unwrap().data, grid);
    let r = tmp("c.npy");
    write_array::<f64>(&r, &[1, 3], &[0.1, 0.2, 0.3]).unwrap();
    assert_eq!(read_points(&r)[0], Point::new(0.1, 0.2, 0.3));

    if numpy().is_some() {
        let got = python(&format!(
            "import numpy as np; a=np.load('{}'); b=np.load('{}'); print(a.dtype, a.shape, a[1,2], b.dtype, b.shape, int(b[3,4,5]))",
            p.display(),
            q.display()
        ));
        assert_eq!(
            got,
            format!("float32 (2, 3) 6.5 uint8 (4, 5, 6) {}", grid[119])
        );
    }
}

fn read_points(p: &Path) -> Vec<Point> {
    npy::read_points(p).unwrap()
}

#[test]
fn bad_npy_files_give_one_line_errors_naming_the_file() {
    let p = tmp("pts.npy");
    write_points_f32(&p, &[Point::new(1.0, 2.0, 3.0), Point::new(4.0, 5.0, 6.0)]).unwrap();
    // Truncated: drop the last 5 bytes.
    let bytes = std::fs::read(&p).unwrap();
    let t = tmp("truncated.npy");
    std::fs::write(&t, &bytes[..bytes.len() - 5]).unwrap();
    let e = read_point_set(&t).unwrap_err().to_string();
    assert!(
        e.contains("truncated.npy") && e.contains("truncated"),
        "{e}"
    );
    // Wrong shape.
    let w = tmp("wrong.npy");
    write_array::<f32>(&w, &[3, 2], &[0.0; 6]).unwrap();
    let e = read_point_set(&w).unwrap_err().to_string();
    assert!(e.contains("wrong.npy") && e.contains("[N, 3]"), "{e}");
    // Wrong dtype.
    let d = tmp("dtype.npy");
    write_array::<u8>(&d, &[1, 3], &[1, 2, 3]).unwrap();
    let e = read_point_set(&d).unwrap_err().to_string();
    assert!(e.contains("dtype.npy") && e.contains("uint8"), "{e}");
    // Non-finite and empty.
    let n = tmp("nan.npy");
    write_array::<f32>(&n, &[2, 3], &[0.0, 0.0, 0.0, f32::INFINITY, 0.0, 0.0]).unwrap();
    let e = read_point_set(&n).unwrap_err().to_string();
    assert!(e.contains("nan.npy") && e.contains("point 1"), "{e}");
    let z = tmp("empty.npy");
    write_array::<f32>(&z, &[0, 3], &[]).unwrap();
    let e = read_point_set(&z).unwrap_err().to_string();
    assert!(e.contains("empty.npy") && e.contains("empty"), "{e}");
    // Not a .npy at all.
    let g = tmp("garbage.npy");
    std::fs::write(&g, b"hello").unwrap();
    let e = read_point_set(&g).unwrap_err().to_string();
    assert!(e.contains("garbage.npy"), "{e}");
    assert!(!e.contains('\n'));
}

#[test]
fn ply_round_trips_in_both_encodings() {
    let c = cloud();
    for (fmt, name) in [
        (PlyFormat::Ascii, "a.ply"),
        (PlyFormat::BinaryLittleEndian, "b.ply"),
    ] {
        let p = tmp(name);
        write_ply(&p, &c, fmt).unwrap();
        let back = read_ply(&p).unwrap();
        assert_eq!(back.colors, c.colors);
        for (a, b) in back.points.iter().zip(&c.points) {
            assert!((a - b).norm() < 1e-5);
        }
        assert_eq!(back.normals.as_ref().unwrap().len(), 17);
    }
    let m = tmp("mesh.ply");
    let faces = [[0u32, 1, 2], [2, 3, 4]];
    write_mesh_ply(&m, &c, &faces, PlyFormat::BinaryLittleEndian).unwrap();
    let mesh = read_mesh_ply(&m).unwrap();
    assert_eq!(mesh.faces, faces.to_vec());
    assert!(write_mesh_ply(&m, &c, &[[0, 1, 17]], PlyFormat::Ascii).is_err());
}

#[test]
fn ply_is_read_by_an_independent_parser() {
    // Parse the binary file by hand from the PLY spec: header lines, then 15-byte records.
    let p = tmp("spec.ply");
    let c = cloud();
    write_ply(&p, &c, PlyFormat::BinaryLittleEndian).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    let header = std::str::from_utf8(&bytes[..end]).unwrap();
    assert!(header.starts_with("ply\nformat binary_little_endian 1.0\n"));
    assert!(header.contains("element vertex 17\n"));
    let rec = 4 * 6 + 3;
    assert_eq!(bytes.len() - end, 17 * rec);
    let r = &bytes[end + 3 * rec..end + 4 * rec];
    let f = |o: usize| f32::from_le_bytes(r[o..o + 4].try_into().unwrap());
    assert_eq!((f(0), f(4), f(8)), (0.75, -1.5, 4.0));
    assert_eq!(&r[24..27], &[3, 252, 7]);
}

#[test]
fn ply_is_read_by_python_plyfile() {
    // plyfile (a pure-Python PLY reader, installed by .ci/run) reads both encodings as written.
    let has = Command::new("python3")
        .args(["-c", "import plyfile, numpy"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !has {
        eprintln!("plyfile not installed: skipping the Python cross-check");
        return;
    }
    let c = cloud();
    for (fmt, name) in [
        (PlyFormat::Ascii, "py_a.ply"),
        (PlyFormat::BinaryLittleEndian, "py_b.ply"),
    ] {
        let p = tmp(name);
        write_mesh_ply(&p, &c, &[[0, 1, 2]], fmt).unwrap();
        let got = python(&format!(
            "from plyfile import PlyData; d = PlyData.read('{}'); v = d['vertex']; f = d['face']; \
             print(len(v), float(v['x'][3]), float(v['y'][3]), int(v['green'][3]), float(v['nz'][0]), [int(i) for i in f['vertex_indices'][0]])",
            p.display()
        ));
        assert_eq!(got, "17 0.75 -1.5 252 1.0 [0, 1, 2]", "{name}");
    }
}

#[test]
fn bad_ply_files_are_refused() {
    let p = tmp("bad.ply");
    std::fs::write(&p, "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 1\n").unwrap();
    let e = read_ply(&p).unwrap_err().to_string();
    assert!(e.contains("bad.ply") && e.contains("truncated"), "{e}");
    std::fs::write(
        &p,
        "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n0\n",
    )
    .unwrap();
    let e = read_ply(&p).unwrap_err().to_string();
    assert!(e.contains("lacks x, y or z"), "{e}");
    std::fs::write(&p, "not a ply").unwrap();
    assert!(read_ply(&p).unwrap_err().to_string().contains("magic"));
}

#[test]
fn png_round_trips_rgb_and_16_bit_depth() {
    let rgb = RgbImage {
        width: 5,
        height: 3,
        data: (0..45).map(|i| (i * 5) as u8).collect(),
    };
    let p = tmp("rgb.png");
    write_rgb(&p, &rgb).unwrap();
    assert_eq!(read_rgb(&p).unwrap(), rgb);
    let depth = DepthImage {
        width: 4,
        height: 2,
        data: vec![0, 1, 255, 256, 1000, 4095, 65535, 300],
    };
    let d = tmp("depth.png");
    write_depth(&d, &depth).unwrap();
    assert_eq!(read_depth(&d).unwrap(), depth);
    // A colour image is not a depth map.
    let e = read_depth(&p).unwrap_err().to_string();
    assert!(e.contains("rgb.png") && e.contains("16-bit"), "{e}");
    // PNG signature and IHDR (bit depth 16, colour type 0) per the PNG spec.
    let bytes = std::fs::read(&d).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(&bytes[12..16], b"IHDR");
    assert_eq!((bytes[24], bytes[25]), (16, 0));
    if numpy().is_some() {
        // Python's zlib inflates the IDAT stream: an independent decoder for the pixels.
        let code = format!(
            r#"
import zlib, struct
b = open('{}', 'rb').read()
i, idat = 8, b''
while i < len(b):
    n = struct.unpack('>I', b[i:i+4])[0]; t = b[i+4:i+8]
    if t == b'IDAT': idat += b[i+8:i+8+n]
    i += 12 + n
raw = zlib.decompress(idat)
w, h, bpp = 4, 2, 2
rows, prev = [], bytearray(w * bpp)
for r in range(h):
    f = raw[r*(w*bpp+1)]; line = bytearray(raw[r*(w*bpp+1)+1:(r+1)*(w*bpp+1)])
    for x in range(len(line)):
        a = line[x-bpp] if x >= bpp else 0; up = prev[x]; c = prev[x-bpp] if x >= bpp else 0
        if f == 1: line[x] = (line[x] + a) & 255
        elif f == 2: line[x] = (line[x] + up) & 255
        elif f == 3: line[x] = (line[x] + (a + up) // 2) & 255
        elif f == 4:
            p = a + up - c; pa, pb, pc = abs(p-a), abs(p-up), abs(p-c)
            pr = a if pa <= pb and pa <= pc else (up if pb <= pc else c)
            line[x] = (line[x] + pr) & 255
    rows.append(line); prev = line
print(' '.join(str(struct.unpack('>H', bytes(l[k:k+2]))[0]) for l in rows for k in range(0, w*bpp, 2)))
"#,
            d.display()
        );
        assert_eq!(python(&code), "0 1 255 256 1000 4095 65535 300");
    }
}

#[test]
fn writes_leave_no_partial_files() {
    let p = tmp("sub-does-not-exist/x.npy");
    assert!(write_array::<f32>(&p, &[1], &[1.0]).is_err());
    assert!(!p.exists());
    // A folder of its own: the other tests write into tmp()'s folder at the same time, and
    // their temporaries in flight are not this write's leftovers.
    let dir = tmp("no-partials/x.npy");
    std::fs::create_dir_all(dir.parent().unwrap()).unwrap();
    write_array::<f32>(&dir, &[1], &[1.0]).unwrap();
    let leftovers: Vec<_> = std::fs::read_dir(dir.parent().unwrap())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".partial-"))
        .collect();
    assert!(leftovers.is_empty());
}
