//! The metrics reproduce scipy's reference values (tests/data/metrics.json) to 1e-6 relative.

use clayform_geom::Point;
use clayform_geom::metrics::{DcdParams, chamfer, dcd, distances, emd};
use serde_json::Value;

fn points(v: &Value) -> Vec<Point> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let c: Vec<f64> = p
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            Point::new(c[0], c[1], c[2])
        })
        .collect()
}

fn close(got: f64, want: f64, what: &str, case: usize) {
    let tol = 1e-6 * want.abs().max(1e-12);
    assert!(
        (got - want).abs() <= tol,
        "case {case} {what}: got {got:.15e}, scipy {want:.15e}"
    );
}

#[test]
fn every_reference_case_is_reproduced() {
    let text = include_str!("data/metrics.json");
    let doc: Value = serde_json::from_str(text).unwrap();
    let cases = doc["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 24);
    let mut emd_cases = 0;
    for (i, c) in cases.iter().enumerate() {
        let a = points(&c["a"]);
        let b = points(&c["b"]);
        let params = DcdParams {
            alpha: c["alpha"].as_f64().unwrap(),
            lambda: c["lambda"].as_f64().unwrap(),
        };
        close(chamfer(&a, &b).unwrap(), c["cd"].as_f64().unwrap(), "cd", i);
        close(
            dcd(&a, &b, params).unwrap(),
            c["dcd"].as_f64().unwrap(),
            "dcd",
            i,
        );
        let all = distances(&a, &b, params).unwrap();
        close(all.cd, c["cd"].as_f64().unwrap(), "cd (combined)", i);
        close(all.dcd, c["dcd"].as_f64().unwrap(), "dcd (combined)", i);
        match c.get("emd").and_then(Value::as_f64) {
            Some(want) => {
                emd_cases += 1;
                let e = emd(&a, &b).unwrap();
                close(e.value, want, "emd", i);
                close(all.emd.unwrap(), want, "emd (combined)", i);
                // The assignment is a permutation.
                let mut seen = vec![false; b.len()];
                assert!(
                    e.assignment
                        .iter()
                        .all(|&j| !std::mem::replace(&mut seen[j], true))
                );
            }
            None => {
                assert_ne!(a.len(), b.len(), "case {i}: EMD missing for equal sizes");
                assert!(all.emd.is_none());
                assert!(emd(&a, &b).is_err());
            }
        }
    }
    assert!(emd_cases >= 10);
}

#[test]
fn metrics_are_symmetric_and_zero_on_identical_sets() {
    let a: Vec<Point> = (0..50)
        .map(|i| {
            let t = i as f64;
            Point::new((t * 0.37).sin(), (t * 0.71).cos(), (t * 0.13).fract())
        })
        .collect();
    let b: Vec<Point> = a.iter().map(|p| Point::new(p.y, p.z, p.x + 0.01)).collect();
    let p = DcdParams::eval();
    assert!((chamfer(&a, &b).unwrap() - chamfer(&b, &a).unwrap()).abs() < 1e-15);
    assert!((dcd(&a, &b, p).unwrap() - dcd(&b, &a, p).unwrap()).abs() < 1e-15);
    assert!((emd(&a, &b).unwrap().value - emd(&b, &a).unwrap().value).abs() < 1e-12);
    assert_eq!(chamfer(&a, &a).unwrap(), 0.0);
    assert_eq!(emd(&a, &a).unwrap().value, 0.0);
    // A shifted copy: every distance equals the shift.
    let s: Vec<Point> = a
        .iter()
        .map(|p| p + clayform_geom::Vector::new(0.0, 0.0, 1e-3))
        .collect();
    assert!((emd(&a, &s).unwrap().value - 1e-3).abs() < 1e-12);
}

#[test]
fn empty_and_non_finite_sets_are_refused() {
    let a = vec![Point::new(0.0, 0.0, 0.0)];
    assert!(chamfer(&a, &[]).is_err());
    let nan = vec![Point::new(f64::NAN, 0.0, 0.0)];
    let e = chamfer(&a, &nan).unwrap_err().to_string();
    assert!(e.contains("non-finite"), "{e}");
    assert!(
        dcd(
            &a,
            &a,
            DcdParams {
                alpha: -1.0,
                lambda: 0.5
            }
        )
        .is_err()
    );
}
