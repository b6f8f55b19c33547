//! The generalist's experiment: which maps and compositions it trains on, which are held
//! out (fixed by a seeded draw, written in docs/generalist.md before any training run),
//! and its evaluation per map and composition.

#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rayon::prelude::*;

use crate::db::{DataDir, Database, RobotTypeId};
use crate::error::{Error, Result};
use crate::rl::general::{
    composition_name, compositions, evaluate_team, load_policy, CompositionSplit, GeneralConfig,
    GeneralPolicy, Head, PolicyInfo, Task, TaskSet, TasksSpec, MAX_TEAM,
};
use crate::rl::{Algorithm, CriminalKind, MaddpgConfig, Preset, PriorKind, RunConfig, RunSpec};
use crate::sim::{Arena, SimConfig};

pub use crate::rl::general::{
    BUNDLED_WEIGHT, GENERALIST_SIZES, GENERALIST_TYPES, GENERATED_MAPS, HELD_OUT_FRACTION,
    SPLIT_SEED, TRAIN_MAPS,
};

/// The map held out entirely.
pub const HELD_OUT_MAP: &str = "library";

/// Everything a generalist run and its evaluation read.
#[derive(Clone)]
pub struct GeneralistSetup {
    /// The database.
    pub db: Database,
    /// Compositions trained on and held out.
    pub split: CompositionSplit,
    /// Training maps with the training compositions.
    pub train: TaskSet,
    /// Every map (training maps, then the held-out one) for evaluation.
    pub all_maps: TaskSet,
    /// Hyper-parameters.
    pub cfg: GeneralConfig,
}

/// Robot type ids of [`GENERALIST_TYPES`] in `db`.
fn types(db: &Database) -> Result<Vec<RobotTypeId>> {
    GENERALIST_TYPES
        .iter()
        .map(|n| {
            db.robot_by_name(n)
                .ok_or_else(|| Error::request(format!("the database has no robot type '{n}'")))
        })
        .collect()
}

/// Faults drawn in training (`generalist_setup_with`): `variants` degraded copies of
/// each of [`GENERALIST_TYPES`], one type of the team struck in a `prob` share of the
/// episodes at a time uniform in [0, `latest_s`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainingFaults {
    /// Degraded copies per robot type.
    pub variants: usize,
    /// Share of the episodes with a fault.
    pub prob: f64,
    /// Latest time a fault strikes, s.
    pub latest_s: f64,
}

/// What [`generalist_setup_with`] varies: faults in training and the map mix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetupOptions {
    /// Faults drawn in training (`None`: none).
    pub faults: Option<TrainingFaults>,
    /// Generated maps trained on (seeds 0..this).
    pub generated_maps: u64,
    /// Draws of each orientation of a bundled training map per generated map's one.
    pub bundled_weight: usize,
}

impl Default for SetupOptions {
    /// The chosen configuration: no faults, [`GENERATED_MAPS`], [`BUNDLED_WEIGHT`].
    fn default() -> Self {
        Self {
            faults: None,
            generated_maps: GENERATED_MAPS,
            bundled_weight: BUNDLED_WEIGHT,
        }
    }
}

/// Seed of the training faults' degraded copies.
const VARIANT_SEED: u64 = 4049;

/// `k` degraded copies of each of `types` pushed onto `db` (`NAME~trainJ`): copy j
/// scales the speed cap (j % 3 = 0), the sensing radius (1) or both (2) on every
/// terrain, speed by U[0.3, 1], sensing by U[0, 1.2].
fn push_training_variants(
    db: &mut Database,
    types: &[RobotTypeId],
    k: usize,
) -> Result<Vec<Vec<RobotTypeId>>> {
    use crate::db::{Degradation, Field};
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(VARIANT_SEED);
    let mut out = vec![Vec::new(); db.robot_ids().count()];
    for &t in types {
        for j in 0..k {
            let name = format!("{}~train{}", db.robot(t).name, j + 1);
            let v = db.push_variant(t, &name).map_err(Error::request)?;
            let (speed, sense) = (rng.random_range(0.3..=1.0), rng.random_range(0.0..=1.2));
            let fields: &[(Field, f64)] = match j % 3 {
                0 => &[(Field::VMax, speed)],
                1 => &[(Field::ObsRadius, sense)],
                _ => &[(Field::VMax, speed), (Field::ObsRadius, sense)],
            };
            for &(field, factor) in fields {
                Degradation {
                    robot: v,
                    terrain: None,
                    field,
                    factor,
                }
                .apply(db)?;
            }
            out[t.index()].push(v);
        }
    }
    Ok(out)
}

