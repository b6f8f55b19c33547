//! Learned versus optimized assignments (`mixrl validate-plan`): on each single-area
//! map and team size, the model's best team from a fleet (what `mixrl teams` ranks
//! first), and on a map with a depot every area's team from `mixrl plan`, run by a
//! generalist policy beside every other composition of the same size the fleet can
//! field, with the scripted interceptor on the same episodes. Does the planner's pick
//! capture at least as often as every alternative, and where it does not, is the model
//! (the interceptor prefers an alternative too) or the policy (the interceptor does
//! not) at fault?

#![forbid(unsafe_code)]

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;

use super::generalist::map_arena;
use super::references::interceptor_outcomes;
use crate::db::{DataDir, Database, Fleet, Map, RobotTypeId, Scenario};
use crate::error::{Error, Result};
use crate::optimize::{rank, RankRequest};
use crate::proficiency::{
    composition_label, AreaProfile, Composition, ModelChoice, ModelKind, Scorer,
};
use crate::query::{plan_areas, PlanQuery};
use crate::rl::general::{evaluate_team, load_policy, PolicyFile, Task, TaskSet, MAX_TEAM};
use crate::sim::{team_of, Arena};

/// What `validate-plan` judges.
#[derive(Debug, Clone, PartialEq)]
pub struct AssignmentRequest {
    /// Data directory (`None`: the default search).
    pub data_dir: Option<PathBuf>,
    /// Scenario config (`None`: the defaults): ξ, q and the plan's team sizes.
    pub config: Option<PathBuf>,
    /// The generalist policy: the bundled `generalist` or a file.
    pub policy: PathBuf,
    /// Fleet: a bundled name or a path.
    pub fleet: String,
    /// Single-area maps whose best team of each size is judged (`mixrl teams`' pick).
    pub maps: Vec<String>,
    /// Maps with a depot whose plan is judged, area by area (`mixrl plan`'s picks); each
    /// area runs on the map named as the area.
    pub plan_maps: Vec<String>,
    /// Team sizes on the single-area maps, smallest and largest.
    pub sizes: (usize, usize),
    /// The scoring model.
    pub model: ModelKind,
    /// The calibrated table or fitted parameter file (`None`: the data directory's).
    pub table: Option<PathBuf>,
    /// Deterministic episodes per composition, against the scripted criminal.
    pub episodes: u64,
    /// Seed of the evaluation episodes (the same episodes for every composition).
    pub seed: u64,
}

/// One composition of a case.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// The composition, `firefly+iris`.
    pub team: String,
    /// f_p for the case's area.
    pub f_p: f64,
    /// Whether it is the planner's pick.
    pub pick: bool,
    /// The generalist's captures.
    pub learned: u64,
    /// The scripted interceptor's captures.
    pub scripted: u64,
}

/// Whether a pick held up, and if not, whom to blame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The pick captures at least as often as every alternative under learned police.
    Holds,
    /// It captures less often than an alternative, by less than the 95 % interval of
    /// the difference ([`AssignmentCase::gap`] reaches 0): no evidence either way.
    WithinNoise,
    /// It does not, and the interceptor also captures more often with an alternative:
    /// the model ranked the teams wrongly.
    Model,
    /// It does not, but the interceptor captures at least as often with the pick as
    /// with every alternative: the learned police fail the pick.
    Policy,
    /// No team captures under either police: nothing to judge.
    NoCapture,
}

impl Verdict {
    /// The verdict's name in tables and CSV.
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::WithinNoise => "within-noise",
            Verdict::Model => "model",
            Verdict::Policy => "policy",
            Verdict::NoCapture => "no-capture",
        }
    }
}

/// One pick beside its alternatives.
#[derive(Debug, Clone, PartialEq)]
pub struct AssignmentCase {
    /// `teams` (a single-area map's best of a size) or `plan` (an area of a plan).
    pub source: &'static str,
    /// The map the pick was made on.
    pub map: String,
    /// The area.
    pub area: String,
    /// The map its episodes ran on.
    pub run_map: String,
    /// Team size.
    pub size: usize,
    /// Episodes per composition.
    pub episodes: u64,
    /// Every composition of the size, f_p descending (the pick flagged).
    pub candidates: Vec<Candidate>,
    /// The judgement.
    pub verdict: Verdict,
}

impl AssignmentCase {
    /// The planner's pick.
    pub fn pick(&self) -> &Candidate {
        self.candidates
            .iter()
            .find(|c| c.pick)
            .expect("a case has its pick")
    }

