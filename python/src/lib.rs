//! `mixrl._mixrl`: the compiled half of the Python package. Thin: argument conversion
//! and one call into the `mixrl` library each (`mixrl::marl`, `mixrl::query`); the
//! PettingZoo and Gymnasium classes are Python (`mixrl/__init__.py`).

#![forbid(unsafe_code)]

use std::path::PathBuf;

use mixrl::error::parse_choice;
use mixrl::experiment::{PolicyEnvRequest, RunRequest};
use mixrl::marl::{outcome_name, EnvTemplate, MultiEnv, StepBuffers, VecEnv as RustVecEnv};
use mixrl::optimize::SolverKind;
use mixrl::proficiency::ModelKind;
use mixrl::query::{
    plan_areas, team_proficiency, teams as rank_teams, PlanQuery, TeamRow, TeamScoreRequest,
    TeamsRequest, TermRow,
};
use mixrl::rl::{CriminalKind, Preset, PriorKind};
use mixrl::sim::PoliceScript;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

create_exception!(
    _mixrl,
    MixrlError,
    PyValueError,
    "A request mixrl refuses: the same one-line message the command line prints."
);

/// The library's one-line message as a Python error, a leading command-line flag named as
/// the keyword the Python user passed (`--data-dir: ...` becomes `data_dir: ...`).
fn err(e: impl std::fmt::Display) -> PyErr {
    MixrlError::new_err(keyword_named(&e.to_string()))
}

fn keyword_named(message: &str) -> String {
    if let Some((flag, rest)) = message.strip_prefix("--").and_then(|m| m.split_once(':')) {
        if !flag.is_empty() && flag.chars().all(|c| c.is_ascii_lowercase() || c == '-') {
            return format!("{}:{rest}", flag.replace('-', "_"));
        }
    }
    message.to_string()
}

/// The environment's options: the dict `mixrl._env_args` builds from the keywords.
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct EnvOptions {
    map: String,
    fleet: String,
    team: Option<Vec<String>>,
    criminal: String,
    preset: String,
    config: Option<PathBuf>,
    proficiency: bool,
    prior: String,
    area: Option<String>,
    data_dir: Option<PathBuf>,
    run: Option<PathBuf>,
    action_repeat: Option<u32>,
    policy: Option<PathBuf>,
}

fn template(o: EnvOptions) -> PyResult<EnvTemplate> {
    let t = match (&o.run, &o.policy) {
        (Some(_), Some(_)) => return Err(err("run, policy: give one of them")),
        // A generalist run's directory is its policy file.
        (Some(dir), None) if dir.join(mixrl::rl::POLICY_FILE).is_file() => {
            policy_template(&o, dir)?
        }
        (Some(dir), None) => EnvTemplate::from_run(dir).map_err(err)?,
        (None, Some(p)) => policy_template(&o, p)?,
        (None, None) => request_template(&o)?,
    };
    match o.action_repeat {
        Some(k) => t.with_action_repeat(k).map_err(err),
        None => Ok(t),
    }
}

fn policy_template(o: &EnvOptions, policy: &std::path::Path) -> PyResult<EnvTemplate> {
    EnvTemplate::from_policy(&PolicyEnvRequest {
        data_dir: o.data_dir.clone(),
        policy: policy.to_path_buf(),
        map: o.map.clone(),
        fleet: o.fleet.clone(),
        team: o.team.clone().unwrap_or_default(),
    })
    .map_err(err)
}

fn request_template(o: &EnvOptions) -> PyResult<EnvTemplate> {
    // The library's names, as the CLI spells them (criminal "agent" is "learned").
    let criminal: CriminalKind = parse_choice("criminal", &o.criminal).map_err(err)?;
    let preset: Preset = parse_choice("preset", &o.preset).map_err(err)?;
    let prior: PriorKind = parse_choice("prior", &o.prior).map_err(err)?;
    let r = RunRequest {
        data_dir: o.data_dir.clone(),
        map: o.map.clone(),
        fleet: o.fleet.clone(),
        team: o.team.clone().unwrap_or_default(),
        area: o.area.clone(),
        episodes: 1,
        seed: 0,
        proficiency: o.proficiency,
        prior,
        criminal,
        config: o.config.clone(),
        preset,
        checkpoint_every: 1,
        keep_replay: false,
        position: None,
    };
    EnvTemplate::from_request(&r).map_err(err)
}

