//! `clayform eval ranking` as a user runs it (issues #31, #32): on a suite of one reachable goal,
//! two states and three candidate grips, every model's rank correlation is the one worked out
//! by hand from the losses it wrote; bad input is refused in one line.

mod common;
use common::{ok, run, s, tmp};
use std::path::Path;
use std::process::Output;

/// Spearman's ρ of three or more distinct values, by the textbook formula
/// 1 − 6·Σd² / (n(n² − 1)).
fn spearman_by_hand(a: &[f64], b: &[f64]) -> f64 {
    let rank = |v: &[f64]| -> Vec<f64> {
        v.iter()
            .map(|x| 1.0 + v.iter().filter(|y| *y < x).count() as f64)
            .collect()
    };
    let (ra, rb) = (rank(a), rank(b));
    let n = a.len() as f64;
    let d2: f64 = ra.iter().zip(&rb).map(|(x, y)| (x - y).powi(2)).sum();
    1.0 - 6.0 * d2 / (n * (n * n - 1.0))
}

/// `clayform eval ranking --suite SUITE --states N --grips M [--variants V] --out OUT --json`.
fn rank(suite: &Path, states: &str, grips: &str, variants: Option<&str>, out: &Path) -> Output {
    rank_with(suite, states, grips, variants, out, &[])
}

/// [`rank`] with further arguments.
fn rank_with(
    suite: &Path,
    states: &str,
    grips: &str,
    variants: Option<&str>,
    out: &Path,
    extra: &[&str],
) -> Output {
    let mut args = vec![
        "eval",
        "ranking",
        "--suite",
        s(suite),
        "--states",
        states,
        "--grips",
        grips,
    ];
    if let Some(v) = variants {
        args.extend(["--variants", v]);
    }
    args.extend(["--out", s(out), "--json"]);
    args.extend_from_slice(extra);
    run(&args)
}