    /// The alternative with the most captures under learned (or scripted) police.
    pub fn best_alternative(&self, learned: bool) -> Option<&Candidate> {
        let key = |c: &&Candidate| if learned { c.learned } else { c.scripted };
        self.candidates.iter().filter(|c| !c.pick).max_by_key(key)
    }

    /// The best alternative's composition and captures under learned (or scripted)
    /// police.
    pub fn best_other(&self, learned: bool) -> Option<(&str, u64)> {
        self.best_alternative(learned).map(|b| {
            let k = if learned { b.learned } else { b.scripted };
            (b.team.as_str(), k)
        })
    }

    /// Alternatives whose f_p equals the pick's (the model cannot tell them apart).
    pub fn tied(&self) -> usize {
        let p = self.pick().f_p;
        self.candidates
            .iter()
            .filter(|c| !c.pick && c.f_p == p)
            .count()
    }

    /// The pick's capture rate minus the best learned alternative's, with a 95 % normal
    /// interval treating the two rates as independent (the episodes are shared, so the
    /// interval is wider than a paired one).
    pub fn gap(&self) -> Option<(f64, f64, f64)> {
        let a = self.best_alternative(true)?;
        Some(rate_gap(self.pick().learned, a.learned, self.episodes))
    }
}

/// The 95 % normal interval of the difference of two capture rates of `n` episodes
/// each, treated as independent: (difference, low, high).
fn rate_gap(a: u64, b: u64, n: u64) -> (f64, f64, f64) {
    let n = n.max(1) as f64;
    let (p, q) = (a as f64 / n, b as f64 / n);
    let se = (p * (1.0 - p) / n + q * (1.0 - q) / n).sqrt();
    (p - q, p - q - 1.96 * se, p - q + 1.96 * se)
}

/// The verdict of a pick among `candidates` of `episodes` episodes each.
fn verdict(candidates: &[Candidate], episodes: u64) -> Verdict {
    if candidates.iter().all(|c| c.learned == 0 && c.scripted == 0) {
        return Verdict::NoCapture;
    }
    let Some(pick) = candidates.iter().find(|c| c.pick) else {
        return Verdict::NoCapture;
    };
    let others = || candidates.iter().filter(|c| !c.pick);
    let best = others().map(|c| c.learned).max().unwrap_or(0);
    if pick.learned >= best {
        Verdict::Holds
    } else if rate_gap(pick.learned, best, episodes).2 >= 0.0 {
        Verdict::WithinNoise
    } else if others().all(|c| pick.scripted >= c.scripted) {
        Verdict::Policy
    } else {
        Verdict::Model
    }
}

/// Runs compositions on maps with the policy and the interceptor, each (map,
/// composition) once.
struct Judge<'a> {
    db: &'a Database,
    file: PolicyFile,
    episodes: u64,
    seed: u64,
    arenas: BTreeMap<String, Arc<Arena>>,
    done: BTreeMap<(String, Vec<RobotTypeId>), (u64, u64)>,
}

impl Judge<'_> {
    fn arena(&mut self, map: &Map) -> Result<Arc<Arena>> {
        if let Some(a) = self.arenas.get(&map.name) {
            return Ok(a.clone());
        }
        let cfg = self.file.info.config();
        let (_, arena) = map_arena(self.db, map.clone(), &self.file.info.sim, cfg.action_repeat)?;
        self.arenas.insert(map.name.clone(), arena.clone());
        Ok(arena)
    }

    /// (learned, scripted) captures of `comp` on `map`.
    fn captures(&mut self, map: &Map, comp: &Composition) -> Result<(u64, u64)> {
        let team = team_of(comp);
        let key = (map.name.clone(), team.clone());
        if let Some(&c) = self.done.get(&key) {
            return Ok(c);
        }
        let arena = self.arena(map)?;
        let tasks = TaskSet::new(vec![(map.name.clone(), arena.clone())], vec![team.clone()])
            .map_err(Error::request)?;
        let cfg = self.file.info.config();
        let task = Task {
            map: 0,
            team: team.clone(),
        };
        let learned = evaluate_team(
            &self.file.policy,
            &tasks,
            &task,
            &cfg,
            self.episodes,
            self.seed,
        );
        let scripted = interceptor_outcomes(&arena, &team, self.episodes, self.seed)
            .iter()
            .filter(|o| o.0)
            .count() as u64;
        self.done.insert(key, (learned, scripted));
        Ok((learned, scripted))
    }
}

