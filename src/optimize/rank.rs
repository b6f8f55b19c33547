//! Ranking the subsets of a fleet for one area.

#![forbid(unsafe_code)]

use std::cmp::Ordering;

use crate::db::{Database, Fleet};
use crate::proficiency::{Composition, Scorer};

/// What to rank.
#[derive(Debug, Clone, PartialEq)]
pub struct RankRequest {
    /// Smallest subset size (at least 1).
    pub min_size: usize,
    /// Largest subset size (at most the fleet size).
    pub max_size: usize,
    /// Proficiency threshold ξ: proficient when f_p > ξ.
    pub xi: f64,
    /// How many subsets to list (at least 1).
    pub top: usize,
}

/// One listed subset.
#[derive(Debug, Clone, PartialEq)]
pub struct RankedTeam {
    /// 1-based rank.
    pub rank: usize,
    /// Indices into [`Fleet::robots`], ascending (so ids are ascending too).
    pub members: Vec<usize>,
    /// The subset's composition.
    pub composition: Composition,
    /// f_p of the subset for the area.
    pub f_p: f64,
    /// f_p > ξ.
    pub proficient: bool,
}

impl RankedTeam {
    /// The members' ids, ascending.
    pub fn ids<'a>(&self, fleet: &'a Fleet) -> Vec<&'a str> {
        self.members
            .iter()
            .map(|&i| fleet.robots()[i].id.as_str())
            .collect()
    }

    /// The members' type names, in the order of [`RankedTeam::ids`].
    pub fn types<'a>(&self, fleet: &Fleet, db: &'a Database) -> Vec<&'a str> {
        self.members
            .iter()
            .map(|&i| db.robot(fleet.robots()[i].robot).name.as_str())
            .collect()
    }
}

/// The answer of [`rank`].
#[derive(Debug, Clone, PartialEq)]
pub struct Ranking {
    /// The top subsets, best first: f_p descending, then fewer robots, then the
    /// `+`-joined ids ascending.
    pub teams: Vec<RankedTeam>,
    /// Number of distinct compositions scored.
    pub compositions: usize,
    /// Number of subsets those compositions stand for.
    pub subsets: SubsetCount,
    /// Number of proficient subsets (f_p > ξ).
    pub proficient_subsets: SubsetCount,
    /// The best f_p over all subsets (0 when there are none).
    pub best_f_p: f64,
}

impl Ranking {
    /// Whether any subset of the requested sizes is proficient.
    pub fn any_proficient(&self) -> bool {
        self.proficient_subsets.approx > 0.0
    }
}

/// A count of subsets: exact while it fits in a u128, else a floating-point value
/// (C(300, 150) ≈ 9.4e88 does not fit); printed as an integer or as `≈9.376e88`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubsetCount {
    /// The exact count, when it fits.
    pub exact: Option<u128>,
    /// The count as a float (exact below 2^53).
    pub approx: f64,
}

impl SubsetCount {
    /// Zero.
    pub const ZERO: SubsetCount = SubsetCount {
        exact: Some(0),
        approx: 0.0,
    };

    fn of(n: u128) -> Self {
        Self {
            exact: Some(n),
            approx: n as f64,
        }
    }

    fn add(self, o: Self) -> Self {
        Self {
            exact: self.exact.zip(o.exact).and_then(|(a, b)| a.checked_add(b)),
            approx: self.approx + o.approx,
        }
    }

    fn mul(self, o: Self) -> Self {
        Self {
            exact: self.exact.zip(o.exact).and_then(|(a, b)| a.checked_mul(b)),
            approx: self.approx * o.approx,
        }
    }
}

impl std::fmt::Display for SubsetCount {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.exact {
            Some(n) => write!(f, "{n}"),
            None => write!(f, "≈{:.3e}", self.approx),
        }
    }
}

/// Higher f_p first; a NaN f_p (a capability table built in code, not read from a
/// checked file, can give one) after every number, never ahead of a real team.
fn by_f_p_desc(a: f64, b: f64) -> Ordering {
    match (a.is_nan(), b.is_nan()) {
        (false, false) => b.total_cmp(&a),
        (x, y) => x.cmp(&y),
    }
}

