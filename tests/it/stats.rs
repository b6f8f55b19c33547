//! The robust estimators (`mixrl::analysis::robust`) against rliable 1.2 and scipy
//! (`tests/golden/stats/rliable.json`, made by `tools/stats_goldens.py`, which also
//! records the resamples rliable drew, so the bounds must match exactly), and their
//! properties on random inputs.

use std::path::Path;

use mixrl::analysis::robust::{
    improvement, improvement_with, iqm, iqm_ci, mean, mean_boot_ci, median,
    probability_of_improvement_one, profile, profile_with, stratified_with, Bootstrap,
};
use mixrl::proficiency::wilson;
use proptest::prelude::*;
use serde_json::Value;

fn golden() -> Value {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/stats/rliable.json");
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn indices(v: &Value) -> Vec<Vec<usize>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|i| i.as_u64().unwrap() as usize)
                .collect()
        })
        .collect()
}

/// Equal to 1e-12, relative to the larger magnitude (numpy and Rust sum a handful of
/// values in the same order; the slack covers a last-bit difference).
fn close(a: f64, b: f64, what: &str) {
    let tol = 1e-12 * a.abs().max(b.abs()).max(1.0);
    assert!((a - b).abs() <= tol, "{what}: ours {a}, rliable {b}");
}

#[test]
fn one_sample_estimators_match_rliable_on_the_same_resamples() {
    let g = golden();
    let cases = g["one_sample"].as_array().unwrap();
    assert!(cases.len() >= 4);
    for c in cases {
        let name = c["name"].as_str().unwrap();
        let x = floats(&c["x"]);
        close(
            mean(&x),
            c["mean"].as_f64().unwrap(),
            &format!("{name} mean"),
        );
        close(
            median(&x),
            c["median"].as_f64().unwrap(),
            &format!("{name} median"),
        );
        close(iqm(&x), c["iqm"].as_f64().unwrap(), &format!("{name} iqm"));
        let idx = vec![indices(&c["indices"])];
        assert_eq!(idx[0].len(), c["reps"].as_u64().unwrap() as usize);
        let tasks = vec![x.clone()];
        for (stat, key) in [("iqm", "iqm_ci"), ("mean", "mean_ci")] {
            let f = |t: &[Vec<f64>]| {
                if stat == "iqm" {
                    iqm(&t[0])
                } else {
                    mean(&t[0])
                }
            };
            let e = stratified_with(&tasks, f, &idx, 0.95);
            let want = floats(&c[key]);
            close(e.ci.low, want[0], &format!("{name} {key} low"));
            close(e.ci.high, want[1], &format!("{name} {key} high"));
        }
        let taus = floats(&c["taus"]);
        let prof = profile_with(&tasks, &taus, &idx, 0.95);
        let want = floats(&c["profile"]);
        for (k, (e, w)) in prof.iter().zip(&want).enumerate() {
            close(e.point, *w, &format!("{name} profile[{k}]"));
            let ci = floats(&c["profile_ci"][k]);
            close(e.ci.low, ci[0], &format!("{name} profile_ci[{k}] low"));
            close(e.ci.high, ci[1], &format!("{name} profile_ci[{k}] high"));
        }
    }
}

#[test]
fn probability_of_improvement_matches_rliable_on_the_same_resamples() {
    let g = golden();
    for c in g["two_sample"].as_array().unwrap() {
        let name = c["name"].as_str().unwrap();
        let (x, y) = (vec![floats(&c["x"])], vec![floats(&c["y"])]);
        let (ix, iy) = (
            vec![indices(&c["x_indices"])],
            vec![indices(&c["y_indices"])],
        );
        let e = improvement_with(&x, &y, &ix, &iy, 0.95);
        close(e.point, c["poi"].as_f64().unwrap(), &format!("{name} poi"));
        let want = floats(&c["poi_ci"]);
        close(e.ci.low, want[0], &format!("{name} poi low"));
        close(e.ci.high, want[1], &format!("{name} poi high"));
    }
}