/// A float32 array of exactly `want` values, C-contiguous or not.
fn actions_of(a: &PyReadonlyArrayDyn<'_, f32>, shape: &[usize]) -> PyResult<Vec<f32>> {
    if a.shape() != shape {
        return Err(err(format!(
            "actions: shape {:?}, expected {:?}",
            a.shape(),
            shape
        )));
    }
    Ok(a.as_array().iter().copied().collect())
}

/// One world (`mixrl.parallel_env` wraps it).
#[pyclass(module = "mixrl._mixrl")]
struct Env {
    template: EnvTemplate,
    world: MultiEnv,
}

#[pymethods]
impl Env {
    #[new]
    fn new(options: EnvOptions, seed: u64, record: bool) -> PyResult<Self> {
        let template = template(options)?;
        let mut world = template.make(seed);
        world.set_recording(record);
        world.reset(seed);
        Ok(Self { template, world })
    }

    /// Agent ids in action order.
    fn agents(&self) -> Vec<String> {
        self.template.agents().to_vec()
    }

    /// Their robot type names.
    fn robot_types(&self) -> Vec<String> {
        self.template.robot_types().to_vec()
    }

    #[getter]
    fn obs_len(&self) -> usize {
        self.template.obs_len()
    }

    #[getter]
    fn state_len(&self) -> usize {
        self.template.state_len()
    }

    #[getter]
    fn max_control_steps(&self) -> u32 {
        self.template.max_control_steps()
    }

    #[getter]
    fn action_repeat(&self) -> u32 {
        self.template.action_repeat()
    }

    #[getter]
    fn seed(&self) -> u64 {
        self.world.seed()
    }

    #[getter]
    fn map_name(&self) -> String {
        self.template.config().run.map.clone()
    }

    /// The environment's run configuration as `config.toml` would hold it.
    fn config_toml(&self) -> String {
        self.template.config().to_toml()
    }

    /// Start episode `seed`; the agents' observations (agents × obs_len, float32).
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyAny>> {
        self.world.reset(seed);
        self.obs(py)
    }

    /// The agents' observations now.
    fn obs<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (n, l) = (self.template.n_agents(), self.template.obs_len());
        let mut v = vec![0f32; n * l];
        self.world.observe(&mut v);
        Ok(PyArray1::from_vec(py, v).reshape([n, l])?.into_any())
    }

    /// Every agent's observation, the criminal's last, concatenated (float32).
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        let mut v = vec![0f32; self.template.state_len()];
        self.world.state(&mut v);
        PyArray1::from_vec(py, v)
    }

    /// Agent `i`'s observation layout (the criminal is the last index, whether it acts
    /// or not): (name, start, len, unit, low, high) per field.
    #[allow(clippy::type_complexity)]
    fn obs_layout(&self, i: usize) -> Vec<(String, usize, usize, String, f64, f64)> {
        self.world
            .obs_layout(i)
            .into_iter()
            .map(|f| (f.name, f.start, f.len, f.unit, f.low, f.high))
            .collect()
    }

    /// The map's extent (x, y) and cell size, metres.
    fn map_geometry(&self) -> ((f64, f64), f64) {
        let (e, c) = self.world.map_geometry();
        ((e[0], e[1]), c)
    }

    /// The scripted police's actions now (`"chase"` or `"intercept"`): police × 2 float32.
    fn scripted_actions<'py>(
        &mut self,
        py: Python<'py>,
        police: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let kind: PoliceScript = parse_choice("police", police).map_err(err)?;
        let v = self.world.scripted_actions(kind);
        let n = v.len() / 2;
        Ok(PyArray1::from_vec(py, v).reshape([n, 2])?.into_any())
    }

    /// The world's generalist policy's deterministic actions now: police × 2 float32.
    fn policy_actions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = self.world.policy_actions().map_err(err)?;
        let n = v.len() / 2;
        Ok(PyArray1::from_vec(py, v).reshape([n, 2])?.into_any())
    }

    /// One control step with `actions` (agents × 2 float32): (obs, rewards, parts,
    /// terminated, truncated, outcome, engaged).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArrayDyn<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyAny>,
        Vec<f64>,
        Vec<[f64; 3]>,
        bool,
        bool,
        &'static str,
        Vec<String>,
    )> {
        let a = actions_of(&actions, &[self.template.n_agents(), 2])?;
        let s = self.world.step(&a).map_err(err)?;
        Ok((
            self.obs(py)?,
            s.rewards,
            s.parts,
            s.terminated,
            s.truncated,
            outcome_name(self.world.status()),
            self.world.engaged(),
        ))
    }

    /// The map, trails and agents as an RGB array (height × width × 3, uint8).
    fn render<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (buf, w, h) = self.world.render_rgb().map_err(err)?;
        Ok(PyArray1::from_vec(py, buf)
            .reshape([h as usize, w as usize, 3])?
            .into_any())
    }

    /// Simulator time of the episode, seconds.
    #[getter]
    fn time_s(&self) -> f64 {
        self.world.time_s()
    }

    /// Control steps taken in this episode.
    #[getter]
    fn control_steps(&self) -> u32 {
        self.world.control_steps()
    }
}