/// Load the bundled (or `data_dir`'s) database and maps and split the compositions.
pub fn generalist_setup(data_dir: Option<&Path>, head: Head) -> Result<GeneralistSetup> {
    generalist_setup_with(data_dir, head, SetupOptions::default())
}

/// [`generalist_setup`] with other options: with faults drawn in training their degraded
/// copies are added to the database every arena shares.
pub fn generalist_setup_with(
    data_dir: Option<&Path>,
    head: Head,
    opts: SetupOptions,
) -> Result<GeneralistSetup> {
    let faults = opts.faults;
    let data = DataDir::resolve(data_dir)?;
    let mut db = data.database()?;
    let base = types(&db)?;
    let draw = match faults {
        Some(f) => Some(crate::rl::general::FaultDraw {
            variants: push_training_variants(&mut db, &base, f.variants)?,
            prob: f.prob,
            latest_s: f.latest_s,
        }),
        None => None,
    };
    let db = db;
    let (sim, maddpg, _) = Preset::Mappo.values();
    let spec = TasksSpec {
        head,
        generated_maps: opts.generated_maps,
        bundled_weight: opts.bundled_weight,
        ..TasksSpec::default()
    };
    let (mut train, split) = spec.task_set(&data, &db, &sim, maddpg.action_repeat)?;
    train.faults = draw;
    // The maps as drawn (the task set's first ones), then the held-out one.
    let mut every = train.maps[..spec.maps.len()].to_vec();
    every.push(task_arena(
        &data,
        &db,
        HELD_OUT_MAP,
        &sim,
        maddpg.action_repeat,
    )?);
    let all = compositions(&types(&db)?, GENERALIST_SIZES);
    let all_maps = TaskSet::new(every, all).map_err(Error::request)?;
    Ok(GeneralistSetup {
        db,
        split,
        train,
        all_maps,
        cfg: GeneralConfig::preset(head),
    })
}

/// One map and composition's evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct CompositionCapture {
    /// Map name.
    pub map: String,
    /// The composition, `firefly+iris`.
    pub team: String,
    /// Whether the composition was held out of training.
    pub held_out_team: bool,
    /// Whether the map was held out of training.
    pub held_out_map: bool,
    /// Episodes.
    pub episodes: u64,
    /// Captures.
    pub captures: u64,
}

impl CompositionCapture {
    /// Capture rate.
    pub fn rate(&self) -> f64 {
        self.captures as f64 / self.episodes.max(1) as f64
    }
}

/// `policy` on every (map, composition) of `cases` (indices into `setup.all_maps`),
/// `episodes` deterministic episodes each against the scripted criminal.
pub fn evaluate_generalist(
    policy: &GeneralPolicy,
    setup: &GeneralistSetup,
    cases: &[Task],
    episodes: u64,
    seed: u64,
) -> Vec<CompositionCapture> {
    let tasks = &setup.all_maps;
    cases
        .par_iter()
        .map(|task| {
            let captures = evaluate_team(policy, tasks, task, &setup.cfg, episodes, seed);
            let map = tasks.maps[task.map].0.clone();
            CompositionCapture {
                held_out_map: map == HELD_OUT_MAP,
                map,
                team: composition_name(&setup.db, &task.team),
                held_out_team: setup.split.held_out.contains(&task.team),
                episodes,
                captures,
            }
        })
        .collect()
}

/// Map `name`'s arena under `sim`, its horizon as a training run's (1.25 × the unopposed
/// criminal's time at `action_repeat`).
pub(super) fn task_arena(
    data: &DataDir,
    db: &Database,
    name: &str,
    sim: &SimConfig,
    action_repeat: u32,
) -> Result<(String, Arc<Arena>)> {
    map_arena(db, data.map(name, db)?, sim, action_repeat)
}

pub(super) use crate::rl::general::map_arena;

