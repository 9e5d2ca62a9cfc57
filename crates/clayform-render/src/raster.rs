//! The per-camera framebuffer and the two primitives drawn into it: triangle meshes (z-buffered,
//! perspective-correct) and capsules (ray-cast exactly, so the fingers' depth is analytic).

use clayform_geom::Camera;

use crate::surface::Mesh;

/// What a pixel shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Label {
    /// Nothing: the room behind the platform (no depth return).
    Background = 0,
    /// The plasticine's surface.
    Plasticine = 1,
    /// A finger.
    Finger = 2,
    /// The platform's aluminium frame.
    Frame = 3,
}

/// Depth (camera z, m; `f32::INFINITY` where nothing was hit), world normal and label per pixel.
pub struct Framebuffer {
    /// Width (pixels).
    pub width: usize,
    /// Height (pixels).
    pub height: usize,
    /// Camera-frame z of the nearest surface (m).
    pub depth: Vec<f32>,
    /// Unit world normal of that surface.
    pub normal: Vec<[f32; 3]>,
    /// What it is.
    pub label: Vec<Label>,
}

/// A camera reduced to what the inner loops need, in f32.
#[derive(Clone, Copy, Debug)]
pub struct CamF {
    /// Camera-from-world rotation, row-major.
    pub r: [[f32; 3]; 3],
    /// Camera centre (world).
    pub c: [f32; 3],
    /// Intrinsics.
    pub fx: f32,
    /// Intrinsics.
    pub fy: f32,
    /// Intrinsics.
    pub cx: f32,
    /// Intrinsics.
    pub cy: f32,
}

/// Nearest depth drawn (m): geometry closer than this to the camera is clipped.
pub const NEAR: f32 = 0.01;

impl CamF {
    /// From a geometry camera.
    pub fn new(cam: &Camera) -> CamF {
        let m = cam.extrinsics.rotation.inverse().to_rotation_matrix();
        let m = m.matrix();
        let c = cam.centre();
        let k = &cam.intrinsics;
        CamF {
            r: std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)] as f32)),
            c: [c.x as f32, c.y as f32, c.z as f32],
            fx: k.fx as f32,
            fy: k.fy as f32,
            cx: k.cx as f32,
            cy: k.cy as f32,
        }
    }

    /// World point → camera frame.
    #[inline]
    pub fn to_cam(&self, p: [f32; 3]) -> [f32; 3] {
        let d = [p[0] - self.c[0], p[1] - self.c[1], p[2] - self.c[2]];
        std::array::from_fn(|i| self.r[i][0] * d[0] + self.r[i][1] * d[1] + self.r[i][2] * d[2])
    }

    /// Camera-frame direction → world frame.
    #[inline]
    pub fn to_world_dir(&self, d: [f32; 3]) -> [f32; 3] {
        std::array::from_fn(|j| self.r[0][j] * d[0] + self.r[1][j] * d[1] + self.r[2][j] * d[2])
    }

    /// Unnormalised camera-frame ray through pixel `(u, v)` with unit z: the ray parameter is
    /// the depth.
    #[inline]
    pub fn ray_cam(&self, u: f32, v: f32) -> [f32; 3] {
        [(u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0]
    }
}

impl Framebuffer {
    /// An empty framebuffer.
    pub fn new(width: usize, height: usize) -> Self {
        Framebuffer {
            width,
            height,
            depth: vec![f32::INFINITY; width * height],
            normal: vec![[0.0; 3]; width * height],
            label: vec![Label::Background; width * height],
        }
    }