/// Robots per type index in `fleet`.
fn available(db: &Database, fleet: &Fleet) -> Vec<u32> {
    let mut avail = vec![0u32; db.robot_ids().count()];
    for r in fleet.robots() {
        avail[r.robot.index()] += 1;
    }
    avail
}

/// What one case is made of before it is run.
struct CaseSpec<'m> {
    source: &'static str,
    map: &'m Map,
    area: usize,
    run_map: Map,
    size: usize,
    pick: Composition,
}

/// Run every composition of `spec.size` the fleet can field.
fn run_case(
    judge: &mut Judge,
    scorer: &Scorer,
    avail: &[u32],
    spec: CaseSpec,
) -> Result<AssignmentCase> {
    let mut candidates = Vec::new();
    for c in crate::optimize::compositions(avail, spec.size, spec.size) {
        let (learned, scripted) = judge.captures(&spec.run_map, &c)?;
        candidates.push(Candidate {
            team: composition_label(judge.db, &c),
            f_p: scorer.f_p(&c),
            pick: c == spec.pick,
            learned,
            scripted,
        });
    }
    candidates.sort_by(|a, b| b.f_p.total_cmp(&a.f_p).then(b.pick.cmp(&a.pick)));
    Ok(AssignmentCase {
        source: spec.source,
        map: spec.map.name.clone(),
        area: spec.map.areas[spec.area].name.clone(),
        run_map: spec.run_map.name.clone(),
        size: spec.size,
        episodes: judge.episodes,
        verdict: verdict(&candidates, judge.episodes),
        candidates,
    })
}

/// Everything a request reads, loaded once.
struct Loaded {
    data: DataDir,
    db: Database,
    fleet: Fleet,
    model: ModelChoice,
    quorum: u32,
    xi: f64,
}

fn load(r: &AssignmentRequest) -> Result<Loaded> {
    crate::limits::eval_episodes("--episodes", r.episodes)?;
    let (lo, hi) = r.sizes;
    if lo < 1 || lo > hi || hi > MAX_TEAM {
        return Err(Error::request(format!(
            "--size: {lo}..{hi}; the generalist runs teams of 1 to {MAX_TEAM}"
        )));
    }
    let data = DataDir::resolve(r.data_dir.as_deref())?;
    let db = data.database()?;
    let fleet = data.fleet(&r.fleet, &db)?;
    let model = ModelChoice::load(
        r.model,
        r.table.as_deref(),
        &data,
        &db,
        lo.min(2),
        hi.max(4),
    )?;
    let scenario = match &r.config {
        Some(p) => Scenario::load(p)?,
        None => Scenario::default(),
    };
    Ok(Loaded {
        quorum: scenario.model.quorum,
        xi: scenario.model.xi,
        data,
        db,
        fleet,
        model,
    })
}

/// The model's best composition of `size` from the fleet for `scorer` (the first row
/// `mixrl teams` lists).
fn teams_pick(l: &Loaded, scorer: &Scorer, size: usize) -> Result<Option<Composition>> {
    if size > l.fleet.len() {
        return Ok(None);
    }
    let req = RankRequest {
        min_size: size,
        max_size: size,
        xi: l.xi,
        top: 1,
    };
    Ok(rank(scorer, &l.fleet, &req)?
        .teams
        .first()
        .map(|t| t.composition.clone()))
}

/// The scorer of `map`'s area `area` under the loaded model.
fn scorer(l: &Loaded, map: &Map, area: usize) -> Scorer {
    l.model.apply(Scorer::new(
        &l.db,
        AreaProfile::new(map, &map.areas[area], &l.db),
        l.quorum,
    ))
}

/// Judge the planner's picks of `r`: for each single-area map every size, then for each
/// plan map every area; `on_case(label)` before each case is run.
pub fn judge_assignments(
    r: &AssignmentRequest,
    on_case: &dyn Fn(&str),
) -> Result<Vec<AssignmentCase>> {
    let l = load(r)?;
    let file = load_policy(&l.data.policy_path(&r.policy)?, &l.db)?;
    let mut judge = Judge {
        db: &l.db,
        file,
        episodes: r.episodes,
        seed: r.seed,
        arenas: BTreeMap::new(),
        done: BTreeMap::new(),
    };
    let avail = available(&l.db, &l.fleet);
    let mut out = Vec::new();
    for name in &r.maps {
        let map = l.data.map(name, &l.db)?;
        let s = scorer(&l, &map, 0);
        for size in r.sizes.0..=r.sizes.1 {
            let Some(pick) = teams_pick(&l, &s, size)? else {
                continue;
            };
            on_case(&format!("{} size {size}", map.name));
            let spec = CaseSpec {
                source: "teams",
                map: &map,
                area: 0,
                run_map: map.clone(),
                size,
                pick,
            };
            out.push(run_case(&mut judge, &s, &avail, spec)?);
        }
    }
    for name in &r.plan_maps {
        out.extend(judge_plan(r, &l, &mut judge, &avail, name, on_case)?);
    }
    Ok(out)
}