/// What [`validate_with_policy`] judges: the targets and plan of `validate-model`, the
/// policy file and the model.
pub struct PolicyValidation<'a> {
    /// The policy file (`save_policy`'s).
    pub policy: &'a Path,
    /// The model whose f_p is compared.
    pub model: &'a crate::proficiency::ModelChoice,
    /// The scenario's quorum q, as f_p uses it.
    pub quorum: u32,
    /// The maps and areas.
    pub targets: &'a [super::ValidationTarget],
    /// The compositions, episodes, seed and resamples.
    pub plan: &'a super::ValidationPlan,
}

/// The model judged by learned police (`validate-model --policy FILE`): on each target
/// map, every composition of the plan run by the policy file (deterministic actions,
/// the scripted criminal, the training's simulator settings with the map's horizon;
/// composition k's episodes from `episode_seed(seed, k)`), every area scored on those
/// captures with ρ, τ-b, top-1 and their intervals, as for scripted police.
pub fn validate_with_policy(
    db: &Database,
    v: &PolicyValidation,
    on_area: &dyn Fn(&str, &str),
) -> Result<Vec<super::AreaValidation>> {
    v.plan.check()?;
    let file = load_policy(v.policy, db)?;
    let cfg = file.info.config();
    let teams: Vec<Vec<RobotTypeId>> = v
        .plan
        .compositions
        .iter()
        .map(crate::sim::team_of)
        .collect();
    if let Some(t) = teams.iter().find(|t| t.is_empty() || t.len() > MAX_TEAM) {
        return Err(Error::request(format!(
            "--size: teams of {}; the generalist runs teams of 1 to {MAX_TEAM}",
            t.len()
        )));
    }
    let mut out = Vec::new();
    for t in v.targets {
        let arena = map_arena(db, t.map.clone(), &file.info.sim, cfg.action_repeat)?;
        let tasks = TaskSet::new(vec![arena], teams.clone()).map_err(Error::request)?;
        let captures: Vec<u64> = teams
            .iter()
            .enumerate()
            .map(|(k, team)| {
                let task = Task {
                    map: 0,
                    team: team.clone(),
                };
                let seed = crate::sim::episode_seed(v.plan.seed, k as u64);
                evaluate_team(&file.policy, &tasks, &task, &cfg, v.plan.episodes, seed)
            })
            .collect();
        let scored = super::model_jobs::ScoredTarget {
            target: t,
            police: super::model_jobs::ValidationPolice::Learned(v.policy.to_path_buf()),
            captures: &captures,
        };
        out.extend(super::model_jobs::score_areas(
            db, v.quorum, v.model, &scored, v.plan, on_area,
        ));
    }
    Ok(out)
}

/// A policy file run by a team of any fleet on any map: what `evaluate_policy_file` reads.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyEvalRequest {
    /// The policy, the data directory (its robot types are the ones run), the map, the
    /// fleet and the team: the world `mixrl.parallel_env(policy=...)` builds too.
    pub world: PolicyEnvRequest,
    /// Deterministic episodes against the scripted criminal.
    pub episodes: u64,
    /// Seed of the evaluation episodes.
    pub seed: u64,
    /// Faults that strike during every episode, `robot[.terrain].field=factor@Ts`
    /// ([`crate::db::Fault`]): from then on the struck type's robots run as its degraded
    /// copy, in the simulator and in the policy's capability input.
    pub faults: Vec<String>,
}

/// The result of [`evaluate_policy_file`].
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyEval {
    /// The map's name.
    pub map: String,
    /// The police ids, in agent order.
    pub team: Vec<String>,
    /// Their robot types.
    pub types: Vec<String>,
    /// Episodes and captures.
    pub capture: CompositionCapture,
    /// What the policy file says about itself.
    pub info: PolicyInfo,
}

/// The police ids a generalist runs: `team`, or the whole fleet when it is empty;
/// refused outside 1..=[`MAX_TEAM`].
pub(super) fn team_ids(fleet: &crate::db::Fleet, team: &[String]) -> Result<Vec<String>> {
    let ids: Vec<String> = if team.is_empty() {
        fleet.robots().iter().map(|x| x.id.clone()).collect()
    } else {
        team.to_vec()
    };
    if ids.is_empty() || ids.len() > MAX_TEAM {
        return Err(Error::request(format!(
            "--team: {} robots; the generalist runs teams of 1 to {MAX_TEAM}",
            ids.len()
        )));
    }
    Ok(ids)
}

