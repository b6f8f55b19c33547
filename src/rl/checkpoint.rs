//! Checkpoints: everything a training run needs to continue exactly where it stopped.
//!
//! A checkpoint is a directory `checkpoints/epNNNNNNNN/` holding
//! - `model.safetensors`: actors, critics, their targets and both Adams' moments, each
//!   `[agents, parameters]` f32 (the layout of [`super::Mlp`]);
//! - `replay.safetensors`: the replay buffer's filled rows;
//! - `meta.toml`: counters, Adam step counts, the RNG streams' positions, the byte length
//!   the run's CSV files had, and the SHA-256 of both safetensors files.
//!
//! Every file is written to a temporary name and renamed; the text file
//! `checkpoints/latest` names the newest complete checkpoint and is replaced last, so a
//! run killed at any moment leaves the previous checkpoint intact. Loading verifies the
//! hashes and every shape before anything is changed.

#![forbid(unsafe_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rand_chacha::ChaCha8Rng;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::general::{GeneralNets, GeneralTrainer};
use super::mappo::{MappoNets, MappoTrainer};
use super::mlp::{Mlp, MlpShape};
use super::ppo::ValueNorm;
use super::train::Trainer;
use crate::db::write_atomic;
use crate::error::{DataError, Error, Result};

#[cfg(target_endian = "big")]
compile_error!("checkpoints store f32 as little-endian bytes by reinterpretation");

/// Format version written into every `meta.toml`: 2 stores the replay buffer's next
/// observations only where they differ from the following row's observation; format 1
/// (every next observation) still loads.
pub const FORMAT: u32 = 2;

/// Position of one ChaCha8 stream.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RngState {
    /// The 32-byte seed, hex.
    pub seed: String,
    /// Stream number.
    pub stream: u64,
    /// Word position (a u128, as decimal text).
    pub word_pos: String,
}

impl RngState {
    fn of(rng: &ChaCha8Rng) -> Self {
        Self {
            seed: hex(&rng.get_seed()),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos().to_string(),
        }
    }

    /// Move `rng` (built from the same run seed) to this position, after checking that it
    /// is the same stream.
    fn apply(&self, rng: &mut ChaCha8Rng, file: &Path, field: &str) -> Result<()> {
        let bad = |m: String| Error::from(DataError::new(file, None, field, m));
        if self.seed != hex(&rng.get_seed()) || self.stream != rng.get_stream() {
            return Err(bad("belongs to a different run seed".into()));
        }
        let pos: u128 = self
            .word_pos
            .parse()
            .map_err(|_| bad(format!("word_pos '{}' is not a number", self.word_pos)))?;
        rng.set_word_pos(pos);
        Ok(())
    }
}

/// The contents of `meta.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckpointMeta {
    /// [`FORMAT`].
    pub format: u32,
    /// Episodes finished.
    pub episodes: u64,
    /// Control steps taken.
    pub steps: u64,
    /// Updates done.
    pub updates: u64,
    /// Adam steps of the actors and of the critics.
    pub adam_t: [u64; 2],
    /// Replay rows held and the ring's write position.
    pub replay: [u64; 2],
    /// Exploration noise stream.
    pub noise_rng: RngState,
    /// Replay sampling stream.
    pub sample_rng: RngState,
    /// Byte length of the run's CSV files at the checkpoint (by file name).
    pub csv_bytes: BTreeMap<String, u64>,
    /// SHA-256 of each file of the checkpoint (by file name).
    pub sha256: BTreeMap<String, String>,
    /// MAPPO runs: each network's value normaliser (count, mean, sum of squared
    /// deviations); absent for MADDPG runs.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub value_norm: Vec<[f64; 3]>,
    /// SHA-256 of each CSV file's first `csv_bytes` bytes (by file name): a changed row
    /// before the checkpoint is refused on resume. Absent in checkpoints written before
    /// it was recorded.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub csv_sha256: BTreeMap<String, String>,
    /// SHA-256 of the run's original config (`checkpoints/config.toml`) with its episode
    /// target set to 0 (the one key `--extend-to` changes): the two copies edited alike
    /// are refused too. Absent in checkpoints written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config_sha256: Option<String>,
}

