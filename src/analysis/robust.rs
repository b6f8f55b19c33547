//! Estimators over a handful of runs that a reviewer trusts (Agarwal et al. 2021, "Deep
//! RL at the Edge of the Statistical Precipice"; the `rliable` library): the
//! interquartile mean, stratified bootstrap percentile intervals, the probability of
//! improvement P(X > Y) and performance profiles. Every function follows rliable 1.2's
//! definition, so its output can be checked against rliable's
//! (`tests/golden/stats/rliable.json`, made by `tools/stats_goldens.py`).
//!
//! Scores are per-task columns of per-run values (`&[Vec<f64>]`, one `Vec` per task,
//! every task with the same runs), as rliable's `num_runs × num_tasks` matrices; the
//! experiments here have one task (the map's area). The stratified bootstrap resamples
//! runs with replacement independently within each task. Resamples come from a
//! ChaCha8 stream seeded by the caller, so a result is the same for the same seed.
//! Statistics of values in [0, 1] (success rates) give percentile intervals in [0, 1].

#![forbid(unsafe_code)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Resamples a bootstrap draws by default (rliable's performance profiles use 2,000).
pub const DEFAULT_REPS: usize = 2000;

/// A bootstrap's settings: resamples, coverage and the seed of its stream.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bootstrap {
    /// Resamples.
    pub reps: usize,
    /// Coverage of the two-sided interval (0.95).
    pub confidence: f64,
    /// Seed of the resampling stream.
    pub seed: u64,
}

impl Default for Bootstrap {
    fn default() -> Self {
        Self {
            reps: DEFAULT_REPS,
            confidence: 0.95,
            seed: 0,
        }
    }
}

/// A two-sided interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower bound.
    pub low: f64,
    /// Upper bound.
    pub high: f64,
}

/// An estimate with its bootstrap percentile interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The statistic on the data.
    pub point: f64,
    /// Its interval.
    pub ci: Interval,
}

fn sorted(x: &[f64]) -> Vec<f64> {
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    v
}

/// Arithmetic mean (NaN for no values).
pub fn mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    x.iter().sum::<f64>() / x.len() as f64
}

/// Median (numpy's: the mean of the two middle values for an even count).
pub fn median(x: &[f64]) -> f64 {
    percentile(&sorted(x), 50.0)
}

/// The interquartile mean: the mean after removing ⌊n/4⌋ values from each end of the
/// sorted values (scipy's `trim_mean(x, 0.25)`, rliable's `aggregate_iqm`); for n
/// divisible by 4 exactly the mean of the middle 50 %.
pub fn iqm(x: &[f64]) -> f64 {
    let v = sorted(x);
    let cut = v.len() / 4;
    mean(&v[cut..v.len() - cut])
}

/// The `p`-th percentile (0..=100) of sorted values, interpolated linearly between the
/// two nearest ranks (numpy's default).
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    if n == 0 {
        return f64::NAN;
    }
    // numpy's arithmetic step for step (q = p / 100, virtual index (n − 1)·q, then its
    // lerp), so that the bounds match it bit for bit.
    let q = p / 100.0;
    let virt = (n - 1) as f64 * q;
    let prev = virt.floor();
    let w = virt - prev;
    let lo = (prev.max(0.0) as usize).min(n - 1);
    let hi = ((prev + 1.0).max(0.0) as usize).min(n - 1);
    let (a, b) = (sorted[lo], sorted[hi]);
    let d = b - a;
    if w >= 0.5 {
        b - d * (1.0 - w)
    } else {
        a + d * w
    }
}

/// The percentile interval of bootstrap values `stats` at `confidence`.
pub fn percentile_interval(stats: &[f64], confidence: f64) -> Interval {
    let v = sorted(stats);
    let alpha = (1.0 - confidence) / 2.0;
    Interval {
        low: percentile(&v, 100.0 * alpha),
        high: percentile(&v, 100.0 * (1.0 - alpha)),
    }
}