fn gcd(mut a: u128, mut b: u128) -> u128 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// C(n, k), exact while it fits in a u128 (every product checked).
fn binomial(n: u32, k: u32) -> SubsetCount {
    if k > n {
        return SubsetCount::ZERO;
    }
    let k = k.min(n - k);
    let mut exact: Option<u128> = Some(1);
    let mut approx = 1.0f64;
    for i in 0..k {
        // r·(n−i)/(i+1) is an integer; dividing by the common factor first keeps the
        // product as small as the result.
        exact = exact.and_then(|r| {
            let (num, den) = (u128::from(n - i), u128::from(i + 1));
            let g = gcd(r, den);
            (r / g).checked_mul(num / (den / g))
        });
        approx = approx * f64::from(n - i) / f64::from(i + 1);
    }
    match exact {
        Some(e) => SubsetCount::of(e),
        None => SubsetCount {
            exact: None,
            approx,
        },
    }
}

/// Every composition drawable from `avail` with size in `min..=max`.
pub(crate) fn compositions(avail: &[u32], min: usize, max: usize) -> Vec<Composition> {
    fn go(
        avail: &[u32],
        i: usize,
        cur: &mut Vec<u32>,
        size: usize,
        min: usize,
        max: usize,
        out: &mut Vec<Composition>,
    ) {
        if i == avail.len() {
            if size >= min {
                out.push(Composition::new(cur.clone()));
            }
            return;
        }
        let room = max - size;
        for c in 0..=(avail[i] as usize).min(room) {
            cur[i] = c as u32;
            go(avail, i + 1, cur, size + c, min, max, out);
        }
        cur[i] = 0;
    }
    let mut out = Vec::new();
    go(avail, 0, &mut vec![0; avail.len()], 0, min, max, &mut out);
    out
}

/// Up to `need` subsets of composition `comp`, lexicographically smallest first, as
/// ascending index lists into the fleet (which is sorted by id).
fn smallest_subsets(types: &[usize], comp: &[u32], need: usize) -> Vec<Vec<usize>> {
    // suffix[i][t]: robots of type t at positions >= i.
    let n = types.len();
    let nt = comp.len();
    let mut suffix = vec![vec![0u32; nt]; n + 1];
    for i in (0..n).rev() {
        suffix[i] = suffix[i + 1].clone();
        suffix[i][types[i]] += 1;
    }
    let mut out = Vec::new();
    let mut left = comp.to_vec();
    let mut cur = Vec::new();
    fn go(
        i: usize,
        types: &[usize],
        suffix: &[Vec<u32>],
        left: &mut Vec<u32>,
        cur: &mut Vec<usize>,
        need: usize,
        out: &mut Vec<Vec<usize>>,
    ) {
        if out.len() >= need {
            return;
        }
        if left.iter().all(|&l| l == 0) {
            out.push(cur.clone());
            return;
        }
        if i == types.len() || left.iter().zip(&suffix[i]).any(|(l, s)| l > s) {
            return;
        }
        let t = types[i];
        if left[t] > 0 {
            left[t] -= 1;
            cur.push(i);
            go(i + 1, types, suffix, left, cur, need, out);
            cur.pop();
            left[t] += 1;
        }
        go(i + 1, types, suffix, left, cur, need, out);
    }
    go(0, types, &suffix, &mut left, &mut cur, need, &mut out);
    out
}