#[test]
fn ranking_correlations_match_the_losses_it_wrote() {
    let dir = tmp("cli-ranking", "r");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let suite = dir.join("suite.toml");
    std::fs::write(
        &suite,
        "[[goal]]\nname = \"X\"\ngoal = \"X\"\n\n[[goal]]\nname = \"one\"\nfrom_grips = \"0.005,0,0.08,0.3,0.035\"\n",
    )
    .unwrap();
    let out = dir.join("out");
    let j = ok(&rank(&suite, "2", "3", None, &out));
    // Only the reachable goal is ranked toward.
    assert_eq!(j["goals"], serde_json::json!(["one"]));
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("ranking.json")).unwrap()).unwrap();
    // State 0 is the slab, state 1 the slab after one random grip.
    assert_eq!(file["states_made_by"][0].as_array().unwrap().len(), 0);
    assert_eq!(file["states_made_by"][1].as_array().unwrap().len(), 1);
    // The models and the ceiling: the occ-gt observation moved as the particles moved.
    let rows = [
        ("variants", "ours"),
        ("variants", "no-cnn"),
        ("variants", "robocraft"),
        ("reference", "material-occ-gt"),
    ];
    for (kind, v) in rows {
        let cases = file[kind][v]["cases"].as_array().unwrap();
        assert_eq!(cases.len(), 2, "{v}");
        let mut rhos = Vec::new();
        for c in cases {
            let f = |k: &str| -> Vec<f64> {
                c[k].as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect()
            };
            let (p, t) = (f("predicted"), f("truth"));
            assert_eq!((p.len(), t.len()), (3, 3));
            let want = spearman_by_hand(&p, &t);
            let got = c["spearman"].as_f64().unwrap();
            assert!((got - want).abs() < 1e-12, "{v}: {got} vs {want}");
            rhos.push(got);
            // The occ-gt models are also ranked against the perfect model of their
            // observation (the ceiling's predictions); the others have none.
            // One goal: the ceiling has a case per state.
            let state = c["state"].as_u64().unwrap() as usize;
            let perfect: Vec<f64> =
                file["reference"]["material-occ-gt"]["cases"][state]["predicted"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect();
            match v {
                "ours" | "no-cnn" => {
                    let want = spearman_by_hand(&p, &perfect);
                    let got = c["spearman_vs_perfect"].as_f64().unwrap();
                    assert!((got - want).abs() < 1e-12, "{v}: {got} vs {want}");
                }
                _ => assert!(c["spearman_vs_perfect"].is_null(), "{v}"),
            }
        }
        let mean = j[kind][v]["spearman"]["mean"].as_f64().unwrap();
        assert!((mean - (rhos[0] + rhos[1]) / 2.0).abs() < 1e-12);
        // The one line leaves the per-case losses to the file.
        assert!(j[kind][v].get("cases").is_none());
    }
    // The truth is the simulator's, the same for every model.
    assert_eq!(
        file["variants"]["ours"]["cases"][0]["truth"],
        file["variants"]["robocraft"]["cases"][0]["truth"]
    );
    assert_eq!(j["cases_reused"], false);
    // By default the truth is the benchmark's sampling-free score of the simulator's result:
    // 1 − the occupancy IoU that `goal --from-grips` and `metrics` give for the same grip on
    // the slab (state 0).
    assert_eq!(j["loss"], "occupancy");
    let grip: Vec<String> = file["candidates"][0][0]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap().to_string())
        .collect();
    let made = dir.join("candidate.npy");
    ok(&run(&[
        "goal",
        "--from-grips",
        &grip.join(","),
        "--out",
        s(&made),
    ]));
    let m = ok(&run(&[
        "metrics",
        s(&made.with_extension("occ.npy")),
        s(&out.join("goals/one.occ.npy")),
    ]));
    let truth = file["variants"]["ours"]["cases"][0]["truth"][0]
        .as_f64()
        .unwrap();
    assert!(
        (1.0 - m["iou_2mm"].as_f64().unwrap() - truth).abs() < 1e-9,
        "{m} vs {truth}"
    );

    // The paper's 300-point loss on the same draws: the cases are reused, and the truth is
    // another one.
    let paper = ok(&rank_with(
        &suite,
        "2",
        "3",
        Some("no-cnn"),
        &out,
        &["--loss", "paper"],
    ));
    assert_eq!(
        (paper["loss"].as_str(), paper["cases_reused"].as_bool()),
        (Some("paper"), Some(true))
    );
    let paper_file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("ranking.json")).unwrap()).unwrap();
    assert_ne!(
        paper_file["variants"]["no-cnn"]["cases"][0]["truth"],
        file["variants"]["no-cnn"]["cases"][0]["truth"]
    );

    // Again, one model: the candidates' results come from cases.json, the states are re-made
    // by their grips, and every figure is the first run's.
    let again = ok(&rank(&suite, "2", "3", Some("no-cnn"), &out));
    assert_eq!(again["cases_reused"], true);
    assert_eq!(again["candidates"], file["candidates"]);
    assert_eq!(again["variants"]["no-cnn"], j["variants"]["no-cnn"]);
    assert_eq!(again["reference"], j["reference"]);
    // Other draws are simulated afresh.
    let other = ok(&rank(&suite, "1", "2", Some("no-cnn"), &out));
    assert_eq!(other["cases_reused"], false);
}

#[test]
fn bad_input_is_refused_in_one_line() {
    let out = tmp("cli-ranking", "bad");
    let refused = |args: &[&str], want: &str| common::refused("eval", args, &out, want);
    refused(&["ranking", "--grips", "1"], "two grips at least");
    refused(
        &["ranking", "--variants", "ours,cem"],
        "invalid value 'cem'",
    );
    refused(
        &["ranking", "--models", "no/such/dir"],
        "no/such/dir/dyn-ours.mpk",
    );
    assert!(!out.join("ranking.json").exists());
}
