//! Initial particles of the object: a prism filled by a jittered lattice (stratified sampling,
//! no clumps or holes) or uniformly at random, seeded.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::scene::{ObjectConfig, Sampling};

/// World-space particle positions of the object, exactly `object.particles` of them, the
/// bottom face at `floor_z + elevation`.
pub fn sample_object(object: &ObjectConfig, floor_z: f64) -> Vec<[f64; 3]> {
    let n = object.particles;
    let shape = &object.shape;
    let h = shape.height();
    let r = shape.footprint_radius();
    let (sin, cos) = object.rotation.sin_cos();
    let z0 = floor_z + object.elevation;
    let mut rng = ChaCha8Rng::seed_from_u64(object.seed);
    let place = |x: f64, y: f64, z: f64| {
        [
            object.center[0] + cos * x - sin * y,
            object.center[1] + sin * x + cos * y,
            z0 + z,
        ]
    };
    match object.sampling {
        Sampling::Random => {
            let mut out = Vec::with_capacity(n);
            while out.len() < n {
                let (x, y) = (rng.gen_range(-r..=r), rng.gen_range(-r..=r));
                if shape.footprint_contains(x, y) {
                    out.push(place(x, y, rng.gen_range(0.0..h)));
                }
            }
            out
        }
        Sampling::JitteredGrid => {
            // Lattice spacing for n points in the volume, shrunk until the lattice holds ≥ n
            // cells; the surplus is dropped at random so the density stays uniform.
            let volume = shape.area() * h;
            let mut s = (volume / n as f64).cbrt();
            loop {
                let nx = (2.0 * r / s).ceil() as i64;
                let nz = (h / s).floor().max(1.0) as i64;
                let sz = h / nz as f64;
                let mut cells = Vec::new();
                for i in 0..nx {
                    for j in 0..nx {
                        let (x, y) = (-r + (i as f64 + 0.5) * s, -r + (j as f64 + 0.5) * s);
                        if shape.footprint_contains(x, y) {
                            for k in 0..nz {
                                cells.push((x, y, (k as f64 + 0.5) * sz));
                            }
                        }
                    }
                }
                if cells.len() >= n {
                    // Partial Fisher–Yates: a uniformly random subset of n cells.
                    for i in 0..n {
                        let j = rng.gen_range(i..cells.len());
                        cells.swap(i, j);
                    }
                    cells.truncate(n);
                    // Restore lattice order so that particle indices are spatially coherent.
                    cells.sort_by(|a, b| {
                        a.0.total_cmp(&b.0)
                            .then(a.1.total_cmp(&b.1))
                            .then(a.2.total_cmp(&b.2))
                    });
                    return cells
                        .into_iter()
                        .map(|(x, y, z)| {
                            loop {
                                let jx = x + rng.gen_range(-0.5..0.5) * s;
                                let jy = y + rng.gen_range(-0.5..0.5) * s;
                                let jz = (z + rng.gen_range(-0.5..0.5) * sz).clamp(0.0, h);
                                // Jitter never leaves the footprint.
                                if shape.footprint_contains(jx, jy) {
                                    break place(jx, jy, jz);
                                }
                            }
                        })
                        .collect();
                }
                s *= 0.98;
            }
        }
    }
}

/// Parses a material colour: "blue", "pink", "yellow" or "#rrggbb".
pub fn parse_color(name: &str) -> Result<[u8; 3], String> {
    Ok(match name {
        "blue" => [40, 90, 210],
        "pink" => [235, 120, 170],
        "yellow" => [240, 205, 50],
        hex if hex.len() == 7 && hex.starts_with('#') => {
            let byte = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16);
            match (byte(1), byte(3), byte(5)) {
                (Ok(r), Ok(g), Ok(b)) => [r, g, b],
                _ => return Err(format!("'{name}' is not a #rrggbb colour")),
            }
        }
        other => {
            return Err(format!(
                "unknown colour '{other}' (blue, pink, yellow or #rrggbb)"
            ));
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Shape;

    fn object(shape: Shape, sampling: Sampling) -> ObjectConfig {
        ObjectConfig {
            shape,
            center: [0.01, -0.02],
            rotation: 0.4,
            elevation: 0.0,
            particles: 5000,
            sampling,
            seed: 3,
        }
    }

    #[test]
    fn exact_count_inside_the_shape_and_deterministic() {
        let shapes = [
            Shape::Box {
                size: [0.07, 0.05, 0.025],
            },
            Shape::Cylinder {
                radius: 0.03,
                height: 0.02,
            },
            Shape::Triangle {
                side: 0.06,
                height: 0.02,
            },
            Shape::Polygon {
                vertices: vec![
                    [-0.03, -0.03],
                    [0.03, -0.02],
                    [0.01, 0.0],
                    [0.03, 0.03],
                    [-0.02, 0.02],
                ],
                height: 0.02,
            },
        ];
        for shape in shapes {
            for sampling in [Sampling::JitteredGrid, Sampling::Random] {
                let o = object(shape.clone(), sampling);
                let pts = sample_object(&o, 0.0);
                assert_eq!(pts.len(), 5000);
                let (s, c) = (-o.rotation).sin_cos();
                for p in &pts {
                    let (x, y) = (p[0] - o.center[0], p[1] - o.center[1]);
                    let (lx, ly) = (c * x - s * y, s * x + c * y);
                    assert!(o.shape.footprint_contains(lx, ly), "{shape:?} {p:?}");
                    assert!(p[2] >= 0.0 && p[2] <= o.shape.height());
                }
                assert_eq!(pts, sample_object(&o, 0.0));
            }
        }
    }

    #[test]
    fn jittered_grid_is_uniform() {
        // Octant counts of a box are within a few percent of each other.
        let o = ObjectConfig {
            center: [0.0, 0.0],
            rotation: 0.0,
            ..object(
                Shape::Box {
                    size: [0.1, 0.1, 0.1],
                },
                Sampling::JitteredGrid,
            )
        };
        let pts = sample_object(&o, 0.0);
        let mut count = [0usize; 8];
        for p in &pts {
            let k = (p[0] > 0.0) as usize + 2 * (p[1] > 0.0) as usize + 4 * (p[2] > 0.05) as usize;
            count[k] += 1;
        }
        let (lo, hi) = (count.iter().min().unwrap(), count.iter().max().unwrap());
        assert!((*hi as f64) < 1.08 * *lo as f64, "{count:?}");
    }

    #[test]
    fn colours() {
        assert_eq!(parse_color("#ff0080").unwrap(), [255, 0, 128]);
        assert!(parse_color("purple").is_err());
        assert!(parse_color("#ff00").is_err());
    }
}