/// `reps` resamples of `n` run indices (with replacement) from the stream `rng`.
pub fn resample_indices(n: usize, reps: usize, rng: &mut ChaCha8Rng) -> Vec<Vec<usize>> {
    (0..reps)
        .map(|_| (0..n).map(|_| rng.random_range(0..n)).collect())
        .collect()
}

fn take(x: &[f64], idx: &[usize]) -> Vec<f64> {
    idx.iter().map(|&i| x[i]).collect()
}

/// Stratified bootstrap of `stat` on `tasks` (one `Vec` of run values per task) with
/// the given resamples: `indices[task][rep]` are the run indices of that task in that
/// resample. Returns the point estimate and the percentile interval.
pub fn stratified_with(
    tasks: &[Vec<f64>],
    stat: impl Fn(&[Vec<f64>]) -> f64,
    indices: &[Vec<Vec<usize>>],
    confidence: f64,
) -> Estimate {
    let reps = indices.first().map_or(0, Vec::len);
    let values: Vec<f64> = (0..reps)
        .map(|r| {
            let draw: Vec<Vec<f64>> = tasks
                .iter()
                .zip(indices)
                .map(|(x, ix)| take(x, &ix[r]))
                .collect();
            stat(&draw)
        })
        .collect();
    Estimate {
        point: stat(tasks),
        ci: percentile_interval(&values, confidence),
    }
}

/// Stratified bootstrap of `stat` on `tasks`, resampled as `b` says (task by task from
/// one stream).
pub fn stratified(
    tasks: &[Vec<f64>],
    stat: impl Fn(&[Vec<f64>]) -> f64,
    b: &Bootstrap,
) -> Estimate {
    let mut rng = ChaCha8Rng::seed_from_u64(b.seed);
    let indices: Vec<Vec<Vec<usize>>> = tasks
        .iter()
        .map(|x| resample_indices(x.len(), b.reps, &mut rng))
        .collect();
    stratified_with(tasks, stat, &indices, b.confidence)
}

/// Every value of every task, in one vector (rliable's `axis=None`).
pub fn flat(tasks: &[Vec<f64>]) -> Vec<f64> {
    tasks.iter().flatten().copied().collect()
}

/// IQM over every run of every task with its stratified bootstrap interval.
pub fn iqm_ci(tasks: &[Vec<f64>], b: &Bootstrap) -> Estimate {
    stratified(tasks, |t| iqm(&flat(t)), b)
}

/// Mean over every run of every task with its stratified bootstrap interval.
pub fn mean_boot_ci(tasks: &[Vec<f64>], b: &Bootstrap) -> Estimate {
    stratified(tasks, |t| mean(&flat(t)), b)
}

/// P(X > Y) for one task: the share of pairs (x, y) with x > y, ties counting ½ (the
/// Mann–Whitney U statistic over n·m); exactly ½ when the two vectors are equal
/// element by element (rliable's rule). NaN when either is empty.
pub fn probability_of_improvement_one(x: &[f64], y: &[f64]) -> f64 {
    if x.is_empty() || y.is_empty() {
        return f64::NAN;
    }
    if x == y {
        return 0.5;
    }
    let mut u = 0.0;
    for a in x {
        for b in y {
            if a > b {
                u += 1.0;
            } else if a == b {
                u += 0.5;
            }
        }
    }
    u / (x.len() * y.len()) as f64
}

/// P(X > Y) averaged over tasks (rliable's `probability_of_improvement`).
pub fn probability_of_improvement(x: &[Vec<f64>], y: &[Vec<f64>]) -> f64 {
    assert_eq!(x.len(), y.len(), "the same tasks");
    mean(
        &x.iter()
            .zip(y)
            .map(|(a, b)| probability_of_improvement_one(a, b))
            .collect::<Vec<_>>(),
    )
}