/// The digest [`CheckpointMeta::config_sha256`] records of the config file at `path`.
fn config_digest(path: &Path) -> Result<String> {
    let text = String::from_utf8(read(path)?).map_err(|_| bad(path, "", "not UTF-8"))?;
    let mut v: toml::Table =
        toml::from_str(&text).map_err(|e| bad(path, "", e.message().trim().to_string()))?;
    if let Some(toml::Value::Table(run)) = v.get_mut("run") {
        run.insert("episodes".into(), toml::Value::Integer(0));
    }
    Ok(sha256_hex(
        toml::to_string(&v).expect("a table serializes").as_bytes(),
    ))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 of `bytes`, hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

const MODEL: &str = "model.safetensors";
const REPLAY: &str = "replay.safetensors";
const META: &str = "meta.toml";
const LATEST: &str = "latest";
/// The marker that a checkpoint of the run was sealed once.
const SEALED: &str = "sealed";
const NEXT_OBS: &str = "replay.next_obs";
const NEXT_LINK: &str = "replay.next_link";
const NEXT_REST: &str = "replay.next_obs_rest";

/// Rows of a two-dimensional tensor `name` (its first dimension), before its shape is checked.
fn st_rows(st: &SafeTensors, path: &Path, name: &str) -> Result<usize> {
    let v = st
        .tensor(name)
        .map_err(|e| bad(path, name, format!("missing tensor: {e}")))?;
    Ok(v.shape().first().copied().unwrap_or(0))
}

fn serialize(tensors: Vec<(&str, &[f32], Vec<usize>)>, info: &str) -> Result<Vec<u8>> {
    let views: Vec<(String, TensorView)> = tensors
        .into_iter()
        .map(|(name, data, shape)| {
            let v = TensorView::new(Dtype::F32, shape, bytemuck::cast_slice(data))
                .expect("shape matches the data");
            (name.to_string(), v)
        })
        .collect();
    // One metadata key only: safetensors writes its metadata map in hash order.
    let meta = std::collections::HashMap::from([("mixrl".to_string(), info.to_string())]);
    safetensors::serialize(views, Some(meta))
        .map_err(|e| Error::request(format!("safetensors: {e}")))
}

fn model_tensors(t: &Trainer) -> Vec<(&str, &[f32], Vec<usize>)> {
    let m = &t.model;
    let (a, ac) = (m.agents, m.critic.agents);
    let (pa, pc) = (m.actor.shape.len(), m.critic.shape.len());
    vec![
        ("actor", &m.actor.params[..], vec![a, pa]),
        ("critic", &m.critic.params[..], vec![ac, pc]),
        ("target_actor", &m.target_actor.params[..], vec![a, pa]),
        ("target_critic", &m.target_critic.params[..], vec![ac, pc]),
        ("actor.adam_m", &m.actor_opt.m[..], vec![a, pa]),
        ("actor.adam_v", &m.actor_opt.v[..], vec![a, pa]),
        ("critic.adam_m", &m.critic_opt.m[..], vec![ac, pc]),
        ("critic.adam_v", &m.critic_opt.v[..], vec![ac, pc]),
    ]
}

fn shape_info(t: &Trainer) -> String {
    let m = &t.model;
    format!(
        "agents={} obs_len={} act_len={} hidden={}",
        m.agents, m.obs_len, m.act_len, m.actor.shape.hidden
    )
}

/// Write a checkpoint of `t` under `root` (the run's `checkpoints/`), with the run's CSV
/// byte lengths, and its replay buffer when `with_replay` (a checkpoint without one has
/// no `replay.safetensors` and no hash for it: it serves evaluation, and a resume only of
/// a finished run); returns its directory. Older checkpoints are removed once `latest`
/// names the new one.
pub fn save(
    t: &Trainer,
    root: &Path,
    csv_bytes: BTreeMap<String, u64>,
    with_replay: bool,
) -> Result<PathBuf> {
    let name = checkpoint_dir(root, t.episodes)?;
    let info = shape_info(t);
    let model = serialize(model_tensors(t), &info)?;
    let len = t.replay.len();
    let replay = if with_replay {
        // The next observations are stored only where they are not the following row's
        // observation (episode ends, the newest row): half the bytes of the full buffer.
        let (link, rest) = t.replay.next_obs_compact();
        let wo = t.replay.obs_width();
        let mut replay_t: Vec<(&str, &[f32], Vec<usize>)> = t
            .replay
            .fields()
            .into_iter()
            .filter(|(n, _, _)| *n != NEXT_OBS)
            .map(|(n, d, w)| (n, d, vec![len, w]))
            .collect();
        replay_t.push((NEXT_LINK, &link, vec![len]));
        replay_t.push((NEXT_REST, &rest, vec![rest.len() / wo.max(1), wo]));
        Some(serialize(replay_t, &info)?)
    } else {
        None
    };
    let mut files = vec![(MODEL, &model[..])];
    files.extend(replay.as_deref().map(|r| (REPLAY, r)));
    let meta = CheckpointMeta {
        format: FORMAT,
        episodes: t.episodes,
        steps: t.steps,
        updates: t.updates_done,
        adam_t: [t.model.actor_opt.t, t.model.critic_opt.t],
        replay: [len as u64, t.replay.next_slot() as u64],
        noise_rng: RngState::of(&t.noise_rng),
        sample_rng: RngState::of(&t.sample_rng),
        csv_bytes,
        sha256: BTreeMap::new(),
        value_norm: Vec::new(),
        csv_sha256: BTreeMap::new(),
        config_sha256: None,
    };
    commit(root, &name, &files, meta)
}

/// Create the directory of the checkpoint after `episodes` episodes under `root`; its name.
fn checkpoint_dir(root: &Path, episodes: u64) -> Result<String> {
    let name = format!("ep{episodes:08}");
    let dir = root.join(&name);
    std::fs::create_dir_all(&dir).map_err(|source| Error::Write { path: dir, source })?;
    Ok(name)
}

/// Write `files` into checkpoint `name` under `root` (created before), then its
/// meta.toml with their hashes, then `latest`; remove the older checkpoints.
fn commit(
    root: &Path,
    name: &str,
    files: &[(&str, &[u8])],
    mut meta: CheckpointMeta,
) -> Result<PathBuf> {
    let dir = root.join(name);
    for (file, bytes) in files {
        meta.sha256.insert(file.to_string(), sha256_hex(bytes));
        write_atomic(&dir.join(file), bytes)?;
    }
    // Every run has its original config there (the checkpoint tests' bare roots do not).
    let original = root.join("config.toml");
    if original.exists() {
        meta.config_sha256 = Some(config_digest(&original)?);
    }
    let run_dir = root.parent().unwrap_or(root);
    for (file, &len) in &meta.csv_bytes {
        let digest = prefix_sha256(&run_dir.join(file), len)?;
        meta.csv_sha256.insert(file.clone(), digest);
    }
    let text = toml::to_string(&meta).expect("meta serializes");
    write_atomic(&dir.join(META), text.as_bytes())?;
    // `latest` names the checkpoint and holds meta.toml's SHA-256, so an edited
    // meta.toml (counters, CSV lengths, RNG positions) is refused, not trusted.
    write_atomic(
        &root.join(LATEST),
        format!("{name}\nmeta.toml sha256 {}\n", sha256_hex(text.as_bytes())).as_bytes(),
    )?;
    // Written after `latest` names a checkpoint, once: from then on `latest` reading
    // `none` is an edit, not a kill before the first checkpoint.
    let sealed = root.join(SEALED);
    if !sealed.exists() {
        write_atomic(
            &sealed,
            b"a checkpoint was sealed: latest never reads none again\n",
        )?;
    }
    for other in checkpoint_names(root) {
        if other != name {
            let _ = std::fs::remove_dir_all(root.join(other));
        }
    }
    Ok(dir)
}

/// SHA-256 of the first `len` bytes of `path` (an error when it is shorter).
pub fn prefix_sha256(path: &Path, len: u64) -> Result<String> {
    let bytes = read(path)?;
    let n = usize::try_from(len).unwrap_or(usize::MAX);
    let head = bytes.get(..n).ok_or_else(|| {
        bad(
            path,
            "",
            format!(
                "{} bytes, shorter than the {len} the checkpoint recorded",
                bytes.len()
            ),
        )
    })?;
    Ok(sha256_hex(head))
}

/// Mark a new run's `checkpoints/` as holding no checkpoint yet: `latest` reads `none`.
/// Every run has a `latest` from its creation on, so a missing one is damage, never a
/// fresh start.
pub fn seal_empty(root: &Path) -> Result<()> {
    write_atomic(&root.join(LATEST), b"none\n")
}

/// Whether `name` is one the program writes for a checkpoint: `ep` and eight digits.
pub fn is_checkpoint_name(name: &str) -> bool {
    name.len() == 10 && name.starts_with("ep") && name[2..].bytes().all(|b| b.is_ascii_digit())
}

/// The checkpoint directories under `root` (names the program wrote only), oldest
/// first.
pub fn checkpoint_names(root: &Path) -> Vec<String> {
    let mut out: Vec<String> = std::fs::read_dir(root)
        .map(|entries| {
            entries
                .flatten()
                .filter(|e| e.path().is_dir())
                .filter_map(|e| e.file_name().to_str().map(str::to_string))
                .filter(|n| is_checkpoint_name(n))
                .collect()
        })
        .unwrap_or_default();
    out.sort();
    out
}

/// A checkpoint read from disk and verified.
#[derive(Debug)]
pub struct Loaded {
    /// Its directory.
    pub dir: PathBuf,
    /// Its metadata.
    pub meta: CheckpointMeta,
    model: Vec<u8>,
}

fn read(path: &Path) -> Result<Vec<u8>> {
    crate::error::read_regular(path)
}

fn bad(path: &Path, field: &str, msg: impl Into<String>) -> Error {
    DataError::new(path, None, field, msg).into()
}

fn verified(dir: &Path, meta: &CheckpointMeta, file: &str) -> Result<Vec<u8>> {
    let path = dir.join(file);
    let bytes = read(&path)?;
    let want = meta
        .sha256
        .get(file)
        .ok_or_else(|| bad(&dir.join(META), "sha256", format!("no hash for {file}")))?;
    let got = sha256_hex(&bytes);
    if &got != want {
        return Err(bad(
            &path,
            "sha256",
            format!(
                "the file is corrupted or truncated ({} bytes, hash {}…, meta.toml says {}…)",
                bytes.len(),
                &got[..12],
                &want[..want.len().min(12)]
            ),
        ));
    }
    Ok(bytes)
}

/// Read and verify the checkpoint `latest` names under `root`; `None` when it reads
/// `none` (a run killed before its first checkpoint was sealed: any half-written
/// checkpoint directory is ignored, and removed by the next checkpoint). A missing
/// `latest` is refused: every run writes one when it is created, so nothing under
/// `checkpoints/` can be verified without it.
pub fn load_newest(root: &Path) -> Result<Option<Loaded>> {
    let latest = root.join(LATEST);
    if !latest.exists() {
        return Err(bad(
            &latest,
            "",
            "missing: every run writes it when created and at each checkpoint, and without it the checkpoints cannot be verified (restore the file, or start a new run)",
        ));
    }
    let text = String::from_utf8(read(&latest)?).map_err(|_| bad(&latest, "", "not text"))?;
    if text.lines().next().map(str::trim) == Some("none") {
        // `none` is written once, when the run is created, and replaced when the first
        // checkpoint is sealed (which leaves SEALED behind).
        if root.join(SEALED).exists() {
            return Err(bad(
                &latest,
                "",
                format!("reads none, but a checkpoint of this run was sealed ({SEALED} is here): a run writes none only before its first checkpoint (an edited file? restore it, or start a new run)"),
            ));
        }
        return Ok(None);
    }
    load_sealed(root, &latest, &text).map(Some)
}

/// Read and verify the newest checkpoint under `root` (the one `latest` names).
pub fn load_latest(root: &Path) -> Result<Loaded> {
    let latest = root.join(LATEST);
    let text = String::from_utf8(read(&latest)?).map_err(|_| bad(&latest, "", "not text"))?;
    load_sealed(root, &latest, &text)
}

/// The checkpoint that `latest` (at path `latest`, holding `text`) names, verified
/// against the meta.toml hash it holds.
fn load_sealed(root: &Path, latest: &Path, text: &str) -> Result<Loaded> {
    let mut lines = text.lines();
    let name = lines.next().unwrap_or("").trim().to_string();
    if !is_checkpoint_name(&name) {
        return Err(bad(
            latest,
            "",
            format!("'{name}' is not a checkpoint name"),
        ));
    }
    // `latest` is written whole (a temporary file renamed), so a missing hash line is an
    // edit or a run from before the hash was recorded: either way unverifiable.
    let meta_hash = match lines.next().map(str::trim) {
        None | Some("") => {
            return Err(bad(
                latest,
                "",
                format!("names {name} without meta.toml's hash (an edited file, or a run written before 2026-12-17): the checkpoint cannot be verified"),
            ))
        }
        Some(l) => match l.strip_prefix("meta.toml sha256 ") {
            Some(h) => h.to_string(),
            None => return Err(bad(latest, "", format!("unexpected line '{l}'"))),
        },
    };
    load_named(root, &name, &meta_hash)
}

fn load_named(root: &Path, name: &str, want: &str) -> Result<Loaded> {
    let dir = root.join(name);
    let meta_path = dir.join(META);
    let raw = read(&meta_path)?;
    let got = sha256_hex(&raw);
    if got != want {
        return Err(bad(
            &meta_path,
            "sha256",
            format!(
                "meta.toml was changed after it was written (hash {}…, checkpoints/latest says {}…)",
                &got[..12],
                &want[..want.len().min(12)]
            ),
        ));
    }
    let text = String::from_utf8(raw).map_err(|_| bad(&meta_path, "", "not UTF-8"))?;
    let meta: CheckpointMeta = toml::from_str(&text).map_err(|e| {
        let (line, field) = match e.span() {
            Some(sp) => (Some(crate::error::line_col(&text, sp.start).0), ""),
            None => (None, ""),
        };
        Error::from(DataError::new(
            &meta_path,
            line,
            field,
            e.message().trim().to_string(),
        ))
    })?;
    if !(1..=FORMAT).contains(&meta.format) {
        return Err(bad(
            &meta_path,
            "format",
            format!("{} is not a supported format (1 to {FORMAT})", meta.format),
        ));
    }
    if let Some(want) = &meta.config_sha256 {
        let original = root.join("config.toml");
        if &config_digest(&original)? != want {
            return Err(bad(
                &original,
                "sha256",
                "the run's original config was changed after the checkpoint recorded it",
            ));
        }
    }
    let model = verified(&dir, &meta, MODEL)?;
    Ok(Loaded { dir, meta, model })
}

fn tensor(st: &SafeTensors, path: &Path, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
    let v = st
        .tensor(name)
        .map_err(|e| bad(path, name, format!("missing tensor: {e}")))?;
    if v.dtype() != Dtype::F32 || v.shape() != shape {
        return Err(bad(
            path,
            name,
            format!(
                "{:?} {:?}, expected F32 {shape:?} (a checkpoint of another team or network size?)",
                v.dtype(),
                v.shape()
            ),
        ));
    }
    let out: Vec<f32> = v
        .data()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    if let Some(k) = out.iter().position(|x| !x.is_finite()) {
        return Err(bad(path, name, format!("value {k} is {}", out[k])));
    }
    Ok(out)
}

fn parse<'a>(bytes: &'a [u8], path: &Path) -> Result<SafeTensors<'a>> {
    SafeTensors::deserialize(bytes)
        .map_err(|e| bad(path, "", format!("not a safetensors file: {e}")))
}