#[test]
fn iqm_is_scipys_trim_mean() {
    let g = golden();
    for c in g["trim_mean"].as_array().unwrap() {
        let x = floats(&c["x"]);
        close(
            iqm(&x),
            c["trim_mean_025"].as_f64().unwrap(),
            &format!("{x:?}"),
        );
    }
}

/// The mean after dropping ⌊n/4⌋ of the smallest and of the largest, written plainly.
fn naive_iqm(x: &[f64]) -> f64 {
    let mut v = x.to_vec();
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let k = v.len() / 4;
    let mid = &v[k..v.len() - k];
    mid.iter().sum::<f64>() / mid.len() as f64
}

fn rates() -> impl Strategy<Value = Vec<f64>> {
    // Rates as evaluations give them (k / 500), with many ties at 0 and 1.
    prop::collection::vec(
        prop_oneof![
            Just(0.0),
            Just(1.0),
            (0u32..=500).prop_map(|k| f64::from(k) / 500.0)
        ],
        1..12,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn every_rate_interval_lies_in_the_unit_interval(x in rates(), y in rates(), seed in 0u64..1000) {
        let b = Bootstrap { reps: 200, confidence: 0.95, seed };
        let t = vec![x.clone()];
        for e in [iqm_ci(&t, &b), mean_boot_ci(&t, &b), improvement(&t, std::slice::from_ref(&y), &b)] {
            prop_assert!(0.0 <= e.ci.low && e.ci.low <= e.ci.high && e.ci.high <= 1.0, "{e:?}");
            prop_assert!(0.0 <= e.point && e.point <= 1.0);
        }
        for e in profile(&t, &[0.0, 0.25, 0.5, 0.9], &b) {
            prop_assert!(0.0 <= e.ci.low && e.ci.low <= e.ci.high && e.ci.high <= 1.0, "{e:?}");
        }
        let k = x.iter().filter(|&&v| v > 0.5).count() as u64;
        let (lo, hi) = wilson(k, x.len() as u64);
        prop_assert!(0.0 <= lo && lo <= hi && hi <= 1.0);
    }

    #[test]
    fn iqm_is_the_mean_of_the_middle(x in prop::collection::vec(-5i32..5, 1..30)) {
        let x: Vec<f64> = x.into_iter().map(f64::from).collect();
        let got = iqm(&x);
        prop_assert!((got - naive_iqm(&x)).abs() < 1e-12);
        if x.len().is_multiple_of(4) {
            // Exactly the middle half.
            let mut v = x.clone();
            v.sort_by(|a, b| a.partial_cmp(b).unwrap());
            let n = v.len();
            let mid = &v[n / 4..3 * n / 4];
            prop_assert_eq!(mid.len(), n / 2);
            prop_assert!((got - mid.iter().sum::<f64>() / mid.len() as f64).abs() < 1e-12);
        }
    }

    #[test]
    fn improvement_of_x_over_y_and_of_y_over_x_sum_to_one(x in rates(), y in rates()) {
        let s = probability_of_improvement_one(&x, &y) + probability_of_improvement_one(&y, &x);
        prop_assert!((s - 1.0).abs() < 1e-12, "{s}");
    }

    #[test]
    fn a_bootstrap_is_the_same_for_the_same_seed(x in rates(), seed in 0u64..1000) {
        let b = Bootstrap { reps: 300, confidence: 0.95, seed };
        let t = vec![x];
        prop_assert_eq!(iqm_ci(&t, &b), iqm_ci(&t, &b));
        prop_assert_eq!(profile(&t, &[0.5], &b), profile(&t, &[0.5], &b));
    }
}

#[test]
fn different_seeds_draw_different_resamples() {
    let t = vec![vec![0.0, 0.1, 0.35, 0.6, 0.62, 0.9, 1.0]];
    let a = iqm_ci(
        &t,
        &Bootstrap {
            reps: 500,
            confidence: 0.95,
            seed: 1,
        },
    );
    let b = iqm_ci(
        &t,
        &Bootstrap {
            reps: 500,
            confidence: 0.95,
            seed: 2,
        },
    );
    assert_eq!(a.point, b.point);
    assert_ne!(a.ci, b.ci);
}