/// Rank the subsets of `fleet` with sizes in `req.min_size..=req.max_size` by f_p
/// for the scorer's area.
///
/// # Arguments
/// - `scorer`: the area and quorum;
/// - `fleet`: the robots to choose from;
/// - `req`: sizes, ξ and how many to list.
///
/// # Returns
/// The best `req.top` subsets (f_p descending, ties by fewer robots, then by the
/// `+`-joined ids ascending) and counts over all subsets.
///
/// # Complexity
/// One f_p evaluation per composition (at most Π (n_t + 1) of them for n_t robots of
/// type t), plus O(top · |fleet| · types) to expand the listed ones to ids.
///
/// # Errors
/// More compositions than [`crate::limits::MAX_COMPOSITIONS`] (checked before any is
/// built).
pub fn rank(scorer: &Scorer, fleet: &Fleet, req: &RankRequest) -> crate::error::Result<Ranking> {
    let n_types = scorer.n_types();
    let mut avail = vec![0u32; n_types];
    for r in fleet.robots() {
        avail[r.robot.index()] += 1;
    }
    let types: Vec<usize> = fleet.robots().iter().map(|r| r.robot.index()).collect();
    let max = req.max_size.min(fleet.len());
    crate::limits::compositions("teams", &avail, req.min_size, max)?;
    let comps = compositions(&avail, req.min_size, max);
    let mut scored: Vec<(f64, Composition, SubsetCount)> = comps
        .into_iter()
        .map(|c| {
            let mult = c
                .counts()
                .iter()
                .zip(&avail)
                .map(|(&k, &n)| binomial(n, k))
                .fold(SubsetCount::of(1), SubsetCount::mul);
            (scorer.f_p(&c), c, mult)
        })
        .collect();
    scored.sort_by(|a, b| by_f_p_desc(a.0, b.0).then(a.1.size().cmp(&b.1.size())));

    let subsets = scored
        .iter()
        .map(|s| s.2)
        .fold(SubsetCount::ZERO, SubsetCount::add);
    let proficient_subsets = scored
        .iter()
        .filter(|s| s.0 > req.xi)
        .map(|s| s.2)
        .fold(SubsetCount::ZERO, SubsetCount::add);
    // NaN sorts last, so the first is the best real f_p whenever there is one.
    let best_f_p = scored.first().map_or(0.0, |s| s.0);

    let mut teams: Vec<RankedTeam> = Vec::new();
    let mut g = 0;
    while g < scored.len() && teams.len() < req.top {
        let key = (scored[g].0.to_bits(), scored[g].1.size());
        let mut end = g;
        while end < scored.len() && (scored[end].0.to_bits(), scored[end].1.size()) == key {
            end += 1;
        }
        let need = req.top - teams.len();
        let mut group: Vec<(Vec<usize>, usize)> = Vec::new();
        for (ci, s) in scored[g..end].iter().enumerate() {
            for m in smallest_subsets(&types, s.1.counts(), need) {
                group.push((m, g + ci));
            }
        }
        group.sort_by(|a, b| cmp_ids(fleet, &a.0, &b.0));
        for (members, ci) in group.into_iter().take(need) {
            let f_p = scored[ci].0;
            teams.push(RankedTeam {
                rank: teams.len() + 1,
                members,
                composition: scored[ci].1.clone(),
                f_p,
                proficient: f_p > req.xi,
            });
        }
        g = end;
    }
    Ok(Ranking {
        teams,
        compositions: scored.len(),
        subsets,
        proficient_subsets,
        best_f_p,
    })
}

/// Order two member lists by their `+`-joined id strings.
fn cmp_ids(fleet: &Fleet, a: &[usize], b: &[usize]) -> Ordering {
    let ids = |m: &[usize]| {
        m.iter()
            .map(|&i| fleet.robots()[i].id.as_str())
            .collect::<Vec<_>>()
            .join("+")
    };
    ids(a).cmp(&ids(b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_f_p_ranks_after_every_number() {
        let mut v = [0.2, f64::NAN, 0.9, -0.0, f64::NAN, 0.5];
        v.sort_by(|a, b| by_f_p_desc(*a, *b));
        assert_eq!(&v[..4], &[0.9, 0.5, 0.2, -0.0]);
        assert!(v[4].is_nan() && v[5].is_nan());
    }

    #[test]
    fn binomials() {
        assert_eq!(binomial(6, 2).exact, Some(15));
        assert_eq!(binomial(6, 0).exact, Some(1));
        assert_eq!(binomial(2, 3).exact, Some(0));
        assert_eq!(binomial(60, 30).exact, Some(118264581564861424));
        // C(130, 65) ≈ 9.5e37 fits; C(300, 150) ≈ 9.4e88 does not: approximate only.
        assert_eq!(
            binomial(130, 65).exact,
            Some(95067625827960698145584333020095113100)
        );
        let big = binomial(300, 150);
        assert_eq!(big.exact, None);
        assert!((big.approx / 9.375_970_277_281_39e88 - 1.0).abs() < 1e-9);
        assert_eq!(big.to_string(), "≈9.376e88");
    }

    #[test]
    fn compositions_respect_availability_and_sizes() {
        let c = compositions(&[1, 2, 0], 2, 2);
        let counts: Vec<&[u32]> = c.iter().map(|c| c.counts()).collect();
        assert_eq!(counts, vec![&[0, 2, 0][..], &[1, 1, 0][..]]);
        assert_eq!(compositions(&[3, 3, 6], 1, 12).len(), 4 * 4 * 7 - 1);
    }

    #[test]
    fn smallest_subsets_come_in_lexicographic_order() {
        // types by position: a b a b
        let s = smallest_subsets(&[0, 1, 0, 1], &[1, 1], 10);
        assert_eq!(s, vec![vec![0, 1], vec![0, 3], vec![1, 2], vec![2, 3]]);
        assert_eq!(smallest_subsets(&[0, 1, 0, 1], &[1, 1], 2).len(), 2);
        assert!(smallest_subsets(&[0, 0], &[0, 1], 5).is_empty());
    }
}