impl Loaded {
    /// Whether the checkpoint holds the replay buffer (every checkpoint but a finished
    /// run's last one, unless the run keeps it).
    pub fn has_replay(&self) -> bool {
        self.meta.sha256.contains_key(REPLAY)
    }

    /// The actors alone (for evaluation), checked against the expected shape.
    pub fn actor(&self, agents: usize, shape: MlpShape) -> Result<Mlp> {
        let path = self.dir.join(MODEL);
        let st = parse(&self.model, &path)?;
        Ok(Mlp {
            agents,
            shape,
            params: tensor(&st, &path, "actor", &[agents, shape.len()])?,
        })
    }

    /// Put the whole training state into `t` (built from the same run config). Nothing in
    /// `t` changes unless every file, hash and shape checks out.
    pub fn restore(&self, t: &mut Trainer) -> Result<()> {
        let path = self.dir.join(MODEL);
        let meta_path = self.dir.join(META);
        let st = parse(&self.model, &path)?;
        let a = t.model.agents;
        let (sa, sc) = (t.model.actor.shape, t.model.critic.shape);
        let ga = |n: &str| tensor(&st, &path, n, &[a, sa.len()]);
        let ac = t.model.critic.agents;
        let gc = |n: &str| tensor(&st, &path, n, &[ac, sc.len()]);
        let (actor, target_actor, am, av) = (
            ga("actor")?,
            ga("target_actor")?,
            ga("actor.adam_m")?,
            ga("actor.adam_v")?,
        );
        let (critic, target_critic, cm, cv) = (
            gc("critic")?,
            gc("target_critic")?,
            gc("critic.adam_m")?,
            gc("critic.adam_v")?,
        );
        let mut replay = t.replay.clone();
        if self.has_replay() {
            let rpath = self.dir.join(REPLAY);
            let rbytes = verified(&self.dir, &self.meta, REPLAY)?;
            let rst = parse(&rbytes, &rpath)?;
            let [len, next] = self.meta.replay;
            let widths = t.replay.fields().map(|f| (f.0, f.2));
            let mut fields: [Vec<f32>; 5] = Default::default();
            for (slot, (name, w)) in fields.iter_mut().zip(widths) {
                if name != NEXT_OBS || self.meta.format == 1 {
                    *slot = tensor(&rst, &rpath, name, &[len as usize, w])?;
                }
            }
            if self.meta.format >= 2 {
                // Format 2 stores link flags and the unlinked rows' next observations.
                let wo = t.replay.obs_width();
                let link = tensor(&rst, &rpath, NEXT_LINK, &[len as usize])?;
                let k = st_rows(&rst, &rpath, NEXT_REST)?;
                let rest = tensor(&rst, &rpath, NEXT_REST, &[k, wo])?;
                fields[3] = t
                    .replay
                    .expand_next_obs(len as usize, next as usize, &fields[0], &link, &rest)
                    .map_err(|m| bad(&rpath, NEXT_LINK, m))?;
            }
            replay
                .restore(len as usize, next as usize, fields)
                .map_err(|m| bad(&meta_path, "replay", m))?;
        }
        let mut noise = t.noise_rng.clone();
        let mut sample = t.sample_rng.clone();
        self.meta
            .noise_rng
            .apply(&mut noise, &meta_path, "noise_rng")?;
        self.meta
            .sample_rng
            .apply(&mut sample, &meta_path, "sample_rng")?;
        // Everything checked: commit.
        let m = &mut t.model;
        m.actor.params = actor;
        m.target_actor.params = target_actor;
        m.actor_opt.m = am;
        m.actor_opt.v = av;
        m.critic.params = critic;
        m.target_critic.params = target_critic;
        m.critic_opt.m = cm;
        m.critic_opt.v = cv;
        m.actor_opt.t = self.meta.adam_t[0];
        m.critic_opt.t = self.meta.adam_t[1];
        t.replay = replay;
        t.noise_rng = noise;
        t.sample_rng = sample;
        t.episodes = self.meta.episodes;
        t.steps = self.meta.steps;
        t.updates_done = self.meta.updates;
        t.pending_updates.clear();
        Ok(())
    }
}