/// Many worlds stepped in parallel with the GIL released (`mixrl.VecEnv` wraps it).
#[pyclass(module = "mixrl._mixrl")]
struct VecEnv {
    inner: RustVecEnv,
}

type VecOut<'py> = (
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyDict>,
);

#[pymethods]
impl VecEnv {
    #[new]
    fn new(
        py: Python<'_>,
        num_envs: usize,
        options: EnvOptions,
        seed: u64,
        threads: usize,
    ) -> PyResult<Self> {
        let t = template(options)?;
        let inner = py
            .detach(|| RustVecEnv::new(&t, num_envs, seed, threads))
            .map_err(err)?;
        Ok(Self { inner })
    }

    fn agents(&self) -> Vec<String> {
        self.inner.template().agents().to_vec()
    }

    fn robot_types(&self) -> Vec<String> {
        self.inner.template().robot_types().to_vec()
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.len()
    }

    #[getter]
    fn threads(&self) -> usize {
        self.inner.threads()
    }

    #[getter]
    fn obs_len(&self) -> usize {
        self.inner.template().obs_len()
    }

    /// Agent `i`'s observation layout, as `Env.obs_layout` gives it (every world's is
    /// the same): (name, start, len, unit, low, high) per field.
    #[allow(clippy::type_complexity)]
    fn obs_layout(&self, i: usize) -> Vec<(String, usize, usize, String, f64, f64)> {
        self.inner
            .template()
            .make(0)
            .obs_layout(i)
            .into_iter()
            .map(|f| (f.name, f.start, f.len, f.unit, f.low, f.high))
            .collect()
    }

    /// Restart every world on episode 0 of stream `seed`: observations (worlds × agents ×
    /// obs_len).
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyAny>> {
        let inner = &mut self.inner;
        py.detach(|| inner.reset(seed));
        let (n, a, l) = self.dims();
        Ok(PyArray1::from_slice(py, &self.inner.last().obs)
            .reshape([n, a, l])?
            .into_any())
    }

