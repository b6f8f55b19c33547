//! The documented limits of every count a user controls on the command line (the table in
//! docs/cli.md, "Limits"). Past a limit a request is refused with a one-line error naming
//! the option, exit status 2, before any work or output starts: each limit keeps a
//! run's memory or time finite where the count would otherwise allocate per item or run
//! for ever by accident.

#![forbid(unsafe_code)]

use crate::error::{Error, Result};

mod memory;
pub use memory::{Budget, Estimate};

/// Most evaluation episodes one request may ask for (`simulate`, `eval`, `compare`,
/// `validate-model` and `calibrate` per composition, `reproduce --eval-episodes`, a
/// sweep's `eval_episodes`): every episode keeps a summary row in memory.
pub const MAX_EVAL_EPISODES: u64 = 10_000_000;

/// Most seeds per condition of `reproduce` and `sweep plan` (each is a run directory).
pub const MAX_SEEDS: u64 = 10_000;

/// Longest `plan --time-limit`, in seconds (a year).
pub const MAX_TIME_LIMIT_S: f64 = 31_536_000.0;

/// Most robot-type compositions one request may enumerate (`teams`, `whatif`, each area
/// of `plan`, `calibrate`): each costs one f_p evaluation and about 130 bytes, so the
/// limit keeps a request under about a gigabyte and a few seconds.
pub const MAX_COMPOSITIONS: u128 = 5_000_000;

/// Most proficient (area, composition) columns `plan` hands the MILP: 1,000 areas of
/// 31 columns solve in about a second (docs/benchmarks.md); this is thirty times that.
pub const MAX_PLAN_COLUMNS: usize = 1_000_000;

/// Number of compositions (count vectors c with 0 ≤ c_t ≤ `avail[t]`) whose size lies
/// in `min..=max`, saturating at `u128::MAX`. O(types · max²).
pub fn composition_count(avail: &[u32], min: usize, max: usize) -> u128 {
    // ways[s]: compositions of the types so far with size s (s ≤ max).
    let mut ways = vec![0u128; max + 1];
    ways[0] = 1;
    for &n in avail {
        let mut next = vec![0u128; max + 1];
        for (s, &w) in ways.iter().enumerate().filter(|(_, &w)| w > 0) {
            for k in 0..=(n as usize).min(max - s) {
                next[s + k] = next[s + k].saturating_add(w);
            }
        }
        ways = next;
    }
    ways.iter()
        .skip(min)
        .fold(0u128, |a, &w| a.saturating_add(w))
}

/// The compositions of `avail` with sizes `min..=max` must number at most
/// [`MAX_COMPOSITIONS`]: else an error naming `what` and the count.
pub fn compositions(what: &str, avail: &[u32], min: usize, max: usize) -> Result<()> {
    let n = composition_count(avail, min, max);
    if n > MAX_COMPOSITIONS {
        let shown = if n == u128::MAX {
            "more than 3.4e38".to_string()
        } else {
            format!("{:.3e}", n as f64)
        };
        return Err(Error::request(format!(
            "{what}: sizes {min}..={max} of {} robot types give {shown} compositions, more than the limit {MAX_COMPOSITIONS} (narrow the sizes or the fleet)",
            avail.iter().filter(|&&a| a > 0).count()
        )));
    }
    Ok(())
}

/// `n` must lie in `1..=max`: else an error naming `flag`.
pub fn count(flag: &str, n: u64, max: u64) -> Result<()> {
    if n == 0 {
        Err(Error::request(format!("{flag}: must be at least 1")))
    } else if n > max {
        Err(Error::request(format!(
            "{flag}: {n} is more than the limit {max}"
        )))
    } else {
        Ok(())
    }
}

/// Most teams one ranking lists (`teams --top`, per area): each row holds its robot ids.
pub const MAX_TOP: u64 = 100_000;

/// The largest integer a `config.toml` or a manifest can hold (TOML's signed 64 bits).
pub const MAX_TOML_INT: u64 = i64::MAX as u64;

/// `n` of option `flag` refused above [`MAX_TOML_INT`].
pub fn toml_int(flag: &str, n: u64) -> Result<()> {
    if n > MAX_TOML_INT {
        return Err(Error::request(format!(
            "{flag}: {n} is above {MAX_TOML_INT} (config.toml stores 64-bit signed integers)"
        )));
    }
    Ok(())
}

/// Evaluation episodes: [`count`] against [`MAX_EVAL_EPISODES`].
pub fn eval_episodes(flag: &str, n: u64) -> Result<()> {
    count(flag, n, MAX_EVAL_EPISODES)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_outside_one_to_the_limit_name_the_flag() {
        assert!(count("--x", 1, 3).is_ok() && count("--x", 3, 3).is_ok());
        let zero = count("--x", 0, 3).unwrap_err().to_string();
        assert!(zero.contains("--x: must be at least 1"), "{zero}");
        let big = count("--seeds", u64::MAX, 3).unwrap_err().to_string();
        assert!(
            big.contains("--seeds: 18446744073709551615 is more than the limit 3"),
            "{big}"
        );
        assert!(eval_episodes("--episodes", MAX_EVAL_EPISODES + 1).is_err());
        assert!(eval_episodes("--episodes", MAX_EVAL_EPISODES).is_ok());
    }

    /// Brute force: every count vector under `avail`, by size.
    fn brute(avail: &[u32], min: usize, max: usize) -> u128 {
        let mut n = 0;
        let mut c = vec![0u32; avail.len()];
        loop {
            let s: u32 = c.iter().sum();
            if (min..=max).contains(&(s as usize)) {
                n += 1;
            }
            let mut i = 0;
            while i < c.len() && c[i] == avail[i] {
                c[i] = 0;
                i += 1;
            }
            if i == c.len() {
                return n;
            }
            c[i] += 1;
        }
    }

    #[test]
    fn composition_counts_match_brute_force_and_saturate() {
        for (avail, min, max) in [
            (vec![1, 1, 2], 2, 4),
            (vec![3, 3, 6], 1, 12),
            (vec![0, 5, 2, 1], 0, 3),
            (vec![4], 5, 9),
            (vec![2, 2, 2, 2, 2], 3, 3),
        ] {
            assert_eq!(
                composition_count(&avail, min, max),
                brute(&avail, min, max),
                "{avail:?}"
            );
        }
        // The 130-robot three-type fleet of the CLI test: 87,119 compositions of sizes 1..130.
        assert_eq!(composition_count(&[44, 43, 43], 1, 130), 87_119);
        // 255 types of 300 robots each, every size: saturates instead of wrapping.
        assert_eq!(composition_count(&[300; 255], 0, 300), u128::MAX);
        let e = compositions("teams", &[1; 60], 1, 8)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("teams: sizes 1..=8 of 60 robot types give 3.001e9 compositions"),
            "{e}"
        );
        assert!(e.contains("more than the limit 5000000"), "{e}");
        assert!(compositions("teams", &[44, 43, 43], 1, 130).is_ok());
    }
}