fn mappo_tensors(n: &MappoNets) -> Vec<(&'static str, &[f32], Vec<usize>)> {
    let k = n.nets();
    let (pa, pc) = (n.actor.shape.len(), n.critic.shape.len());
    let l = n.log_std.len() / k.max(1);
    vec![
        ("actor", &n.actor.params[..], vec![k, pa]),
        ("critic", &n.critic.params[..], vec![k, pc]),
        ("log_std", &n.log_std[..], vec![k, l]),
        ("actor.adam_m", &n.actor_opt.m[..], vec![k, pa]),
        ("actor.adam_v", &n.actor_opt.v[..], vec![k, pa]),
        ("critic.adam_m", &n.critic_opt.m[..], vec![k, pc]),
        ("critic.adam_v", &n.critic_opt.v[..], vec![k, pc]),
        ("log_std.adam_m", &n.log_std_opt.m[..], vec![k, l]),
        ("log_std.adam_v", &n.log_std_opt.v[..], vec![k, l]),
    ]
}

fn mappo_info(n: &MappoNets) -> String {
    format!(
        "mappo nets={} obs_len={} hidden={} learned={}",
        n.nets(),
        n.obs_len,
        n.actor.shape.hidden,
        n.learned()
    )
}

/// Write a checkpoint of the MAPPO run `t` under `root`: its networks, optimiser moments
/// and value normalisers (MAPPO keeps no replay buffer and, between iterations, no world
/// state); returns its directory.
pub fn save_mappo(
    t: &MappoTrainer,
    root: &Path,
    csv_bytes: BTreeMap<String, u64>,
) -> Result<PathBuf> {
    let name = checkpoint_dir(root, t.episodes)?;
    let model = serialize(mappo_tensors(&t.nets), &mappo_info(&t.nets))?;
    let meta = CheckpointMeta {
        format: FORMAT,
        episodes: t.episodes,
        steps: t.steps,
        updates: t.updates_done,
        adam_t: [t.nets.actor_opt.t, t.nets.critic_opt.t],
        replay: [0, 0],
        noise_rng: RngState::of(&t.noise_rng),
        sample_rng: RngState::of(&t.sample_rng),
        csv_bytes,
        sha256: BTreeMap::new(),
        value_norm: t.nets.norms.iter().map(|n| n.to_array()).collect(),
        csv_sha256: BTreeMap::new(),
        config_sha256: None,
    };
    commit(root, &name, &[(MODEL, &model[..])], meta)
}

