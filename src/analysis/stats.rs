//! Statistics: means with t-based confidence intervals, ranks and Spearman's rank
//! correlation.

#![forbid(unsafe_code)]

use statrs::distribution::{ContinuousCDF, StudentsT};

/// Mean, sample standard deviation and the two-sided 95% confidence interval of the
/// mean from Student's t with n − 1 degrees of freedom.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeanCi {
    /// Number of values.
    pub n: usize,
    /// Their mean (NaN when there are none).
    pub mean: f64,
    /// Sample standard deviation (n − 1 in the denominator; NaN below 2 values).
    pub sd: f64,
    /// Half-width of the 95% interval: t_{0.975, n−1} · sd / √n (NaN below 2 values).
    pub half_width: f64,
    /// The range the values lie in, which bounds the interval ([0, 1] for a share;
    /// unbounded otherwise).
    pub range: (f64, f64),
}

impl MeanCi {
    /// Lower end of the interval (within `range`); NaN when the interval is undefined
    /// (fewer than 2 values), never the range's end.
    pub fn low(&self) -> f64 {
        if self.half_width.is_finite() {
            (self.mean - self.half_width).max(self.range.0)
        } else {
            f64::NAN
        }
    }

    /// Upper end of the interval (within `range`); NaN when the interval is undefined.
    pub fn high(&self) -> f64 {
        if self.half_width.is_finite() {
            (self.mean + self.half_width).min(self.range.1)
        } else {
            f64::NAN
        }
    }
}

/// Mean and t-based 95% interval of shares (values in [0, 1]), the interval cut to
/// [0, 1]: a rate's interval never leaves the rates' range.
pub fn share_ci(x: &[f64]) -> MeanCi {
    MeanCi {
        range: (0.0, 1.0),
        ..mean_ci(x)
    }
}

/// The 0.975 quantile of Student's t with `df` degrees of freedom.
pub fn t975(df: usize) -> f64 {
    StudentsT::new(0.0, 1.0, df as f64)
        .expect("df >= 1")
        .inverse_cdf(0.975)
}

/// Mean and t-based 95% confidence interval of `x`.
pub fn mean_ci(x: &[f64]) -> MeanCi {
    let n = x.len();
    if n == 0 {
        return MeanCi {
            n,
            mean: f64::NAN,
            sd: f64::NAN,
            half_width: f64::NAN,
            range: UNBOUNDED,
        };
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return MeanCi {
            n,
            mean,
            sd: f64::NAN,
            half_width: f64::NAN,
            range: UNBOUNDED,
        };
    }
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let sd = var.sqrt();
    MeanCi {
        n,
        mean,
        sd,
        half_width: t975(n - 1) * sd / (n as f64).sqrt(),
        range: UNBOUNDED,
    }
}

const UNBOUNDED: (f64, f64) = (f64::NEG_INFINITY, f64::INFINITY);

/// Ranks (1-based) with ties given their average rank.
pub fn ranks(x: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..x.len()).collect();
    idx.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
    let mut r = vec![0.0; x.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && x[idx[j + 1]] == x[idx[i]] {
            j += 1;
        }
        let avg = (i + j) as f64 / 2.0 + 1.0;
        for &k in &idx[i..=j] {
            r[k] = avg;
        }
        i = j + 1;
    }
    r
}

/// Pearson correlation; NaN when either side is constant or there are fewer than 2 points.
pub fn pearson(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    if x.len() < 2 || x.len() != y.len() {
        return f64::NAN;
    }
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    if sxx == 0.0 || syy == 0.0 {
        return f64::NAN;
    }
    sxy / (sxx * syy).sqrt()
}

/// Spearman's rank correlation (Pearson on average ranks, so ties are handled).
pub fn spearman(x: &[f64], y: &[f64]) -> f64 {
    pearson(&ranks(x), &ranks(y))
}