/// Load the policy file and run it on the request's map and team: deterministic
/// actions, the scripted criminal, the training's simulator settings with the map's own
/// horizon. Teams of 1 to [`MAX_TEAM`] of any robot type of the data directory.
pub fn evaluate_policy_file(r: &PolicyEvalRequest) -> Result<PolicyEval> {
    crate::limits::eval_episodes("--episodes", r.episodes)?;
    let v = &r.world;
    let w = policy_world(&PolicyWorldRequest {
        data_dir: v.data_dir.as_deref(),
        policy: &v.policy,
        map: &v.map,
        fleet: &v.fleet,
        team: &v.team,
        faults: &r.faults,
    })?;
    let captures = evaluate_team(
        &w.file.policy,
        &w.tasks,
        &w.task,
        &w.cfg,
        r.episodes,
        r.seed,
    );
    let map = w.tasks.maps[0].0.clone();
    Ok(PolicyEval {
        capture: CompositionCapture {
            map: map.clone(),
            team: composition_name(&w.db, &w.task.team),
            held_out_team: false,
            held_out_map: false,
            episodes: r.episodes,
            captures,
        },
        map,
        types: w
            .task
            .team
            .iter()
            .map(|&t| w.db.robot(t).name.clone())
            .collect(),
        team: w.ids,
        info: w.file.info,
    })
}

/// What [`policy_world`] loads: a policy file run by a team of a fleet on a map.
pub(super) struct PolicyWorldRequest<'a> {
    pub data_dir: Option<&'a Path>,
    pub policy: &'a Path,
    pub map: &'a str,
    pub fleet: &'a str,
    pub team: &'a [String],
    pub faults: &'a [String],
}

/// A policy file and the one task it runs: the database (with the faults' degraded
/// copies), the arena (the training's simulator settings, the map's own horizon, the
/// faults striking in every episode), the police ids and the task.
pub(super) struct PolicyWorld {
    pub db: Database,
    pub file: crate::rl::general::PolicyFile,
    pub cfg: GeneralConfig,
    pub ids: Vec<String>,
    pub tasks: TaskSet,
    pub task: Task,
    pub path: PathBuf,
}

pub(super) fn policy_world(r: &PolicyWorldRequest) -> Result<PolicyWorld> {
    let data = DataDir::resolve(r.data_dir)?;
    let clean = data.database()?;
    let faults = r
        .faults
        .iter()
        .map(|f| crate::db::Fault::parse(f, &clean))
        .collect::<Result<Vec<_>>>()?;
    let (db, switches) = crate::db::with_faults(&clean, &faults)?;
    let path = data.policy_path(r.policy)?;
    let file = load_policy(&path, &db)?;
    let fleet = data.fleet(r.fleet, &clean)?;
    let ids = team_ids(&fleet, r.team)?;
    let team = fleet.team_types(&ids)?;
    let cfg = file.info.config();
    let (map, clean_arena) = task_arena(&data, &db, r.map, &file.info.sim, cfg.action_repeat)?;
    let arena = Arena::with_faults(
        db.clone(),
        clean_arena.map.clone(),
        clean_arena.config.clone(),
        switches,
    )?;
    let tasks = TaskSet::new(vec![(map, arena)], vec![team.clone()]).map_err(Error::request)?;
    Ok(PolicyWorld {
        db,
        file,
        cfg,
        ids,
        tasks,
        task: Task { map: 0, team },
        path,
    })
}

/// A generalist policy's world for one team (`mixrl.parallel_env(policy=...)`): a
/// policy file, a map, a fleet and police ids from it.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyEnvRequest {
    /// Data directory (`None`: the default search).
    pub data_dir: Option<PathBuf>,
    /// The policy: `generalist`, a file, or a generalist run's directory.
    pub policy: PathBuf,
    /// Map: a bundled name or a path.
    pub map: String,
    /// Fleet: a bundled name or a path.
    pub fleet: String,
    /// Police ids (empty: the whole fleet).
    pub team: Vec<String>,
}