impl Loaded {
    /// A MAPPO checkpoint's networks and optimiser state, checked against `template`'s
    /// shapes (built from the same run config).
    pub fn mappo_nets(&self, template: &MappoNets) -> Result<MappoNets> {
        let path = self.dir.join(MODEL);
        let meta_path = self.dir.join(META);
        let st = parse(&self.model, &path)?;
        let mut n = template.clone();
        let shapes: Vec<(&str, Vec<usize>)> = mappo_tensors(template)
            .into_iter()
            .map(|(name, _, shape)| (name, shape))
            .collect();
        let mut got = Vec::new();
        for (name, shape) in &shapes {
            got.push(tensor(&st, &path, name, shape)?);
        }
        if self.meta.value_norm.len() != n.nets() {
            return Err(bad(
                &meta_path,
                "value_norm",
                format!(
                    "{} normalisers for {} networks (not a MAPPO checkpoint of this run?)",
                    self.meta.value_norm.len(),
                    n.nets()
                ),
            ));
        }
        if let Some(k) = self
            .meta
            .value_norm
            .iter()
            .position(|v| !v.iter().all(|x| x.is_finite()) || v[0] < 0.0 || v[2] < 0.0)
        {
            return Err(bad(
                &meta_path,
                "value_norm",
                format!("entry {k} is out of range"),
            ));
        }
        let mut it = got.into_iter();
        let mut next = || it.next().expect("one tensor per name");
        n.actor.params = next();
        n.critic.params = next();
        n.log_std = next();
        n.actor_opt.m = next();
        n.actor_opt.v = next();
        n.critic_opt.m = next();
        n.critic_opt.v = next();
        n.log_std_opt.m = next();
        n.log_std_opt.v = next();
        n.actor_opt.t = self.meta.adam_t[0];
        n.critic_opt.t = self.meta.adam_t[1];
        n.log_std_opt.t = self.meta.adam_t[0];
        n.norms = self
            .meta
            .value_norm
            .iter()
            .map(|&a| ValueNorm::from_array(a))
            .collect();
        Ok(n)
    }