    /// Z-buffers a triangle mesh (perspective-correct depth and normals; no culling, so open
    /// meshes render from both sides).
    pub fn draw_mesh(&mut self, cam: &CamF, mesh: &Mesh, label: Label) {
        let proj: Vec<[f32; 3]> = mesh
            .positions
            .iter()
            .map(|&p| {
                let q = cam.to_cam(p);
                [
                    cam.fx * q[0] / q[2] + cam.cx,
                    cam.fy * q[1] / q[2] + cam.cy,
                    q[2],
                ]
            })
            .collect();
        let (w, h) = (self.width as i64, self.height as i64);
        for t in &mesh.triangles {
            let [a, b, c] = t.map(|i| proj[i as usize]);
            if a[2] < NEAR || b[2] < NEAR || c[2] < NEAR {
                continue;
            }
            let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
            if area.abs() < 1e-12 {
                continue;
            }
            let x0 = (a[0].min(b[0]).min(c[0]).ceil() as i64).max(0);
            let x1 = (a[0].max(b[0]).max(c[0]).floor() as i64).min(w - 1);
            let y0 = (a[1].min(b[1]).min(c[1]).ceil() as i64).max(0);
            let y1 = (a[1].max(b[1]).max(c[1]).floor() as i64).min(h - 1);
            if x0 > x1 || y0 > y1 {
                continue;
            }
            let inv = 1.0 / area;
            let iz = [1.0 / a[2], 1.0 / b[2], 1.0 / c[2]];
            let [na, nb, nc] = t.map(|i| mesh.normals[i as usize]);
            for y in y0..=y1 {
                let py = y as f32;
                for x in x0..=x1 {
                    let px = x as f32;
                    let w0 = ((c[0] - b[0]) * (py - b[1]) - (c[1] - b[1]) * (px - b[0])) * inv;
                    let w1 = ((a[0] - c[0]) * (py - c[1]) - (a[1] - c[1]) * (px - c[0])) * inv;
                    let w2 = 1.0 - w0 - w1;
                    // A hair of slack so that pixel centres on shared edges are never missed.
                    if w0 < -1e-6 || w1 < -1e-6 || w2 < -1e-6 {
                        continue;
                    }
                    let inv_z = w0 * iz[0] + w1 * iz[1] + w2 * iz[2];
                    let z = 1.0 / inv_z;
                    let k = (y * w + x) as usize;
                    if z < self.depth[k] {
                        self.depth[k] = z;
                        let (p0, p1, p2) = (w0 * iz[0] * z, w1 * iz[1] * z, w2 * iz[2] * z);
                        let n: [f32; 3] =
                            std::array::from_fn(|i| p0 * na[i] + p1 * nb[i] + p2 * nc[i]);
                        self.normal[k] = normalize(n);
                        self.label[k] = label;
                    }
                }
            }
        }
    }

    /// Ray-casts a capsule (segment `a`–`b`, radius `r`, world) over its screen bounding box.
    pub fn draw_capsule(&mut self, cam: &CamF, a: [f32; 3], b: [f32; 3], r: f32, label: Label) {
        let (pa, pb) = (cam.to_cam(a), cam.to_cam(b));
        let (w, h) = (self.width as i64, self.height as i64);
        // Screen box of the capsule's camera-frame bounding box; the whole image when it
        // reaches behind the camera.
        let lo: [f32; 3] = std::array::from_fn(|i| pa[i].min(pb[i]) - r);
        let hi: [f32; 3] = std::array::from_fn(|i| pa[i].max(pb[i]) + r);
        if hi[2] < NEAR {
            return;
        }
        let (mut x0, mut x1, mut y0, mut y1) = (0, w - 1, 0, h - 1);
        if lo[2] > NEAR {
            let mut u = (f32::INFINITY, f32::NEG_INFINITY);
            let mut v = (f32::INFINITY, f32::NEG_INFINITY);
            for corner in 0..8 {
                let q = [
                    if corner & 1 == 0 { lo[0] } else { hi[0] },
                    if corner & 2 == 0 { lo[1] } else { hi[1] },
                    if corner & 4 == 0 { lo[2] } else { hi[2] },
                ];
                let (pu, pv) = (cam.fx * q[0] / q[2] + cam.cx, cam.fy * q[1] / q[2] + cam.cy);
                u = (u.0.min(pu), u.1.max(pu));
                v = (v.0.min(pv), v.1.max(pv));
            }
            x0 = (u.0.floor() as i64).max(0);
            x1 = (u.1.ceil() as i64).min(w - 1);
            y0 = (v.0.floor() as i64).max(0);
            y1 = (v.1.ceil() as i64).min(h - 1);
        }
        for y in y0..=y1 {
            for x in x0..=x1 {
                let d = cam.ray_cam(x as f32, y as f32);
                let len = (d[0] * d[0] + d[1] * d[1] + 1.0).sqrt();
                let dn = d.map(|c| c / len);
                let Some(t) = ray_capsule(dn, pa, pb, r) else {
                    continue;
                };
                let z = t / len;
                let k = (y * w + x) as usize;
                if z >= NEAR && z < self.depth[k] {
                    self.depth[k] = z;
                    let p = dn.map(|c| c * t);
                    self.normal[k] = cam.to_world_dir(capsule_normal(p, pa, pb, r));
                    self.label[k] = label;
                }
            }
        }
    }
}