/// The run configuration whose world is the policy's evaluation world for the request's
/// team (the training's simulator, observation and control settings, the map's own
/// horizon, R_position on, the scripted criminal: the worlds `eval --policy` plays), and
/// the policy set up for the data directory's robot types.
pub fn policy_run_config(r: &PolicyEnvRequest) -> Result<(RunConfig, GeneralPolicy)> {
    let w = policy_world(&PolicyWorldRequest {
        data_dir: r.data_dir.as_deref(),
        policy: &r.policy,
        map: &r.map,
        fleet: &r.fleet,
        team: &r.team,
        faults: &[],
    })?;
    let data = DataDir::resolve(r.data_dir.as_deref())?;
    let data_dir = std::fs::canonicalize(data.root()).unwrap_or_else(|_| data.root().to_path_buf());
    let arena = &w.tasks.maps[0].1;
    let config = RunConfig {
        run: RunSpec {
            data_dir,
            map: r.map.clone(),
            fleet: r.fleet.clone(),
            robot_types: w
                .task
                .team
                .iter()
                .map(|&t| w.db.robot(t).name.clone())
                .collect(),
            team: w.ids,
            episodes: 1,
            seed: 0,
            proficiency: true,
            prior: PriorKind::None,
            prior_team: Vec::new(),
            prior_f_p: None,
            criminal: CriminalKind::Scripted,
            checkpoint_every: 1,
            preset: Preset::Mappo,
            keep_replay: false,
            data_sha256: Default::default(),
        },
        sim: arena.config.clone(),
        maddpg: MaddpgConfig {
            algorithm: Algorithm::Mappo,
            action_repeat: w.cfg.action_repeat,
            gamma: w.cfg.gamma,
            hidden: w.cfg.hidden,
            ..MaddpgConfig::default()
        },
        learn: w.cfg.learn.clone(),
        ppo: Some(Default::default()),
        tasks: None,
    };
    Ok((config, w.file.policy))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// docs/generalist.md lists the held-out compositions the code holds out.
    #[test]
    fn the_documented_split_is_the_codes() {
        let setup = generalist_setup(None, Head::Concat).unwrap();
        let mut names: Vec<String> = setup
            .split
            .held_out
            .iter()
            .map(|t| composition_name(&setup.db, t))
            .collect();
        names.sort();
        let doc = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/generalist.md"),
        )
        .unwrap();
        let line = format!("- Held-out compositions: {}", names.join(", "));
        assert!(doc.contains(&line), "docs/generalist.md lacks: {line}");
        assert_eq!(setup.split.train.len(), 25);
        assert!(setup.all_maps.maps.iter().any(|m| m.0 == HELD_OUT_MAP));
        assert!(setup.train.maps.iter().all(|m| m.0 != HELD_OUT_MAP));
    }
}

#[cfg(test)]
mod policy_file_tests {
    use super::*;
    use crate::rl::general::{save_policy, GeneralTrainer};

    /// The held-out type's data directory (docs/generalist/owl: the bundled data plus the
    /// robot type `owl`, written after training; fleet `owl`: o1 and o2 owls, f1, i1 and
    /// i2, h1 and h2) copied to `dir`, for tests that add to it or damage it.
    fn user_data(dir: &Path) -> PathBuf {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/generalist/owl");
        for sub in ["capabilities", "maps", "fleets"] {
            std::fs::create_dir_all(dir.join(sub)).unwrap();
            for e in std::fs::read_dir(root.join(sub)).unwrap() {
                let e = e.unwrap();
                std::fs::copy(e.path(), dir.join(sub).join(e.file_name())).unwrap();
            }
        }
        dir.to_path_buf()
    }

    fn request(data: &Path, policy: &Path, team: &[&str]) -> PolicyEvalRequest {
        PolicyEvalRequest {
            world: PolicyEnvRequest {
                data_dir: Some(data.to_path_buf()),
                policy: policy.to_path_buf(),
                map: "library".into(),
                fleet: "owl".into(),
                team: team.iter().map(|s| s.to_string()).collect(),
            },
            episodes: 3,
            seed: 11,
            faults: Vec::new(),
        }
    }