    /// Put the whole MAPPO training state into `t` (built from the same run config).
    /// Nothing in `t` changes unless every file, hash and shape checks out.
    pub fn restore_mappo(&self, t: &mut MappoTrainer) -> Result<()> {
        let meta_path = self.dir.join(META);
        let nets = self.mappo_nets(&t.nets)?;
        let mut noise = t.noise_rng.clone();
        let mut sample = t.sample_rng.clone();
        self.meta
            .noise_rng
            .apply(&mut noise, &meta_path, "noise_rng")?;
        self.meta
            .sample_rng
            .apply(&mut sample, &meta_path, "sample_rng")?;
        t.nets = nets;
        t.noise_rng = noise;
        t.sample_rng = sample;
        t.episodes = self.meta.episodes;
        t.steps = self.meta.steps;
        t.updates_done = self.meta.updates;
        t.pending_updates.clear();
        Ok(())
    }
}

fn general_tensors(n: &GeneralNets) -> Vec<(&'static str, &[f32], Vec<usize>)> {
    let (pa, pc) = (n.policy.actor.params.len(), n.critic.params.len());
    let l = n.policy.log_std.len();
    vec![
        ("actor", &n.policy.actor.params[..], vec![pa]),
        ("critic", &n.critic.params[..], vec![pc]),
        ("log_std", &n.policy.log_std[..], vec![l]),
        ("actor.adam_m", &n.actor_opt.m[..], vec![pa]),
        ("actor.adam_v", &n.actor_opt.v[..], vec![pa]),
        ("critic.adam_m", &n.critic_opt.m[..], vec![pc]),
        ("critic.adam_v", &n.critic_opt.v[..], vec![pc]),
        ("log_std.adam_m", &n.log_std_opt.m[..], vec![l]),
        ("log_std.adam_v", &n.log_std_opt.v[..], vec![l]),
    ]
}