/// Kendall's τ-b (the tie-corrected τ, scipy.stats.kendalltau's default): concordant
/// minus discordant pairs over √((n₀ − n₁)(n₀ − n₂)), n₁ and n₂ the pairs tied in x and
/// in y. NaN when either column is constant or shorter than 2. O(n²), for the few
/// dozen compositions of a validation.
pub fn kendall_tau_b(x: &[f64], y: &[f64]) -> f64 {
    assert_eq!(x.len(), y.len(), "paired samples");
    let n = x.len();
    let (mut conc, mut disc, mut tx, mut ty) = (0i64, 0i64, 0i64, 0i64);
    for i in 0..n {
        for j in i + 1..n {
            let (dx, dy) = (x[i] - x[j], y[i] - y[j]);
            match (dx == 0.0, dy == 0.0) {
                (true, true) => {
                    tx += 1;
                    ty += 1;
                }
                (true, false) => tx += 1,
                (false, true) => ty += 1,
                (false, false) => {
                    if (dx > 0.0) == (dy > 0.0) {
                        conc += 1;
                    } else {
                        disc += 1;
                    }
                }
            }
        }
    }
    let n0 = (n * n.saturating_sub(1) / 2) as i64;
    let den = (((n0 - tx) * (n0 - ty)) as f64).sqrt();
    if den == 0.0 {
        f64::NAN
    } else {
        (conc - disc) as f64 / den
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_quantiles_and_intervals_match_scipy() {
        // scipy 1.x: stats.t.ppf(0.975, df) = 12.706204736174694 (1), 2.7764451051977934 (4),
        // 2.262157162798205 (9), 1.9839715185235518 (100).
        for (df, want) in [
            (1, 12.706204736174694),
            (4, 2.7764451051977934),
            (9, 2.262157162798205),
            (100, 1.9839715185235518),
        ] {
            assert!((t975(df) - want).abs() < 1e-9, "df {df}: {}", t975(df));
        }
        // x = [0.896, 0.552, 0.71, 0.65, 0.8]: scipy gives mean 0.7216, x.std(ddof=1)
        // 0.1328412586510682 and stats.t.interval(0.95, 4, loc=mean, scale=stats.sem(x))
        // = (0.5566557916568942, 0.8865442083431057).
        let c = mean_ci(&[0.896, 0.552, 0.71, 0.65, 0.8]);
        assert!((c.mean - 0.7216).abs() < 1e-12);
        assert!((c.sd - 0.1328412586510682).abs() < 1e-12);
        assert!((c.low() - 0.5566557916568942).abs() < 1e-9, "{}", c.low());
        assert!((c.high() - 0.8865442083431057).abs() < 1e-9, "{}", c.high());
        assert_eq!(mean_ci(&[3.0]).mean, 3.0);
        assert!(mean_ci(&[3.0]).half_width.is_nan());
        assert!(mean_ci(&[]).mean.is_nan());
        // Constant values: zero width.
        assert_eq!(mean_ci(&[2.0, 2.0, 2.0]).half_width, 0.0);
        // Shares: the same mean and half-width, the ends cut to [0, 1].
        let (m, s) = (mean_ci(&[0.0, 0.1, 0.9]), share_ci(&[0.0, 0.1, 0.9]));
        assert_eq!((s.mean, s.half_width), (m.mean, m.half_width));
        assert!(m.low() < 0.0 && m.high() > 1.0, "{m:?}");
        assert_eq!((s.low(), s.high()), (0.0, 1.0));
        let inside = share_ci(&[0.5, 0.6, 0.55]);
        assert_eq!(
            (inside.low(), inside.high()),
            (
                mean_ci(&[0.5, 0.6, 0.55]).low(),
                mean_ci(&[0.5, 0.6, 0.55]).high()
            )
        );
    }

    #[test]
    fn ranks_average_ties() {
        assert_eq!(ranks(&[10.0, 20.0, 20.0, 5.0]), vec![2.0, 3.5, 3.5, 1.0]);
    }

    #[test]
    fn spearman_golden_values() {
        // Monotone: 1; reversed: −1.
        assert_eq!(spearman(&[1.0, 2.0, 3.0, 4.0], &[1.0, 4.0, 9.0, 16.0]), 1.0);
        assert_eq!(spearman(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]), -1.0);
        // x = [1,2,3,4,5], y = [2,1,4,3,5]: d = [1,1,1,1,0], Σd² = 4,
        // ρ = 1 − 6·4 / (5·24) = 0.8 (scipy.stats.spearmanr gives 0.8).
        assert!(
            (spearman(&[1.0, 2.0, 3.0, 4.0, 5.0], &[2.0, 1.0, 4.0, 3.0, 5.0]) - 0.8).abs() < 1e-12
        );
        // With ties: x = [1,2,2,3], y = [1,2,3,4]: ranks x = [1,2.5,2.5,4];
        // Pearson of those with [1,2,3,4] = 4.5 / sqrt(4.5 · 5) = 0.9486832980505138 (scipy: 0.9486832980505138).
        assert!(
            (spearman(&[1.0, 2.0, 2.0, 3.0], &[1.0, 2.0, 3.0, 4.0]) - 0.9486832980505138).abs()
                < 1e-12
        );
        assert!(spearman(&[1.0, 1.0], &[1.0, 2.0]).is_nan());
    }

    #[test]
    fn kendall_tau_b_matches_scipy() {
        // scipy 1.17.1, stats.kendalltau(x, y).statistic (τ-b).
        let cases: [(&[f64], &[f64], f64); 4] = [
            (&[1.0, 2.0, 3.0, 4.0, 5.0], &[2.0, 1.0, 4.0, 3.0, 5.0], 0.6),
            (
                &[1.0, 2.0, 2.0, 3.0],
                &[1.0, 2.0, 3.0, 4.0],
                0.912870929175277,
            ),
            (
                &[0.61, 0.61, 0.39, 0.34, 0.34, 0.23, 0.0],
                &[1.0, 1.0, 0.0, 0.0, 0.04, 0.0, 1.0],
                0.2369395511036369,
            ),
            (
                &[3.0, 1.0, 2.0, 2.0, 5.0, 4.0],
                &[0.5, 0.1, 0.1, 0.3, 0.9, 0.9],
                0.8894991799933215,
            ),
        ];
        for (x, y, want) in cases {
            assert!(
                (kendall_tau_b(x, y) - want).abs() < 1e-12,
                "{x:?} {y:?}: {}",
                kendall_tau_b(x, y)
            );
        }
        // The same inputs through Spearman (scipy.stats.spearmanr): 0.27498597046143514, 0.9404032585917881.
        assert!((spearman(cases[2].0, cases[2].1) - 0.27498597046143514).abs() < 1e-12);
        assert!((spearman(cases[3].0, cases[3].1) - 0.9404032585917881).abs() < 1e-12);
        assert!(kendall_tau_b(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]).is_nan());
        assert!(kendall_tau_b(&[1.0], &[1.0]).is_nan());
    }
}