#[inline]
fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Unit vector along `v` (`v` itself when zero).
#[inline]
pub fn normalize(v: [f32; 3]) -> [f32; 3] {
    let l = dot(v, v).sqrt();
    if l > 0.0 { v.map(|c| c / l) } else { v }
}

/// First hit of the ray `t·d` (from the origin, `d` unit) with the capsule: the cylinder
/// around the segment's interior, else the nearer end sphere.
fn ray_capsule(d: [f32; 3], pa: [f32; 3], pb: [f32; 3], r: f32) -> Option<f32> {
    let ba = sub(pb, pa);
    let oa = pa.map(|c| -c);
    let baba = dot(ba, ba);
    let bard = dot(ba, d);
    let baoa = dot(ba, oa);
    let rdoa = dot(d, oa);
    let oaoa = dot(oa, oa);
    let a = baba - bard * bard;
    let b = baba * rdoa - baoa * bard;
    let c = baba * oaoa - baoa * baoa - r * r * baba;
    let mut best: Option<f32> = None;
    if a > 1e-12 * baba {
        let disc = b * b - a * c;
        if disc >= 0.0 {
            let t = (-b - disc.sqrt()) / a;
            let y = baoa + t * bard;
            if t > 0.0 && y > 0.0 && y < baba {
                best = Some(t);
            }
        }
    }
    // The end spheres: whichever is hit first (the cylinder hit, if any, is always nearer
    // than a sphere hit behind it on the same surface, but a sphere may be nearer).
    for centre in [pa, pb] {
        let oc = centre.map(|c| -c);
        let bq = dot(d, oc);
        let cq = dot(oc, oc) - r * r;
        let disc = bq * bq - cq;
        if disc >= 0.0 {
            let t = -bq - disc.sqrt();
            if t > 0.0 && best.is_none_or(|b| t < b) {
                best = Some(t);
            }
        }
    }
    best
}

fn capsule_normal(p: [f32; 3], pa: [f32; 3], pb: [f32; 3], r: f32) -> [f32; 3] {
    let ba = sub(pb, pa);
    let pq = sub(p, pa);
    let h = (dot(pq, ba) / dot(ba, ba).max(1e-30)).clamp(0.0, 1.0);
    normalize(std::array::from_fn(|i| (pq[i] - h * ba[i]) / r))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ray_capsule_matches_distance_definition() {
        // Brute force: march along the ray and find where the distance to the segment = r.
        let (pa, pb, r) = ([0.02, -0.01, 0.3], [-0.01, 0.03, 0.35], 0.01f32);
        let seg_dist = |p: [f32; 3]| {
            let ba = sub(pb, pa);
            let h = (dot(sub(p, pa), ba) / dot(ba, ba)).clamp(0.0, 1.0);
            let q: [f32; 3] = std::array::from_fn(|i| pa[i] + h * ba[i]);
            dot(sub(p, q), sub(p, q)).sqrt()
        };
        let mut hits = 0;
        for iu in -20..=20 {
            for iv in -20..=20 {
                let d = normalize([iu as f32 * 0.003, iv as f32 * 0.003, 1.0]);
                let mut brute = None;
                let mut closest = f32::INFINITY;
                let mut t = 0.2f32;
                while t < 0.5 {
                    let dist = seg_dist(d.map(|c| c * t));
                    closest = closest.min(dist);
                    if dist <= r && brute.is_none() {
                        brute = Some(t);
                    }
                    t += 1e-5;
                }
                if (closest - r).abs() < 1e-5 {
                    // Tangent rays: hit or miss is below f32 resolution.
                    continue;
                }
                match (ray_capsule(d, pa, pb, r), brute) {
                    (Some(a), Some(b)) => {
                        hits += 1;
                        assert!((a - b).abs() < 3e-5, "{a} vs {b}");
                    }
                    (None, None) => {}
                    (a, b) => panic!("{a:?} vs {b:?} at {iu},{iv}"),
                }
            }
        }
        assert!(hits > 50);
    }
}