/// Write a checkpoint of the generalist run `t` under `root`: both set networks, the
/// log-std, the three Adams' moments and the value normaliser (every episode draws from
/// its own stream, so the minibatch shuffles' stream is the one RNG to keep; it fills
/// both of `meta.toml`'s stream fields); returns its directory.
pub fn save_general(
    t: &GeneralTrainer,
    root: &Path,
    csv_bytes: BTreeMap<String, u64>,
) -> Result<PathBuf> {
    let name = checkpoint_dir(root, t.episodes)?;
    let n = &t.nets;
    let info = format!(
        "generalist head={} hidden={} embed={}",
        n.policy.actor.shape.head.name(),
        n.policy.actor.shape.hidden,
        n.policy.actor.shape.embed
    );
    let model = serialize(general_tensors(n), &info)?;
    let meta = CheckpointMeta {
        format: FORMAT,
        episodes: t.episodes,
        steps: t.steps,
        updates: t.updates,
        adam_t: [n.actor_opt.t, n.critic_opt.t],
        replay: [0, 0],
        noise_rng: RngState::of(&t.sample_rng),
        sample_rng: RngState::of(&t.sample_rng),
        csv_bytes,
        sha256: BTreeMap::new(),
        value_norm: vec![n.norm.to_array()],
        csv_sha256: BTreeMap::new(),
        config_sha256: None,
    };
    commit(root, &name, &[(MODEL, &model[..])], meta)
}