    #[test]
    fn a_saved_policy_runs_a_fleet_and_a_robot_type_written_after_training() {
        let setup = generalist_setup(None, Head::Hyper).unwrap();
        let t = GeneralTrainer::new(setup.train.clone(), setup.cfg.clone(), 5);
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("generalist.safetensors");
        let sim = setup.train.maps[0].1.config.clone();
        let prov = [("seed".to_string(), "5".to_string())].into();
        save_policy(&path, &t.nets.policy, &setup.cfg, &sim, &setup.db, prov).unwrap();
        let data = user_data(&tmp.path().join("data"));
        let got = evaluate_policy_file(&request(&data, &path, &["o1", "i1"])).unwrap();
        assert_eq!(
            (got.map.as_str(), got.types.clone()),
            ("library", vec!["owl".to_string(), "iris".to_string()])
        );
        assert_eq!(got.info.provenance["seed"], "5");
        // The same captures as the policy in memory, set up for the new database.
        let db = DataDir::resolve(Some(&data)).unwrap().database().unwrap();
        let policy = t.nets.policy.for_database(&setup.db, &db).unwrap();
        let team = vec![
            db.robot_by_name("owl").unwrap(),
            db.robot_by_name("iris").unwrap(),
        ];
        let arena = task_arena(
            &DataDir::resolve(Some(&data)).unwrap(),
            &db,
            "library",
            &sim,
            setup.cfg.action_repeat,
        )
        .unwrap();
        let tasks = TaskSet::new(vec![arena], vec![team.clone()]).unwrap();
        let want = evaluate_team(&policy, &tasks, &Task { map: 0, team }, &setup.cfg, 3, 11);
        assert_eq!((got.capture.episodes, got.capture.captures), (3, want));
        // Teams of one and of six run; seven are refused.
        let one = evaluate_policy_file(&request(&data, &path, &["h1"])).unwrap();
        assert_eq!(one.types, ["husky"]);
        let fleet: String = (0..7).map(|k| format!("r{k},iris\n")).collect();
        std::fs::write(
            data.join("fleets").join("big.csv"),
            format!("id,robot\n{fleet}"),
        )
        .unwrap();
        let mut six = request(&data, &path, &["r0", "r1", "r2", "r3", "r4", "r5"]);
        six.world.fleet = "big".into();
        assert_eq!(evaluate_policy_file(&six).unwrap().team.len(), 6);
        six.world.team.push("r6".into());
        let e = evaluate_policy_file(&six).unwrap_err().to_string();
        assert!(e.contains("7 robots") && e.contains("1 to 6"), "{e}");
    }

    #[test]
    fn a_damaged_or_foreign_policy_file_is_refused_with_its_name() {
        let setup = generalist_setup(None, Head::Concat).unwrap();
        let t = GeneralTrainer::new(setup.train.clone(), setup.cfg.clone(), 1);
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("p.safetensors");
        let sim = setup.train.maps[0].1.config.clone();
        save_policy(
            &path,
            &t.nets.policy,
            &setup.cfg,
            &sim,
            &setup.db,
            Default::default(),
        )
        .unwrap();
        let data = user_data(&tmp.path().join("data"));
        let good = std::fs::read(&path).unwrap();
        let cut = tmp.path().join("cut.safetensors");
        std::fs::write(&cut, &good[..good.len() - 8]).unwrap();
        let garbage = tmp.path().join("garbage.safetensors");
        std::fs::write(&garbage, b"not a policy at all").unwrap();
        // Stored settings out of range: the worlds it would build could not run.
        let mut bad_cfg = setup.cfg.clone();
        bad_cfg.action_repeat = 0;
        let stopped = tmp.path().join("stopped.safetensors");
        let (p, db) = (&t.nets.policy, &setup.db);
        save_policy(&stopped, p, &bad_cfg, &sim, db, Default::default()).unwrap();
        let tiny_dt = tmp.path().join("dt.safetensors");
        let mut dt = sim.clone();
        dt.dt_s = 1e-7;
        save_policy(&tiny_dt, p, &setup.cfg, &dt, db, Default::default()).unwrap();
        for (file, needle) in [
            (&cut, "not a policy file"),
            (&garbage, "not a policy file"),
            (&stopped, "action_repeat"),
            (&tiny_dt, "sim.dt_s"),
        ] {
            let e = evaluate_policy_file(&request(&data, file, &["o1"]))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(&file.display().to_string()) && e.contains(needle),
                "{e}"
            );
        }
        // Another terrain set: the inputs would be laid out differently.
        let terr = data.join("capabilities").join("terrains.csv");
        let text = std::fs::read_to_string(&terr)
            .unwrap()
            .replace("water,", "lava,");
        std::fs::write(&terr, text).unwrap();
        let caps = data.join("capabilities").join("capabilities.csv");
        let text = std::fs::read_to_string(&caps)
            .unwrap()
            .replace(",water,", ",lava,");
        std::fs::write(&caps, text).unwrap();
        let e = evaluate_policy_file(&request(&data, &path, &["o1"]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("terrains") && e.contains("lava"), "{e}");
    }
}