    /// Restart world w on episode 0 of its own stream `streams[w]`: observations.
    fn reset_streams<'py>(
        &mut self,
        py: Python<'py>,
        streams: Vec<u64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let inner = &mut self.inner;
        py.detach(|| inner.reset_streams(&streams)).map_err(err)?;
        let (n, a, l) = self.dims();
        Ok(PyArray1::from_slice(py, &self.inner.last().obs)
            .reshape([n, a, l])?
            .into_any())
    }

    /// Step every world (actions: worlds × agents × 2 float32): (obs, rewards,
    /// terminated, truncated, infos) with infos' `final_obs`, `_final_obs`, `outcome`,
    /// `episode_length`, `episode_seed` arrays. The worlds write straight into the
    /// returned arrays on the pool's threads (no copy after the step); `final_obs` starts
    /// as zeros and only the worlds that ended write theirs.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArrayDyn<'py, f32>,
    ) -> PyResult<VecOut<'py>> {
        let (n, a, l) = self.dims();
        let act = actions_of(&actions, &[n, a, 2])?;
        let obs = PyArray1::<f32>::zeros(py, n * a * l, false);
        let final_obs = PyArray1::<f32>::zeros(py, n * a * l, false);
        let rewards = PyArray1::<f32>::zeros(py, n * a, false);
        let terminated = PyArray1::<bool>::zeros(py, n, false);
        let truncated = PyArray1::<bool>::zeros(py, n, false);
        let outcome = PyArray1::<u8>::zeros(py, n, false);
        let length = PyArray1::<u32>::zeros(py, n, false);
        let seed = PyArray1::<u64>::zeros(py, n, false);
        {
            let (mut o, mut f, mut r) =
                (obs.readwrite(), final_obs.readwrite(), rewards.readwrite());
            let (mut te, mut tr) = (terminated.readwrite(), truncated.readwrite());
            let (mut oc, mut len, mut sd) =
                (outcome.readwrite(), length.readwrite(), seed.readwrite());
            let bufs = StepBuffers {
                obs: o.as_slice_mut().map_err(err)?,
                rewards: r.as_slice_mut().map_err(err)?,
                terminated: te.as_slice_mut().map_err(err)?,
                truncated: tr.as_slice_mut().map_err(err)?,
                final_obs: f.as_slice_mut().map_err(err)?,
                outcome: oc.as_slice_mut().map_err(err)?,
                episode_length: len.as_slice_mut().map_err(err)?,
                episode_seed: sd.as_slice_mut().map_err(err)?,
            };
            let inner = &mut self.inner;
            py.detach(|| inner.step_into(&act, bufs)).map_err(err)?;
        }
        let ended: Vec<bool> = {
            let (te, tr) = (terminated.readonly(), truncated.readonly());
            let (te, tr) = (te.as_slice().map_err(err)?, tr.as_slice().map_err(err)?);
            te.iter().zip(tr).map(|(a, b)| *a || *b).collect()
        };
        let infos = PyDict::new(py);
        infos.set_item("final_obs", final_obs.reshape([n, a, l])?)?;
        infos.set_item("_final_obs", PyArray1::from_vec(py, ended))?;
        infos.set_item("outcome", outcome)?;
        infos.set_item("episode_length", length)?;
        infos.set_item("episode_seed", seed)?;
        Ok((
            obs.reshape([n, a, l])?.into_any(),
            rewards.reshape([n, a])?.into_any(),
            terminated,
            truncated,
            infos,
        ))
    }
}

impl VecEnv {
    fn dims(&self) -> (usize, usize, usize) {
        let t = self.inner.template();
        (self.inner.len(), t.n_agents(), t.obs_len())
    }
}

/// One team's f_p per area: a list of dicts.
#[pyfunction]
#[pyo3(signature = (map, robots, fleet, area, xi, model, table, data_dir, config))]
#[allow(clippy::too_many_arguments)]
fn proficiency<'py>(
    py: Python<'py>,
    map: String,
    robots: Vec<String>,
    fleet: String,
    area: Option<String>,
    xi: Option<f64>,
    model: &str,
    table: Option<PathBuf>,
    data_dir: Option<PathBuf>,
    config: Option<PathBuf>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let model = model_kind(model)?;
    let r = TeamScoreRequest {
        data_dir,
        config,
        map,
        fleet,
        robots,
        area,
        xi,
        model,
        table,
    };
    let rows = team_proficiency(&r).map_err(err)?;
    rows.into_iter()
        .map(|s| {
            let d = PyDict::new(py);
            d.set_item("map", s.map)?;
            d.set_item("area", s.area)?;
            d.set_item("size", s.size)?;
            d.set_item("robots", &s.robots)?;
            d.set_item("types", &s.types)?;
            d.set_item("f_p", s.f_p)?;
            d.set_item("proficient", s.proficient)?;
            d.set_item("model", s.model)?;
            Ok(d)
        })
        .collect()
}

/// The model named as the CLI does (`v1`, `calibrated`, `fitted`).
fn model_kind(model: &str) -> PyResult<ModelKind> {
    parse_choice("model", model).map_err(err)
}

/// The options of `mixrl.teams`: the dict the Python wrapper builds from its keywords.
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct TeamsOptions {
    map: String,
    area: Option<String>,
    fleet: String,
    size: Option<(usize, usize)>,
    xi: Option<f64>,
    top: usize,
    model: String,
    table: Option<PathBuf>,
    data_dir: Option<PathBuf>,
    config: Option<PathBuf>,
}

fn team_dict<'py>(py: Python<'py>, t: &TeamRow, model: &str) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("map", &t.map)?;
    d.set_item("area", &t.area)?;
    d.set_item("rank", t.rank)?;
    d.set_item("size", t.size)?;
    d.set_item("robots", &t.robots)?;
    d.set_item("types", &t.types)?;
    d.set_item("f_p", t.f_p)?;
    d.set_item("proficient", t.proficient)?;
    d.set_item("model", model)?;
    Ok(d)
}