impl Loaded {
    /// Put a generalist checkpoint's whole training state into `t` (built from the same
    /// run config). Nothing in `t` changes unless every file, hash and shape checks out.
    pub fn restore_general(&self, t: &mut GeneralTrainer) -> Result<()> {
        let path = self.dir.join(MODEL);
        let meta_path = self.dir.join(META);
        let st = parse(&self.model, &path)?;
        let mut got = Vec::new();
        for (name, _, shape) in general_tensors(&t.nets) {
            got.push(tensor(&st, &path, name, &shape)?);
        }
        let norm = match self.meta.value_norm.as_slice() {
            [v] if v.iter().all(|x| x.is_finite()) && v[0] >= 0.0 && v[2] >= 0.0 => {
                ValueNorm::from_array(*v)
            }
            _ => {
                return Err(bad(
                    &meta_path,
                    "value_norm",
                    "a generalist checkpoint holds one finite normaliser with a count and a spread at least 0",
                ))
            }
        };
        let mut sample = t.sample_rng.clone();
        self.meta
            .sample_rng
            .apply(&mut sample, &meta_path, "sample_rng")?;
        let mut nets = t.nets.clone();
        let mut it = got.into_iter();
        let mut next = || it.next().expect("one tensor per name");
        nets.policy.actor.params = next();
        nets.critic.params = next();
        nets.policy.log_std = next()
            .try_into()
            .map_err(|_| bad(&path, "log_std", "not two values"))?;
        for v in [
            &mut nets.actor_opt.m,
            &mut nets.actor_opt.v,
            &mut nets.critic_opt.m,
            &mut nets.critic_opt.v,
            &mut nets.log_std_opt.m,
            &mut nets.log_std_opt.v,
        ] {
            *v = next();
        }
        nets.actor_opt.t = self.meta.adam_t[0];
        nets.critic_opt.t = self.meta.adam_t[1];
        nets.log_std_opt.t = self.meta.adam_t[0];
        nets.norm = norm;
        t.nets = nets;
        t.sample_rng = sample;
        t.episodes = self.meta.episodes;
        t.steps = self.meta.steps;
        t.updates = self.meta.updates;
        t.pending_updates.clear();
        Ok(())
    }
}