/// P(X > Y) with its interval from given resamples: `ix[task][rep]`, `iy[task][rep]`,
/// X and Y resampled independently (rliable's `StratifiedIndependentBootstrap`).
pub fn improvement_with(
    x: &[Vec<f64>],
    y: &[Vec<f64>],
    ix: &[Vec<Vec<usize>>],
    iy: &[Vec<Vec<usize>>],
    confidence: f64,
) -> Estimate {
    let reps = ix.first().map_or(0, Vec::len);
    let values: Vec<f64> = (0..reps)
        .map(|r| {
            let dx: Vec<Vec<f64>> = x.iter().zip(ix).map(|(v, i)| take(v, &i[r])).collect();
            let dy: Vec<Vec<f64>> = y.iter().zip(iy).map(|(v, i)| take(v, &i[r])).collect();
            probability_of_improvement(&dx, &dy)
        })
        .collect();
    Estimate {
        point: probability_of_improvement(x, y),
        ci: percentile_interval(&values, confidence),
    }
}

/// P(X > Y) with its bootstrap interval (X's resamples, then Y's, from one stream).
pub fn improvement(x: &[Vec<f64>], y: &[Vec<f64>], b: &Bootstrap) -> Estimate {
    let mut rng = ChaCha8Rng::seed_from_u64(b.seed);
    let ix: Vec<Vec<Vec<usize>>> = x
        .iter()
        .map(|v| resample_indices(v.len(), b.reps, &mut rng))
        .collect();
    let iy: Vec<Vec<Vec<usize>>> = y
        .iter()
        .map(|v| resample_indices(v.len(), b.reps, &mut rng))
        .collect();
    improvement_with(x, y, &ix, &iy, b.confidence)
}

/// The score distribution at `tau`: the share of runs (over every task) scoring above
/// `tau` (strictly, as rliable).
pub fn share_above(tasks: &[Vec<f64>], tau: f64) -> f64 {
    let all = flat(tasks);
    all.iter().filter(|&&v| v > tau).count() as f64 / all.len() as f64
}

/// A performance profile: the score distribution at each of `taus` with its interval,
/// from given resamples (`indices[task][rep]`).
pub fn profile_with(
    tasks: &[Vec<f64>],
    taus: &[f64],
    indices: &[Vec<Vec<usize>>],
    confidence: f64,
) -> Vec<Estimate> {
    taus.iter()
        .map(|&t| stratified_with(tasks, |d| share_above(d, t), indices, confidence))
        .collect()
}

/// A performance profile with stratified bootstrap intervals (the same resamples at
/// every τ, as rliable).
pub fn profile(tasks: &[Vec<f64>], taus: &[f64], b: &Bootstrap) -> Vec<Estimate> {
    let mut rng = ChaCha8Rng::seed_from_u64(b.seed);
    let indices: Vec<Vec<Vec<usize>>> = tasks
        .iter()
        .map(|x| resample_indices(x.len(), b.reps, &mut rng))
        .collect();
    profile_with(tasks, taus, &indices, b.confidence)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iqm_by_hand() {
        // n = 8: the middle four.
        assert_eq!(iqm(&[8.0, 1.0, 7.0, 2.0, 6.0, 3.0, 5.0, 4.0]), 4.5);
        // n = 5: one off each end; ties kept where they fall.
        assert_eq!(iqm(&[1.0, 1.0, 1.0, 9.0, 0.0]), 1.0);
        // n = 3: nothing cut.
        assert_eq!(iqm(&[3.0, 0.0, 0.0]), 1.0);
    }

    #[test]
    fn percentile_is_numpys_linear() {
        let v = [1.0, 2.0, 4.0, 8.0];
        assert_eq!(percentile(&v, 0.0), 1.0);
        assert_eq!(percentile(&v, 100.0), 8.0);
        assert_eq!(percentile(&v, 50.0), 3.0);
        assert!((percentile(&v, 2.5) - 1.075).abs() < 1e-15);
    }

    #[test]
    fn improvement_counts_ties_as_half() {
        assert_eq!(
            probability_of_improvement_one(&[1.0, 0.0], &[0.0, 0.0]),
            0.75
        );
        assert_eq!(
            probability_of_improvement_one(&[0.0, 1.0], &[0.0, 1.0]),
            0.5
        );
        assert_eq!(
            probability_of_improvement_one(&[1.0, 0.0], &[0.0, 1.0]),
            0.5
        );
    }
}