fn add_term(d: &Bound<'_, PyDict>, f: &TermRow) -> PyResult<()> {
    d.set_item("terrain", &f.terrain)?;
    d.set_item("cells", f.cells)?;
    d.set_item("a_e_m2", f.a_e_m2)?;
    d.set_item("w_e", f.w_e)?;
    d.set_item("s_e", f.s_e)?;
    d.set_item("o_e", f.o_e)?;
    d.set_item("f_eta", f.f_eta)?;
    d.set_item("capture_rate", f.capture_rate)?;
    Ok(())
}

/// `mixrl teams` from the library: one dict per ranked team, or with `explain` one per
/// team and terrain; every dict names the model that scored it.
#[pyfunction]
fn teams<'py>(
    py: Python<'py>,
    options: TeamsOptions,
    explain: bool,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let o = options;
    let r = TeamsRequest {
        data_dir: o.data_dir,
        config: o.config,
        map: o.map,
        area: o.area,
        fleet: o.fleet,
        size: o.size,
        xi: o.xi,
        top: o.top,
        model: model_kind(&o.model)?,
        table: o.table,
    };
    let answer = py.detach(|| rank_teams(&r)).map_err(err)?;
    let mut out = Vec::new();
    for (t, terms) in answer.rows.iter().zip(&answer.explain) {
        if !explain {
            out.push(team_dict(py, t, &answer.model)?);
            continue;
        }
        for f in terms {
            let d = team_dict(py, t, &answer.model)?;
            add_term(&d, f)?;
            out.push(d);
        }
    }
    Ok(out)
}

/// The options of `mixrl.plan`: the dict the Python wrapper builds from its keywords.
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct PlanOptions {
    map: String,
    fleet: String,
    areas: Vec<String>,
    size: Option<(u32, u32)>,
    kmax: Option<u32>,
    xi: Option<f64>,
    tau: Option<f64>,
    solver: String,
    time_limit: Option<f64>,
    allow_uncovered: bool,
    model: String,
    table: Option<PathBuf>,
    data_dir: Option<PathBuf>,
    config: Option<PathBuf>,
}

/// `mixrl plan` from the library: one dict per area (the CSV's columns, `f_p_area`
/// and `model` too); an infeasible request raises with the CLI's message.
#[pyfunction]
fn plan<'py>(py: Python<'py>, options: PlanOptions) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let o = options;
    let solver: SolverKind = parse_choice("solver", &o.solver).map_err(err)?;
    let q = PlanQuery {
        data_dir: o.data_dir,
        config: o.config,
        map: o.map,
        fleet: o.fleet,
        areas: o.areas,
        size: o.size,
        kmax: o.kmax,
        xi: o.xi,
        tau: o.tau,
        solver,
        time_limit: o.time_limit,
        allow_uncovered: o.allow_uncovered,
        model: model_kind(&o.model)?,
        table: o.table,
    };
    let answer = py.detach(|| plan_areas(&q)).map_err(err)?;
    answer
        .rows
        .iter()
        .map(|r| {
            let d = PyDict::new(py);
            d.set_item("map", &r.map)?;
            d.set_item("area", &r.area)?;
            d.set_item("size", r.size)?;
            d.set_item("robots", &r.robots)?;
            d.set_item("types", &r.types)?;
            d.set_item("f_p", r.f_p)?;
            d.set_item("log_f_p", r.log_f_p)?;
            d.set_item("t_q_s", r.t_q_s)?;
            d.set_item("f_p_area", r.f_p_area)?;
            d.set_item("model", &answer.model)?;
            Ok(d)
        })
        .collect()
}

/// The seed of episode `k` of stream `seed` (SplitMix64), as the CLI's batches use.
#[pyfunction]
fn episode_seed(seed: u64, k: u64) -> u64 {
    EnvTemplate::episode_seed(seed, k)
}

#[pymodule]
fn _mixrl(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Env>()?;
    m.add_class::<VecEnv>()?;
    m.add_function(wrap_pyfunction!(proficiency, m)?)?;
    m.add_function(wrap_pyfunction!(teams, m)?)?;
    m.add_function(wrap_pyfunction!(plan, m)?)?;
    m.add_function(wrap_pyfunction!(episode_seed, m)?)?;
    m.add("MixrlError", m.py().get_type::<MixrlError>())?;
    Ok(())
}