/// Every area of `name`'s plan (`mixrl plan` with the request's fleet and model), each
/// run on the map named as the area.
fn judge_plan(
    r: &AssignmentRequest,
    l: &Loaded,
    judge: &mut Judge,
    avail: &[u32],
    name: &str,
    on_case: &dyn Fn(&str),
) -> Result<Vec<AssignmentCase>> {
    let map = l.data.map(name, &l.db)?;
    let q = PlanQuery {
        data_dir: r.data_dir.clone(),
        config: r.config.clone(),
        model: r.model,
        table: r.table.clone(),
        ..PlanQuery::new(name, &r.fleet)
    };
    let answer = plan_areas(&q)?;
    let mut out = Vec::new();
    for row in answer.rows.iter().filter(|row| row.size > 0) {
        let area = map.area_index(&row.area, "--plan-maps")?;
        let run_map = l.data.map(&row.area, &l.db).map_err(|e| {
            Error::request(format!(
                "--plan-maps: {name}'s area '{}' is run on the map of its name, and that map does not load: {e}",
                row.area
            ))
        })?;
        let mut counts = vec![0u32; avail.len()];
        for t in &row.types {
            let id =
                l.db.robot_by_name(t)
                    .expect("a planned type is the database's");
            counts[id.index()] += 1;
        }
        on_case(&format!("{name} plan, area {}", row.area));
        let spec = CaseSpec {
            source: "plan",
            map: &map,
            area,
            run_map,
            size: row.size,
            pick: Composition::new(counts),
        };
        out.push(run_case(judge, &scorer(l, &map, area), avail, spec)?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(team: &str, f_p: f64, pick: bool, learned: u64, scripted: u64) -> Candidate {
        Candidate {
            team: team.into(),
            f_p,
            pick,
            learned,
            scripted,
        }
    }

    #[test]
    fn the_verdict_blames_the_model_only_when_the_interceptor_agrees() {
        let holds = [c("a", 0.9, true, 50, 10), c("b", 0.5, false, 50, 90)];
        assert_eq!(verdict(&holds, 100), Verdict::Holds);
        let policy = [c("a", 0.9, true, 30, 90), c("b", 0.5, false, 50, 90)];
        assert_eq!(verdict(&policy, 100), Verdict::Policy);
        let model = [c("a", 0.9, true, 30, 80), c("b", 0.5, false, 50, 90)];
        assert_eq!(verdict(&model, 100), Verdict::Model);
        // 45 against 50 of 100 is within the interval; of 10,000 it is not.
        let close = [c("a", 0.9, true, 45, 90), c("b", 0.5, false, 50, 90)];
        assert_eq!(verdict(&close, 100), Verdict::WithinNoise);
        let many = [c("a", 0.9, true, 4500, 9), c("b", 0.5, false, 5000, 9)];
        assert_eq!(verdict(&many, 10_000), Verdict::Policy);
        let none = [c("a", 0.9, true, 0, 0), c("b", 0.5, false, 0, 0)];
        assert_eq!(verdict(&none, 100), Verdict::NoCapture);
    }

    #[test]
    fn a_case_reports_ties_and_the_gap_to_the_best_alternative() {
        let case = AssignmentCase {
            source: "teams",
            map: "m".into(),
            area: "a".into(),
            run_map: "m".into(),
            size: 2,
            episodes: 100,
            candidates: vec![
                c("a", 1.0, true, 60, 0),
                c("b", 1.0, false, 80, 0),
                c("c", 0.5, false, 90, 0),
            ],
            verdict: Verdict::Model,
        };
        assert_eq!(case.tied(), 1);
        assert_eq!(case.best_alternative(true).unwrap().team, "c");
        let (d, lo, hi) = case.gap().unwrap();
        assert!((d + 0.3).abs() < 1e-12);
        let se = (0.6f64 * 0.4 / 100.0 + 0.9 * 0.1 / 100.0).sqrt();
        assert!((hi - d - 1.96 * se).abs() < 1e-12 && (d - lo - 1.96 * se).abs() < 1e-12);
    }
}
