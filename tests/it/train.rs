//! `mixrl train` / `eval` on the built binary: learning on a tiny map, determinism,
//! resume after a cut or a real kill, damaged checkpoints, bad configs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::util::{assert_error, csv_rows, files, mixrl, stderr, stdout, Row};

/// A data directory with the bundled capabilities, a 14 × 10 walled yard (criminal spawn
/// on the left, the site on the right, police spawns above and below the middle) and a
/// fleet of two Iris drones.
pub(crate) fn tiny_data() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("data");
    for sub in ["capabilities", "maps", "fleets"] {
        std::fs::create_dir_all(root.join(sub)).unwrap();
    }
    let caps = crate::util::data_dir().join("capabilities");
    for f in ["terrains.csv", "robots.csv", "capabilities.csv"] {
        std::fs::copy(caps.join(f), root.join("capabilities").join(f)).unwrap();
    }
    let (w, h) = (14, 10);
    let mut grid = String::new();
    for y in 0..h {
        let row: String = (0..w)
            .map(|x| {
                if x == 0 || y == 0 || x == w - 1 || y == h - 1 {
                    '#'
                } else {
                    '.'
                }
            })
            .collect();
        grid.push_str(&row);
        grid.push('\n');
    }
    let map = format!(
        "name = \"tiny\"\ncell_size = 2.0\ngrid = \"\"\"\n{grid}\"\"\"\n\
         [[areas]]\nname = \"yard\"\nx0 = 0\ny0 = 0\nx1 = {}\ny1 = {}\n\
         [[sois]]\nname = \"gate\"\nx = {}\ny = 5\n\
         [[police_spawns]]\nx = 7\ny = 2\n[[police_spawns]]\nx = 7\ny = 7\n\
         [[criminal_spawns]]\nx = 1\ny = 5\n",
        w - 1,
        h - 1,
        w - 2
    );
    std::fs::write(root.join("maps/tiny.toml"), map).unwrap();
    std::fs::write(root.join("fleets/pair.csv"), "id,robot\np1,iris\np2,iris\n").unwrap();
    std::fs::write(
        root.join("fleets/trio.csv"),
        "id,robot\np1,iris\np2,iris\np3,firefly\n",
    )
    .unwrap();
    dir
}

pub(crate) fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Small networks and batches, updates every 5 control steps after 200 transitions, a
/// 500-transition ring (it wraps within a few episodes).
const SMALL: &str =
    "[maddpg]\nbatch_size = 64\nwarmup = 200\nupdate_every = 5\nbuffer_size = 500\nhidden = 16\n";

/// `train` on the tiny yard with the pair fleet against the scripted criminal.
pub(crate) fn train_args(data: &Path, cfg: &Path, out: &Path) -> Vec<String> {
    let data_dir = data.join("data");
    [
        "train",
        "--data-dir",
        data_dir.to_str().unwrap(),
        "--map",
        "tiny",
        "--fleet",
        "pair",
        "--criminal",
        "scripted",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]
    .map(String::from)
    .to_vec()
}

/// [`train`] that must succeed.
pub(crate) fn train_ok(
    data: &Path,
    cfg: &Path,
    out: &Path,
    extra: &[&str],
) -> std::process::Output {
    let o = train(data, cfg, out, extra);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    o
}

/// `mixrl train` on the tiny yard under the paper preset, unless `extra` names another.
pub(crate) fn train(data: &Path, cfg: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = train_args(data, cfg, out);
    if !extra.contains(&"--preset") {
        args.extend(["--preset", "paper"].map(String::from));
    }
    args.extend(extra.iter().map(|s| s.to_string()));
    mixrl(&args.iter().map(String::as_str).collect::<Vec<_>>())
}

pub(crate) fn assert_same_files(a: &Path, b: &Path) {
    let (fa, fb) = (files(a), files(b));
    assert_eq!(
        fa.keys().collect::<Vec<_>>(),
        fb.keys().collect::<Vec<_>>(),
        "different file sets"
    );
    for (k, v) in &fa {
        assert!(
            v == &fb[k],
            "{k} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

fn success_rate(csv: &str) -> f64 {
    csv_rows(csv)[0]["success_rate"].parse().unwrap()
}

/// Success rate of `run`'s deterministic police over 100 evaluation episodes of seed 7.
pub(crate) fn eval_success(run: &Path) -> f64 {
    let o = mixrl(&[
        "eval",
        "--run",
        run.to_str().unwrap(),
        "--episodes",
        "100",
        "--seed",
        "7",
        "--format",
        "csv",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    success_rate(&stdout(&o))
}

#[test]
fn the_matd3_preset_learns_the_papers_two_police_rule_on_the_tiny_yard() {
    // The paper's rule (two police within 1.0 m), two Iris against the scripted criminal,
    // the matd3 preset (`tuned` until session 20) with a small budget: 30 demonstration episodes, then 2,970 of its
    // own. Measured with the release binary: 100, 97, 93, 100 % on seeds 1-4 (98, 100,
    // 98, 100 % before learn.critic_state joined the preset), where the
    // paper preset with the same budget captures in 0 % (docs/training.md).
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(
        tmp,
        "tuned_small.toml",
        "[maddpg]\nbatch_size = 128\nwarmup = 1000\nbuffer_size = 50000\nhidden = 32\nupdate_every = 5\n\
         [learn]\ndemo_episodes = 30\nnoise_decay_episodes = 200\n",
    );
    let run = tmp.join("tuned");
    train_ok(
        tmp,
        &cfg,
        &run,
        &["--preset", "matd3", "--episodes", "3000", "--seed", "2"],
    );
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(config.contains("quorum = 2") && config.contains("capture_radius_m = 1.0"));
    let after = eval_success(&run);
    assert!(
        after >= 0.6,
        "matd3 preset: success {after} on the two-police rule"
    );
}

#[test]
fn trained_police_capture_far_more_often_than_untrained_ones() {
    let data = tiny_data();
    let tmp = data.path();
    // One police within 2 m captures (quorum 1): a task MADDPG learns in a few hundred
    // episodes. The untrained run has no update (warm-up 1,000 > one episode's steps).
    let cfg = write(
        tmp,
        "learn.toml",
        "[sim]\ncapture_radius_m = 2.0\nquorum = 1\n[maddpg]\nbatch_size = 256\nwarmup = 1000\nupdate_every = 5\nbuffer_size = 50000\nhidden = 32\n",
    );
    let eval = eval_success;
    let untrained = tmp.join("untrained");
    train_ok(tmp, &cfg, &untrained, &["--episodes", "1", "--seed", "2"]);
    let trained = tmp.join("trained");
    train_ok(tmp, &cfg, &trained, &["--episodes", "500", "--seed", "2"]);
    let (before, after) = (eval(&untrained), eval(&trained));
    assert!(
        after >= before + 0.3,
        "success before training {before}, after {after}"
    );
}

/// The small run several tests cut, kill and resume: 8 episodes, a checkpoint every 3.
const EIGHT_EPISODES: [&str; 6] = ["--episodes", "8", "--checkpoint-every", "3", "--seed", "5"];

/// [`EIGHT_EPISODES`] trained without a stop into `tmp/uncut`: what every cut run must
/// end equal to.
fn uncut_run(tmp: &Path, cfg: &Path) -> PathBuf {
    let uncut = tmp.join("uncut");
    train_ok(tmp, cfg, &uncut, &EIGHT_EPISODES);
    uncut
}

/// The learned policies of `run` (trained from seed 5) through the simulator's report,
/// map and replay: `simulate` runs the episodes `eval` runs and agrees with its rate.
fn check_learned_policies(tmp: &Path, run: &Path) {
    let svg = tmp.join("ep0.svg");
    let rec = tmp.join("ep0.json");
    let o = mixrl(&[
        "simulate",
        "--policy",
        run.to_str().unwrap(),
        "--episodes",
        "6",
        "--svg",
        svg.to_str().unwrap(),
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // Without --seed, simulate runs the episodes eval runs: the run's seed (5).
    assert!(stdout(&o).starts_with(
        "tiny: team p1+p2 (learned policies) vs the scripted criminal, 6 episodes, seed 5\n"
    ));
    let sim_rate = stdout(&o)
        .lines()
        .nth(1)
        .unwrap()
        .split(" (95%")
        .next()
        .unwrap()
        .to_string();
    let e = mixrl(&["eval", "--run", run.to_str().unwrap(), "--episodes", "6"]);
    assert!(stdout(&e).contains(", seed 5\n"), "{}", stdout(&e));
    assert_eq!(
        stdout(&e)
            .lines()
            .nth(1)
            .unwrap()
            .split(" (95%")
            .next()
            .unwrap(),
        sim_rate
    );
    assert!(std::fs::read_to_string(&svg).unwrap().starts_with("<svg"));
    let replay: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&rec).unwrap()).unwrap();
    let ids: Vec<&str> = replay["agents"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["id"].as_str().unwrap())
        .collect();
    assert_eq!(ids, ["p1", "p2", "criminal"]);
    assert!(replay["positions"].as_array().unwrap().len() > 10);
}

#[test]
fn same_seed_gives_identical_files_and_a_cut_run_resumes_byte_identical() {
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(tmp, "small.toml", SMALL);
    let common = EIGHT_EPISODES;
    let uncut = tmp.join("uncut");
    train_ok(
        tmp,
        &cfg,
        &uncut,
        &[&common[..], &["--threads", "2"]].concat(),
    );
    let again = tmp.join("again");
    train_ok(
        tmp,
        &cfg,
        &again,
        &[&common[..], &["--threads", "1"]].concat(),
    );
    assert_same_files(&uncut, &again);
    let progress = std::fs::read_to_string(uncut.join("progress.csv")).unwrap();
    assert!(
        progress.lines().count() > 20,
        "too few updates:\n{progress}"
    );
    assert_eq!(
        std::fs::read_to_string(uncut.join("episodes.csv"))
            .unwrap()
            .lines()
            .count(),
        9
    );

    // Cut after episode 5: the last checkpoint is at 3, so episodes 4 and 5 are on disk
    // but not in the checkpoint; resume must drop and redo them.
    let cut = tmp.join("cut");
    let o = train_ok(
        tmp,
        &cfg,
        &cut,
        &[&common[..], &["--stop-after", "5"]].concat(),
    );
    assert!(stderr(&o).contains("--resume"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(cut.join("episodes.csv"))
            .unwrap()
            .lines()
            .count(),
        6
    );
    let o = mixrl(&["train", "--resume", cut.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_same_files(&uncut, &cut);
    check_learned_policies(tmp, &uncut);

    // A finished run resumes to nothing.
    let o = mixrl(&["train", "--resume", cut.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0));
    assert!(
        stderr(&o).contains("all 8 episodes are done"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_run_killed_at_a_random_moment_resumes_byte_identical() {
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(tmp, "small.toml", SMALL);
    let common = [
        "--episodes",
        "40",
        "--checkpoint-every",
        "2",
        "--seed",
        "9",
        "--preset",
        "paper",
    ];
    let uncut = tmp.join("uncut");
    let t0 = std::time::Instant::now();
    train_ok(tmp, &cfg, &uncut, &common);
    let wall = t0.elapsed();
    assert_killed_runs_resume_as(
        &uncut,
        tmp,
        &|killed| {
            [
                train_args(tmp, &cfg, killed),
                common.map(String::from).to_vec(),
            ]
            .concat()
        },
        Kills {
            kills: 4,
            checkpoints: 18,
            every: 2,
            per_checkpoint: wall.div_f64(20.0),
            seed: 0x5EED,
        },
    );
}

/// The kills of [`assert_killed_runs_resume_as`]: `kills` runs, each killed after its
/// checkpoint at `every` × U{0..`checkpoints`} episodes plus U[0, 1) × `per_checkpoint`
/// (about one checkpoint's time), drawn from `seed`.
pub(crate) struct Kills {
    pub kills: usize,
    pub checkpoints: u64,
    pub every: u64,
    pub per_checkpoint: std::time::Duration,
    pub seed: u64,
}

/// SIGKILL (no chance to clean up) runs started with `args(dir)` at moments drawn from a
/// seeded stream and tied to the run's own progress (its `latest` checkpoint), not to a
/// wall time that a loaded machine stretches: before the first checkpoint, between two,
/// in the middle of writing one. Every resumed run ends byte-identical to `uncut`, and
/// at least two kills hit a running process.
pub(crate) fn assert_killed_runs_resume_as(
    uncut: &Path,
    tmp: &Path,
    args: &dyn Fn(&Path) -> Vec<String>,
    k: Kills,
) {
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(k.seed);
    let mut interrupted = 0;
    for i in 0..k.kills {
        let killed = tmp.join(format!("killed{i}"));
        let after_episode = k.every * rand::Rng::random_range(&mut rng, 0..k.checkpoints);
        let extra = k
            .per_checkpoint
            .mul_f64(rand::Rng::random_range(&mut rng, 0.0..1.0));
        let mut child = Command::new(env!("CARGO_BIN_EXE_mixrl"))
            .args(args(&killed))
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let at = wait_for_checkpoint(&mut child, &killed, after_episode);
        std::thread::sleep(extra);
        if child.try_wait().unwrap().is_none() {
            child.kill().unwrap();
            interrupted += 1;
        }
        child.wait().unwrap();
        if killed.join("config.toml").exists() {
            let o = mixrl(&["train", "--resume", killed.to_str().unwrap()]);
            assert_eq!(
                o.status.code(),
                Some(0),
                "kill {i} {extra:?} after {at}: {}",
                stderr(&o)
            );
            assert_same_files(uncut, &killed);
        }
    }
    assert!(
        interrupted >= 2,
        "only {interrupted} of {} kills hit a running process",
        k.kills
    );
}

/// Wait until the run in `dir` has a checkpoint at `episode` or later (episode 0: its
/// config.toml exists) or `child` has ended; the moment reached, in words.
pub(crate) fn wait_for_checkpoint(
    child: &mut std::process::Child,
    dir: &Path,
    episode: u64,
) -> String {
    let reached = || -> bool {
        if episode == 0 {
            return dir.join("config.toml").exists();
        }
        let latest = std::fs::read_to_string(dir.join("checkpoints/latest")).unwrap_or_default();
        let name = latest.lines().next().unwrap_or("");
        name.strip_prefix("ep")
            .and_then(|n| n.parse::<u64>().ok())
            .is_some_and(|n| n >= episode)
    };
    while !reached() && child.try_wait().unwrap().is_none() {
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    format!("checkpoint {episode}")
}

/// A resume of the cut run `lost` keeps a user's files in checkpoints/ that look a little
/// like ours, removes the temporary files a killed writer left, and ends as `uncut`.
fn check_strays_survive_a_resume(lost: &Path, uncut: &Path) {
    std::fs::create_dir_all(lost.join("checkpoints/ep_notes")).unwrap();
    std::fs::write(lost.join("checkpoints/ep_notes/mine.txt"), "keep me").unwrap();
    std::fs::write(lost.join("checkpoints/epilogue.txt"), "keep me too").unwrap();
    std::fs::write(lost.join(".mixrl-AbC123"), "half a file").unwrap();
    let o = mixrl(&["train", "--resume", lost.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(!lost.join(".mixrl-AbC123").exists(), "stray temporary kept");
    for f in ["ep_notes/mine.txt", "epilogue.txt"] {
        assert!(lost.join("checkpoints").join(f).exists(), "{f} deleted");
        std::fs::remove_file(lost.join("checkpoints").join(f)).unwrap();
    }
    std::fs::remove_dir(lost.join("checkpoints/ep_notes")).unwrap();
    assert_same_files(uncut, lost);
}

#[test]
fn a_resume_trusts_no_edited_meta_survives_a_deleted_latest_and_touches_only_its_own_files() {
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(tmp, "small.toml", SMALL);
    let common = EIGHT_EPISODES;
    let uncut = uncut_run(tmp, &cfg);
    let cut_run = |name: &str| {
        let d = tmp.join(name);
        train_ok(
            tmp,
            &cfg,
            &d,
            &[&common[..], &["--stop-after", "7"]].concat(),
        );
        d
    };
    // An edited meta.toml (here: fewer CSV bytes, which would drop rows) is refused.
    let edited = cut_run("edited");
    let meta = edited.join("checkpoints/ep00000006/meta.toml");
    let text = std::fs::read_to_string(&meta).unwrap();
    let changed = text.replacen("episodes = 6", "episodes = 5", 1);
    assert_ne!(text, changed);
    std::fs::write(&meta, changed).unwrap();
    let before = files(&edited);
    let o = mixrl(&["train", "--resume", edited.to_str().unwrap()]);
    assert_error(&o, &["meta.toml", "changed after it was written"]);
    assert_eq!(files(&edited), before, "a refused resume changed files");

    // `latest` deleted: nothing under checkpoints/ can be verified, so the resume is
    // refused (neither a restart from episode 0 nor an unverified checkpoint).
    let lost = cut_run("lost");
    std::fs::remove_file(lost.join("checkpoints/latest")).unwrap();
    let before = files(&lost);
    let o = mixrl(&["train", "--resume", lost.to_str().unwrap()]);
    assert_error(&o, &["checkpoints/latest", "missing"]);
    assert_eq!(files(&lost), before, "a refused resume changed files");
    // So are a missing original config and a changed row before the checkpoint.
    let orig = cut_run("orig");
    std::fs::remove_file(orig.join("checkpoints/config.toml")).unwrap();
    let o = mixrl(&["train", "--resume", orig.to_str().unwrap()]);
    assert_error(&o, &["checkpoints/config.toml", "cannot read"]);
    let flipped = cut_run("flipped");
    let csv = flipped.join("episodes.csv");
    let mut bytes = std::fs::read(&csv).unwrap();
    let k = bytes.iter().rposition(|&b| b == b'\n').unwrap() / 2;
    bytes[k] = if bytes[k] == b'1' { b'2' } else { b'1' };
    std::fs::write(&csv, &bytes).unwrap();
    let before = files(&flipped);
    let o = mixrl(&["train", "--resume", flipped.to_str().unwrap()]);
    assert_error(
        &o,
        &["episodes.csv", "sha256", "changed after the checkpoint"],
    );
    assert_eq!(files(&flipped), before, "a refused resume changed files");
    // report reads the same rows and refuses them the same way; an intact run reports.
    let out = tmp.join("rep");
    let report = |run: &Path| {
        let (run, out) = (run.to_str().unwrap(), out.to_str().unwrap());
        mixrl(&["report", "--run", run, "--out", out])
    };
    assert_error(&report(&flipped), &["episodes.csv", "sha256"]);
    let o = report(&uncut);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));

    // A user's files in checkpoints/ that look a little like ours stay; the temporary
    // files a killed writer left are removed.
    check_strays_survive_a_resume(&cut_run("strays"), &uncut);
}

/// Issue 26: eval (and everything that loads a run's policies: simulate --run, compare,
/// replay) checks what a resume checks: a flipped byte in episodes.csv, an edited
/// config.toml or a missing original config are refused naming the file; an intact
/// run evaluates.
#[test]
fn eval_refuses_a_damaged_run_as_a_resume_does() {
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(tmp, "small.toml", SMALL);
    let run = |name: &str| {
        let d = tmp.join(name);
        train_ok(
            tmp,
            &cfg,
            &d,
            &[&EIGHT_EPISODES[..], &["--stop-after", "7"]].concat(),
        );
        d
    };
    let eval = |d: &Path| mixrl(&["eval", "--run", d.to_str().unwrap(), "--episodes", "2"]);
    let intact = run("intact");
    let o = eval(&intact);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let flipped = run("flipped");
    let csv = flipped.join("episodes.csv");
    let mut bytes = std::fs::read(&csv).unwrap();
    let k = bytes.iter().rposition(|&b| b == b'\n').unwrap() / 2;
    bytes[k] = if bytes[k] == b'1' { b'2' } else { b'1' };
    std::fs::write(&csv, &bytes).unwrap();
    assert_error(
        &eval(&flipped),
        &["episodes.csv", "sha256", "changed after the checkpoint"],
    );
    let sim = mixrl(&[
        "simulate",
        "--run",
        flipped.to_str().unwrap(),
        "--episodes",
        "1",
    ]);
    assert_error(&sim, &["episodes.csv", "sha256"]);
    let edited = run("edited");
    let path = edited.join("config.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let changed = text.replacen("gamma = ", "gamma = 0.5\n# was ", 1);
    assert_ne!(text, changed);
    std::fs::write(&path, changed).unwrap();
    assert_error(&eval(&edited), &["config.toml", "gamma"]);
    let orig = run("orig");
    std::fs::remove_file(orig.join("checkpoints/config.toml")).unwrap();
    assert_error(&eval(&orig), &["checkpoints/config.toml", "cannot read"]);
}

#[test]
fn a_diverging_run_stops_at_the_update_and_keeps_its_last_good_checkpoint() {
    let data = tiny_data();
    let tmp = data.path();
    // Adam with lr 1e30: the first critic step blows the Q values up.
    let cfg = write(tmp, "boom.toml", &format!("{SMALL}lr = 1e30\n"));
    let run = tmp.join("boom");
    let o = train(
        tmp,
        &cfg,
        &run,
        &["--episodes", "40", "--checkpoint-every", "2", "--seed", "1"],
    );
    // Progress lines, then one error line.
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let last = err.lines().last().unwrap();
    for needle in [
        "training diverged at update 0",
        "agent 0",
        "is NaN",
        "last good one: episode 4",
    ] {
        assert!(last.contains(needle), "{needle:?} not in {last}");
    }
    assert!(!err.contains("panicked"));
    let latest = std::fs::read_to_string(run.join("checkpoints/latest")).unwrap();
    assert!(latest.starts_with("ep00000004\n"), "{latest}");
    // The good checkpoint still loads (evaluation works), and a resume meets the same
    // divergence again, deterministically.
    let o = mixrl(&["eval", "--run", run.to_str().unwrap(), "--episodes", "2"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let again = mixrl(&["train", "--resume", run.to_str().unwrap()]);
    assert_eq!(again.status.code(), Some(2));
    assert!(stderr(&again).contains("training diverged at update 0 (control step 200, episode 5)"));
}

#[test]
fn a_second_writer_on_a_run_directory_fails_at_once_and_changes_nothing() {
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(tmp, "small.toml", SMALL);
    let run = tmp.join("run");
    train_ok(
        tmp,
        &cfg,
        &run,
        &["--episodes", "6", "--checkpoint-every", "3"],
    );
    // Another process (this test) holds the lock: resume fails at once, nothing changes.
    let before = files(&run);
    {
        let mut held = std::fs::OpenOptions::new()
            .write(true)
            .open(run.join("lock"))
            .unwrap();
        held.try_lock().unwrap();
        held.set_len(0).unwrap();
        std::io::Write::write_all(&mut held, b"4242\n").unwrap();
        let o = mixrl(&["train", "--resume", run.to_str().unwrap()]);
        assert_error(&o, &["another mixrl process", "pid 4242", "lock"]);
        assert_eq!(files(&run), before, "a refused resume changed the run");
    }
    // The lock dies with its holder.
    let o = mixrl(&["train", "--resume", run.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));

    // Two real processes: the second fails naming the first, which is still running.
    let long = tmp.join("long");
    let mut first = Command::new(env!("CARGO_BIN_EXE_mixrl"))
        .args(train_args(tmp, &cfg, &long))
        .args(["--preset", "paper", "--episodes", "1000000"])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while !long.join("episodes.csv").exists() {
        assert!(t0.elapsed().as_secs() < 60, "the run did not start");
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let second = mixrl(&["train", "--resume", long.to_str().unwrap()]);
    assert!(first.try_wait().unwrap().is_none(), "the first run ended");
    first.kill().unwrap();
    first.wait().unwrap();
    assert_error(
        &second,
        &["another mixrl process", &format!("pid {}", first.id())],
    );
}

/// The finished run `lean` (6 episodes, no replay kept) still evaluates and resumes to
/// nothing; an extension and a hand-edited config.toml are refused and change nothing.
fn check_a_finished_lean_run(lean: &Path) {
    // It still evaluates, and resuming the finished run is a no-op.
    let o = mixrl(&["eval", "--run", lean.to_str().unwrap(), "--episodes", "3"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let before = files(lean);
    let o = mixrl(&["train", "--resume", lean.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(files(lean), before);
    // Extending it cannot be exact: refused, nothing changed.
    let before = files(lean);
    let o = mixrl(&[
        "train",
        "--resume",
        lean.to_str().unwrap(),
        "--extend-to",
        "10",
    ]);
    assert_error(&o, &["no replay buffer", "episode 6", "--keep-replay"]);
    assert_eq!(files(lean), before);
    // A hand-edited config.toml is refused, naming the key, and nothing changes.
    let cfg_path = lean.join("config.toml");
    let text = std::fs::read_to_string(&cfg_path).unwrap();
    std::fs::write(&cfg_path, text.replace("episodes = 6", "episodes = 10")).unwrap();
    let before = files(lean);
    let o = mixrl(&["train", "--resume", lean.to_str().unwrap()]);
    assert_error(
        &o,
        &[
            "config.toml",
            "run.episodes",
            "changed since the run was created",
        ],
    );
    assert_eq!(files(lean), before);
}

/// The replay file of a 6-episode run in format 2: no next observation that repeats the
/// following row's. 6 episodes end 6 times, and the newest row has no successor: at most
/// 7 stored next observations, each row's link flag 0 or 1.
fn check_replay_format_2(replay: &Path) {
    let bytes = std::fs::read(replay).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    assert!(
        st.tensor("replay.next_obs").is_err(),
        "the redundant tensor is stored"
    );
    let rows = st.tensor("replay.obs").unwrap().shape()[0];
    let link = st.tensor("replay.next_link").unwrap();
    assert_eq!(link.shape(), [rows]);
    let rest = st.tensor("replay.next_obs_rest").unwrap().shape()[0];
    let unlinked = link
        .data()
        .chunks_exact(4)
        .filter(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]) == 0.0)
        .count();
    assert_eq!(unlinked, rest);
    assert!(
        (1..=7).contains(&rest),
        "{rest} of {rows} rows store their next observation"
    );
    assert!(rows > 100, "{rows}");
}

#[test]
fn a_finished_run_drops_its_replay_buffer_unless_asked_to_keep_it() {
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(tmp, "small.toml", SMALL);
    let ck = |run: &Path| {
        let name = std::fs::read_to_string(run.join("checkpoints/latest")).unwrap();
        run.join("checkpoints").join(name.lines().next().unwrap())
    };
    let lean = tmp.join("lean");
    train_ok(
        tmp,
        &cfg,
        &lean,
        &["--episodes", "6", "--checkpoint-every", "3"],
    );
    let dir = ck(&lean);
    assert!(dir.ends_with("ep00000006"), "{}", dir.display());
    assert!(dir.join("model.safetensors").exists());
    assert!(
        !dir.join("replay.safetensors").exists(),
        "the final checkpoint kept the replay"
    );
    let meta = std::fs::read_to_string(dir.join("meta.toml")).unwrap();
    assert!(!meta.contains("replay.safetensors"), "{meta}");
    check_a_finished_lean_run(&lean);

    // With --keep-replay the buffer stays and the run extends exactly: 6 episodes, then
    // 4 more, give the rows of 10 in one go.
    let kept = tmp.join("kept");
    train_ok(
        tmp,
        &cfg,
        &kept,
        &[
            "--episodes",
            "6",
            "--checkpoint-every",
            "3",
            "--keep-replay",
        ],
    );
    assert!(ck(&kept).join("replay.safetensors").exists());
    check_replay_format_2(&ck(&kept).join("replay.safetensors"));
    let o = mixrl(&[
        "train",
        "--resume",
        kept.to_str().unwrap(),
        "--extend-to",
        "10",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let whole = tmp.join("whole");
    train_ok(
        tmp,
        &cfg,
        &whole,
        &[
            "--episodes",
            "10",
            "--checkpoint-every",
            "3",
            "--keep-replay",
        ],
    );
    for f in ["episodes.csv", "progress.csv"] {
        assert_eq!(
            std::fs::read(kept.join(f)).unwrap(),
            std::fs::read(whole.join(f)).unwrap(),
            "{f}"
        );
    }
}

/// Runs of [`EIGHT_EPISODES`] killed while writing their first checkpoint: `latest` still
/// reads `none`, the checkpoint directory holds a model but no meta.toml (or a meta.toml
/// that `latest` never sealed). The resume starts over and ends byte-identical to `uncut`.
fn check_a_kill_inside_the_first_checkpoint(tmp: &Path, cfg: &Path, uncut: &Path) {
    for (k, sealed_meta) in [false, true].into_iter().enumerate() {
        let run = tmp.join(format!("first{k}"));
        train_ok(
            tmp,
            cfg,
            &run,
            &[&EIGHT_EPISODES[..], &["--stop-after", "2"]].concat(),
        );
        let latest = run.join("checkpoints/latest");
        assert_eq!(std::fs::read_to_string(&latest).unwrap(), "none\n");
        let half = run.join("checkpoints/ep00000003");
        std::fs::create_dir_all(&half).unwrap();
        std::fs::write(half.join("model.safetensors"), b"half a model").unwrap();
        if sealed_meta {
            std::fs::write(half.join("meta.toml"), "format = 2\nepisodes = 3\n").unwrap();
        }
        let o = mixrl(&["train", "--resume", run.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        assert_same_files(uncut, &run);
    }
}

/// `run`'s config.toml says a smaller target than its original: without the marker an
/// `--extend-to` writes before its two configs, that is a target lowered by hand, which
/// a resume refuses (it used to restore the original's target silently).
fn check_a_lowered_target_is_not_an_extension(run: &Path) {
    let o = mixrl(&["train", "--resume", run.to_str().unwrap()]);
    assert_error(
        &o,
        &[
            "config.toml",
            "run.episodes",
            "changed since the run was created",
        ],
    );
}

#[test]
fn a_kill_inside_the_first_checkpoint_or_an_extension_leaves_a_run_that_resumes() {
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(tmp, "small.toml", SMALL);
    let uncut = uncut_run(tmp, &cfg);
    check_a_kill_inside_the_first_checkpoint(tmp, &cfg, &uncut);
    // Killed between --extend-to's two config writes (the original first): the next
    // plain resume finishes the extension, as one run to 10 episodes does.
    let long = [
        "--episodes",
        "10",
        "--checkpoint-every",
        "3",
        "--keep-replay",
    ];
    let whole = tmp.join("whole");
    train_ok(tmp, &cfg, &whole, &long);
    let ext = tmp.join("ext");
    train_ok(tmp, &cfg, &ext, &[&long[..1], &["6"], &long[2..]].concat());
    let original = ext.join("checkpoints/config.toml");
    let text = std::fs::read_to_string(&original).unwrap();
    assert!(text.contains("episodes = 6\n"), "{text}");
    std::fs::write(
        &original,
        text.replacen("episodes = 6\n", "episodes = 10\n", 1),
    )
    .unwrap();
    check_a_lowered_target_is_not_an_extension(&ext);
    // The extension wrote its marker first.
    std::fs::write(ext.join("checkpoints/extending"), "10\n").unwrap();
    let o = mixrl(&["train", "--resume", ext.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(!ext.join("checkpoints/extending").exists());
    for f in ["episodes.csv", "progress.csv", "config.toml"] {
        assert_eq!(
            std::fs::read(ext.join(f)).unwrap(),
            std::fs::read(whole.join(f)).unwrap(),
            "{f}"
        );
    }
    // The same difference the other way (config.toml raised by hand) is an edit: refused.
    let cur = ext.join("config.toml");
    let t = std::fs::read_to_string(&cur).unwrap();
    std::fs::write(&cur, t.replacen("episodes = 10\n", "episodes = 12\n", 1)).unwrap();
    let o = mixrl(&["train", "--resume", ext.to_str().unwrap()]);
    assert_error(
        &o,
        &[
            "config.toml",
            "run.episodes",
            "changed since the run was created",
        ],
    );
    std::fs::write(&cur, t).unwrap();
    // --extend-to never lowers the target: a run to 10 stopped at 4 stays resumable to 10.
    let low = tmp.join("low");
    train_ok(
        tmp,
        &cfg,
        &low,
        &[&long[..], &["--stop-after", "4"]].concat(),
    );
    let o = mixrl(&[
        "train",
        "--resume",
        low.to_str().unwrap(),
        "--extend-to",
        "6",
    ]);
    assert_error(&o, &["--extend-to: 6 is below the run's target of 10"]);
}

#[test]
fn damaged_checkpoints_are_rejected_and_nothing_is_overwritten() {
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(tmp, "small.toml", SMALL);
    let run = tmp.join("run");
    train_ok(
        tmp,
        &cfg,
        &run,
        &[
            "--episodes",
            "4",
            "--checkpoint-every",
            "2",
            "--stop-after",
            "3",
        ],
    );
    let ck = run.join("checkpoints/ep00000002");
    let before = files(&run);
    let r = run.to_str().unwrap();

    // One flipped byte in the weights.
    let model = ck.join("model.safetensors");
    let good = std::fs::read(&model).unwrap();
    let mut bad = good.clone();
    let k = bad.len() - 100;
    bad[k] ^= 0x40;
    std::fs::write(&model, &bad).unwrap();
    let o = mixrl(&["train", "--resume", r]);
    assert_error(&o, &["model.safetensors", "sha256", "corrupted"]);
    let o = mixrl(&["eval", "--run", r, "--episodes", "2"]);
    assert_error(&o, &["model.safetensors", "corrupted"]);
    std::fs::write(&model, &good).unwrap();

    // A truncated replay buffer.
    let replay = ck.join("replay.safetensors");
    let good_r = std::fs::read(&replay).unwrap();
    std::fs::write(&replay, &good_r[..good_r.len() / 2]).unwrap();
    let o = mixrl(&["train", "--resume", r]);
    assert_error(&o, &["replay.safetensors", "corrupted or truncated"]);
    std::fs::write(&replay, &good_r).unwrap();

    // A meta.toml that is not one.
    let meta = ck.join("meta.toml");
    let good_m = std::fs::read(&meta).unwrap();
    std::fs::write(&meta, "format = 1\nepisodes = \"two\"\n").unwrap();
    let o = mixrl(&["train", "--resume", r]);
    assert_error(&o, &["meta.toml", "changed after it was written"]);
    // A `latest` cut to its first line (no meta.toml hash) cannot vouch for it: refused.
    let latest = run.join("checkpoints/latest");
    let good_l = std::fs::read(&latest).unwrap();
    let name = String::from_utf8(good_l.clone()).unwrap();
    std::fs::write(&latest, format!("{}\n", name.lines().next().unwrap())).unwrap();
    let o = mixrl(&["train", "--resume", r]);
    assert_error(&o, &["checkpoints/latest", "without meta.toml's hash"]);
    std::fs::write(&latest, &good_l).unwrap();
    std::fs::write(&meta, &good_m).unwrap();

    // Every rejection left the run as it was (episode 3 still past the checkpoint).
    assert_eq!(files(&run), before);
    let o = mixrl(&["train", "--resume", r]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(run.join("episodes.csv"))
            .unwrap()
            .lines()
            .count(),
        5
    );
}

/// `train` on the tiny yard (data in `tmp`) refuses an unknown key, a NaN, a negative
/// radius and sizes that would abort on allocation (or never finish), naming file and key.
fn check_bad_configs_are_refused(tmp: &Path) {
    let unknown = write(
        tmp,
        "unknown.toml",
        "[maddpg]\nlr = 0.01\nlearning_rate = 0.1\n",
    );
    let o = train(tmp, &unknown, &tmp.join("a"), &["--episodes", "2"]);
    assert_error(&o, &["unknown.toml:3", "learning_rate"]);
    let nan = write(tmp, "nan.toml", "[maddpg]\nlr = nan\n");
    let o = train(tmp, &nan, &tmp.join("b"), &["--episodes", "2"]);
    assert_error(&o, &["nan.toml", "maddpg.lr"]);
    let radius = write(tmp, "radius.toml", "[sim]\ncapture_radius_m = -1.0\n");
    let o = train(tmp, &radius, &tmp.join("c"), &["--episodes", "2"]);
    assert_error(&o, &["radius.toml", "sim.capture_radius_m"]);
    // Sizes that would abort on allocation (or never finish) are refused up front.
    for (text, needle) in [
        (
            "[maddpg]\nhidden = 100000000\n",
            "maddpg.hidden: 100000000 is above the limit 4096",
        ),
        (
            "[maddpg]\nbuffer_size = 100000000000\n",
            "maddpg.buffer_size",
        ),
        (
            "[sim]\nn_rays = 4000000000\n",
            "sim.n_rays: 4000000000 is above the limit 360",
        ),
        ("[sim]\ndt_s = 1e-300\n", "sim.dt_s: 1e-300 is outside"),
        (
            "[sim]\nspawn_jitter_m = 1e308\n",
            "sim.spawn_jitter_m: 1e308 is above the limit 1e8",
        ),
        (
            "[sim]\nterminal_bonus = 1e7\n",
            "sim.terminal_bonus: 1e7 is above the limit 1e6",
        ),
    ] {
        let f = write(tmp, "huge.toml", text);
        let o = train(tmp, &f, &tmp.join("huge"), &["--episodes", "2"]);
        assert_error(&o, &["huge.toml", needle]);
        assert!(!tmp.join("huge").exists(), "{text}: wrote a run");
    }
}

#[test]
fn bad_training_requests_are_one_line_errors() {
    let data = tiny_data();
    let tmp = data.path();
    check_bad_configs_are_refused(tmp);
    let ok = write(tmp, "ok.toml", SMALL);
    train_ok(tmp, &ok, &tmp.join("d"), &["--episodes", "1"]);
    let o = train(tmp, &ok, &tmp.join("d"), &["--episodes", "1"]);
    assert_error(&o, &["already holds a run", "--resume"]);
    let o = train(tmp, &ok, &tmp.join("e"), &["--team", "p1,p9"]);
    assert_error(&o, &["p9"]);
    let o = train(
        tmp,
        &ok,
        &tmp.join("f"),
        &["--seed", "18446744073709551615"],
    );
    assert_error(&o, &["--seed", "9223372036854775807"]);
    assert!(
        !tmp.join("f").exists(),
        "nothing written for a refused request"
    );
    let d = tmp.join("d");
    let o = mixrl(&[
        "report",
        "--runs",
        d.to_str().unwrap(),
        d.to_str().unwrap(),
        "--out",
        tmp.join("rep").to_str().unwrap(),
    ]);
    assert_error(&o, &["--run", "listed twice"]);
    let o = mixrl(&["eval", "--run", tmp.join("nowhere").to_str().unwrap()]);
    assert_error(&o, &["config.toml", "cannot read"]);
    assert_eq!(
        stderr(&o).matches("os error 2").count(),
        1,
        "{}",
        stderr(&o)
    );
    let o = mixrl(&[
        "train",
        "--resume",
        tmp.join("d").to_str().unwrap(),
        "--seed",
        "3",
    ]);
    assert_eq!(o.status.code(), Some(2), "--resume takes no other option");
}

#[test]
fn compare_over_several_runs_gives_each_runs_share_and_their_summary() {
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(tmp, "small.toml", SMALL);
    let (r1, r2) = (tmp.join("r1"), tmp.join("r2"));
    train_ok(tmp, &cfg, &r1, &["--episodes", "2", "--seed", "1"]);
    train_ok(tmp, &cfg, &r2, &["--episodes", "2", "--seed", "2"]);
    // The scripted pursuit by the pair (the optimizer's team of the pair fleet): every
    // capture is engaged by exactly the optimum, so P(sum r*) is 1 in each run.
    let args = |format: &str| {
        mixrl(&[
            "compare",
            "--run",
            r1.to_str().unwrap(),
            r2.to_str().unwrap(),
            "--episodes",
            "12",
            "--scripted",
            "p1,p2",
            "--format",
            format,
        ])
    };
    let o = args("csv");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let csv = stdout(&o);
    let rows = csv_rows(&csv);
    assert_eq!(rows.len(), 1, "{csv}");
    assert_eq!(
        ["metric", "condition", "seeds", "per_seed"].map(|c| rows[0][c].as_str()),
        ["p_sum_r_star", "mixrl_vs_scripted", "2", "1:1;2:1"],
        "{csv}"
    );
    assert_eq!(rows[0]["iqm"], "1", "IQM: {csv}");
    let o = args("table");
    let text = stdout(&o);
    assert!(
        text.contains("of 2 runs") && text.contains("IQM [boot 95% CI]"),
        "{text}"
    );
    assert!(text.matches("100.0%").count() >= 2, "{text}");
}

#[test]
fn compare_finds_the_optimizers_team_when_it_alone_pursues_and_not_otherwise() {
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(tmp, "small.toml", SMALL);
    let run = tmp.join("run");
    let data_dir = tmp.join("data");
    let o = mixrl(&[
        "train",
        "--preset",
        "paper",
        "--data-dir",
        data_dir.to_str().unwrap(),
        "--map",
        "tiny",
        "--fleet",
        "trio",
        "--criminal",
        "scripted",
        "--config",
        cfg.to_str().unwrap(),
        "--episodes",
        "1",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let compare = |ids: &str| {
        let o = mixrl(&[
            "compare",
            "--run",
            run.to_str().unwrap(),
            "--episodes",
            "40",
            "--scripted",
            ids,
            "--format",
            "csv",
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let text = stdout(&o);
        let row = csv_rows(&text).remove(0);
        let get = |k: &str| row[k].clone();
        // The model that scored the optimum is named (issue 23: every output names it).
        assert_eq!(
            (get("model"), get("model_file")),
            ("v1".into(), String::new())
        );
        (get("optimum"), get("captures"), get("exact_share"))
    };
    // On open ground two Iris (7 m/s) beat an Iris and a Firefly (5 m/s) in model v1.
    let (optimum, caps, exact) = compare("p1,p2");
    assert_eq!(optimum, "p1+p2");
    assert!(caps.parse::<u32>().unwrap() >= 30, "captures {caps}");
    assert!(exact.parse::<f64>().unwrap() >= 0.9, "exact {exact}");
    let (_, caps, exact) = compare("p1,p3");
    assert!(caps.parse::<u32>().unwrap() >= 30, "captures {caps}");
    assert!(exact.parse::<f64>().unwrap() <= 0.1, "exact {exact}");
    let o = mixrl(&[
        "compare",
        "--run",
        run.to_str().unwrap(),
        "--scripted",
        "p7",
    ]);
    assert_error(&o, &["--scripted", "p7"]);
}

/// The quick reproduce's figures in `out`: each PNG at least 800 px wide, a dot per run
/// and metric in seeds.svg, the proficiency profile against the scripted criminal.
fn check_figures(out: &Path) {
    for png in [
        "learning_curves.png",
        "engagement.png",
        "trajectory.png",
        "seeds.png",
        "profile.png",
    ] {
        let b = std::fs::read(out.join(png)).unwrap();
        let img = image::load_from_memory(&b).unwrap_or_else(|e| panic!("{png}: {e}"));
        assert!(img.width() >= 800, "{png}");
    }
    // The per-seed figure shows every seed: a dot per run and metric (3 metrics × 3
    // conditions × 2 seeds).
    let seeds = std::fs::read_to_string(out.join("seeds.svg")).unwrap();
    let doc = roxmltree::Document::parse(&seeds).unwrap();
    let dots = doc
        .descendants()
        .filter(|n| n.has_tag_name("circle"))
        .count();
    assert_eq!(dots, 18, "dots in seeds.svg");
    let profile = std::fs::read_to_string(out.join("profile.svg")).unwrap();
    roxmltree::Document::parse(&profile).unwrap();
    assert!(
        profile.contains("evaluation captures vs the scripted criminal")
            && profile.contains("mixrl_prior")
    );
}

/// The quick reproduce's summary.csv in `out`: a row per condition over 2 seeds, each
/// rate a share inside its interval.
fn check_summary(out: &Path) {
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let rows = csv_rows(&summary);
    assert_eq!(
        rows.iter()
            .map(|r| r["condition"].as_str())
            .collect::<Vec<_>>(),
        ["mixrl", "maddpg", "mixrl_prior"]
    );
    for r in &rows {
        assert_eq!(r["seeds"], "2");
        let (m, lo, hi): (f64, f64, f64) = (
            r["success_mean"].parse().unwrap(),
            r["success_t95_low"].parse().unwrap(),
            r["success_t95_high"].parse().unwrap(),
        );
        assert!((0.0..=1.0).contains(&m) && lo <= m && m <= hi, "{r:?}");
        // Training capture rate over seeds (train_success_*), a share as well; success
        // against the scripted criminal (success_vs_scripted_*).
        assert_eq!(r.len(), 16, "{r:?}");
        for k in ["train_success_mean", "success_vs_scripted_mean"] {
            let x: f64 = r[k].parse().unwrap();
            assert!((0.0..=1.0).contains(&x), "{r:?}");
        }
    }
}

/// The robust tables in `out` against `results` (its results.csv): per metric and
/// condition the per-seed values (as in results.csv), IQM and bootstrap intervals inside
/// [0, 1] for rates.
fn check_robust_tables(out: &Path, results: &str) {
    let robust = std::fs::read_to_string(out.join("robust.csv")).unwrap();
    let res = csv_rows(results);
    let rrows = csv_rows(&robust);
    assert_eq!(rrows.len(), 3 * 3, "{robust}");
    for r in &rrows {
        assert_eq!(r.len(), 12, "{r:?}");
        let col = match r["metric"].as_str() {
            "eval_success" => "eval_success_rate",
            "eval_success_vs_scripted" => "eval_success_rate_vs_scripted",
            "mean_train_reward" => "mean_train_episode_reward",
            m => panic!("metric {m}"),
        };
        let want: Vec<String> = res
            .iter()
            .filter(|x| x["condition"] == r["condition"])
            .map(|x| format!("{}:{}", x["seed"], x[col]))
            .collect();
        assert_eq!(r["per_seed"], want.join(";"), "{r:?}");
        // Every statistic is a number.
        let v: BTreeMap<&str, f64> = [
            "mean",
            "mean_t95_low",
            "mean_t95_high",
            "mean_boot95_low",
            "mean_boot95_high",
            "iqm",
            "iqm_boot95_low",
            "iqm_boot95_high",
        ]
        .into_iter()
        .map(|c| (c, r[c].parse().unwrap()))
        .collect();
        if r["metric"] != "mean_train_reward" {
            for c in [
                "mean_boot95_low",
                "mean_boot95_high",
                "iqm",
                "iqm_boot95_low",
                "iqm_boot95_high",
            ] {
                assert!((0.0..=1.0).contains(&v[c]), "{r:?}");
            }
            assert!(
                v["iqm_boot95_low"] <= v["iqm"] && v["iqm"] <= v["iqm_boot95_high"],
                "IQM inside its interval: {r:?}"
            );
        }
    }
}

/// improvement.csv in `out`: every pair of conditions both ways per metric, the two
/// probabilities of one beating the other summing to 1.
fn check_improvement(out: &Path) {
    let imp = std::fs::read_to_string(out.join("improvement.csv")).unwrap();
    let pairs = csv_rows(&imp);
    assert_eq!(pairs.len(), 3 * 6, "{imp}");
    for p in &pairs {
        let back = pairs
            .iter()
            .find(|q| {
                q["metric"] == p["metric"]
                    && q["condition_a"] == p["condition_b"]
                    && q["condition_b"] == p["condition_a"]
            })
            .unwrap();
        let (a, b): (f64, f64) = (
            p["p_a_beats_b"].parse().unwrap(),
            back["p_a_beats_b"].parse().unwrap(),
        );
        assert!((a + b - 1.0).abs() < 1e-12, "{p:?} {back:?}");
    }
}

/// `report --results` remakes the robust tables of `out` from its results.csv alone, and
/// refuses a bad results file with one line, writing nothing (to `tmp/nothing`).
fn check_report_remakes_the_tables(tmp: &Path, out: &Path) {
    let again = out.join("again");
    let o = mixrl(&[
        "report",
        "--results",
        out.join("results.csv").to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    for f in ["robust.csv", "improvement.csv"] {
        assert_eq!(
            std::fs::read_to_string(again.join(f)).unwrap(),
            std::fs::read_to_string(out.join(f)).unwrap(),
            "{f}"
        );
    }
    let bad = out.join("bad.csv");
    for (text, needles) in [
        (
            "condition,seed,eval_success_rate,mean_train_episode_reward\nmixrl,1,0.5,-3\nmixrl,2,1.5,-3\n",
            ["bad.csv:3", "eval_success_rate", "1.5 is out of range"],
        ),
        (
            "condition,seed,mean_train_episode_reward\nmixrl,1,-3\n",
            ["bad.csv:1", "eval_success_rate", "missing column"],
        ),
    ] {
        std::fs::write(&bad, text).unwrap();
        let o = mixrl(&[
            "report",
            "--results",
            bad.to_str().unwrap(),
            "--out",
            tmp.join("nothing").to_str().unwrap(),
        ]);
        assert_error(&o, &needles);
        assert!(!tmp.join("nothing").exists(), "an error wrote output");
    }
}

/// The learning curves (20 bins per condition), the SVG figures and every episode's row
/// of the quick reproduce in `out`.
fn check_curves_and_svgs(out: &Path) {
    let curves = std::fs::read_to_string(out.join("curves.csv")).unwrap();
    // 300 episodes in bins of 300 / 20 = 15: 20 points per condition.
    assert_eq!(curves.lines().count(), 1 + 3 * 20);
    for svg in ["learning_curves.svg", "engagement.svg", "trajectory.svg"] {
        let text = std::fs::read_to_string(out.join(svg)).unwrap();
        let doc = roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{svg}: {e}"));
        assert_eq!(doc.root_element().tag_name().name(), "svg");
    }
    let episodes_all = std::fs::read_to_string(out.join("episodes_all.csv")).unwrap();
    assert_eq!(episodes_all.lines().count(), 1 + 6 * 300);
}

/// Rerunning the quick reproduce into `out` skips the finished runs, keeps their timing
/// rows and gives the same `results` (results.csv).
fn check_a_rerun_skips_the_finished_runs(out: &Path, results: &str) {
    let again = mixrl(&[
        "reproduce",
        "--quick",
        "--preset",
        "paper",
        "--maps",
        "risman_plaza",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(again.status.code(), Some(0), "{}", stderr(&again));
    assert!(
        stderr(&again).contains("0 episodes this session"),
        "{}",
        stderr(&again)
    );
    // timing.csv keeps the training invocation's rows for runs the rerun found finished.
    let timing = std::fs::read_to_string(out.join("timing.csv")).unwrap();
    assert_eq!(timing.lines().count(), 7, "{timing}");
    assert!(
        csv_rows(&timing)
            .iter()
            .all(|r| r["episodes_this_session"] == "300"),
        "{timing}"
    );
    assert!(
        stdout(&again).contains(" s for the 0 of 1800 episodes trained by this invocation"),
        "{}",
        stdout(&again)
    );
    assert_eq!(
        std::fs::read_to_string(out.join("results.csv")).unwrap(),
        results
    );
}

/// `report --runs` on two of the quick reproduce's runs in `out` (into `tmp`): its
/// table, curves and training metrics, one seed per condition.
fn check_report_on_two_runs(tmp: &Path, out: &Path) {
    let rep = tmp.join("rep");
    let o = mixrl(&[
        "report",
        "--runs",
        out.join("runs/mixrl-s1").to_str().unwrap(),
        out.join("runs/maddpg-s1").to_str().unwrap(),
        "--out",
        rep.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(stdout(&o).lines().count(), 10);
    let curves = std::fs::read_to_string(rep.join("curves.csv")).unwrap();
    assert!(curves.contains("\nmixrl,") && curves.contains("\nmaddpg,"));
    // Training metrics over the given runs: one seed per condition here.
    let robust = std::fs::read_to_string(rep.join("training_robust.csv")).unwrap();
    let rows = csv_rows(&robust);
    let conds: Vec<(&str, &str, &str)> = rows
        .iter()
        .map(|r| {
            (
                r["metric"].as_str(),
                r["condition"].as_str(),
                r["seeds"].as_str(),
            )
        })
        .collect();
    assert_eq!(
        conds,
        [
            ("train_success", "mixrl", "1"),
            ("train_success", "maddpg", "1"),
            ("mean_train_reward", "mixrl", "1"),
            ("mean_train_reward", "maddpg", "1")
        ]
    );
}

#[test]
fn reproduce_quick_writes_the_table_csvs_and_figures_and_report_remakes_them() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("rq");
    // The real --quick: 3 conditions × 2 seeds × 300 episodes, 100 evaluation episodes
    // (about 40 s in the test profile on 2 cores).
    let o = mixrl(&[
        "reproduce",
        "--quick",
        "--preset",
        "paper",
        "--map",
        "risman_plaza",
        "--png",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    check_figures(&out);
    let table = stdout(&o);
    for needle in [
        "mixrl ",
        "maddpg ",
        "mixrl_prior ",
        "89.60%",
        "55.20%",
        "71.29",
        "-16.33",
        "wall time",
    ] {
        assert!(table.contains(needle), "{needle:?} not in\n{table}");
    }
    let results = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert_eq!(results.lines().count(), 1 + 3 * 2, "{results}");
    check_summary(&out);
    check_robust_tables(&out, &results);
    check_improvement(&out);
    assert!(
        table.contains("IQM [boot 95% CI]") && table.contains("P(row > column) eval_success"),
        "{table}"
    );
    check_report_remakes_the_tables(tmp.path(), &out);
    check_curves_and_svgs(&out);
    check_a_rerun_skips_the_finished_runs(&out, &results);
    assert!(table.contains("training wall time ") && table.contains(" s for 6 runs;"));
    check_report_on_two_runs(tmp.path(), &out);
}

/// Twelve episodes, all scripted demonstrations (the quick matd3 config has 100): the
/// training column says the learners have not acted instead of showing the
/// demonstrators' captures, and every rate's interval stays inside [0, 1].
fn check_demonstrations_are_not_the_learners(o: &std::process::Output, summary: &str) {
    let table = stdout(o);
    // The summary table's rows: the four lines after its title and header.
    let lines: Vec<&str> = table.lines().skip(2).take(4).collect();
    assert_eq!(lines.len(), 4, "{table}");
    assert!(
        lines.iter().all(|l| l.contains("— (no learner episodes)")),
        "{table}"
    );
    for r in csv_rows(summary) {
        // Undefined (no learner episodes; one seed's interval): an empty field.
        assert_eq!(r["train_success_mean"], "", "{r:?}");
        for k in [
            "success_t95_low",
            "success_t95_high",
            "train_success_t95_low",
            "train_success_t95_high",
            "success_vs_scripted_t95_low",
            "success_vs_scripted_t95_high",
        ] {
            let ok = r[k].is_empty() || r[k].parse::<f64>().is_ok_and(|x| (0.0..=1.0).contains(&x));
            assert!(ok, "{k} = {}", r[k]);
        }
    }
}

#[test]
fn reproduce_with_the_matd3_preset_runs_its_four_conditions() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("rt");
    // The quick config over the matd3 preset, one seed, a dozen episodes.
    let tiny = |extra: &[&str]| {
        let mut args = vec![
            "reproduce",
            "--quick",
            "--preset",
            "matd3",
            "--seeds",
            "1",
            "--episodes",
            "12",
            "--eval-episodes",
            "4",
            "--map",
            "risman_plaza",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        mixrl(&args)
    };
    let o = tiny(&[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let names: Vec<String> = csv_rows(&summary)
        .iter()
        .map(|r| r["condition"].clone())
        .collect();
    assert_eq!(names, ["maddpg", "mixrl_paper", "mixrl", "mixrl_prior"]);
    // Each condition's R_position form and switch as stated.
    for (run, prof, form) in [
        ("maddpg-s1", false, "potential"),
        ("mixrl_paper-s1", true, "paper"),
        ("mixrl-s1", true, "potential"),
        ("mixrl_prior-s1", true, "potential"),
    ] {
        let cfg: toml::Table =
            std::fs::read_to_string(out.join("runs").join(run).join("config.toml"))
                .unwrap()
                .parse()
                .unwrap();
        assert_eq!(cfg["run"]["proficiency"].as_bool(), Some(prof), "{run}");
        assert_eq!(cfg["learn"]["position"].as_str(), Some(form), "{run}");
        assert_eq!(cfg["run"]["preset"].as_str(), Some("matd3"), "{run}");
    }
    assert!(stdout(&o).contains("(matd3 preset)"), "{}", stdout(&o));
    check_demonstrations_are_not_the_learners(&o, &summary);
    // In parts: one condition alone reuses the finished run; an unknown one is refused.
    let o = tiny(&["--conditions", "mixrl"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("0 episodes this session"),
        "{}",
        stderr(&o)
    );
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(summary.lines().count(), 2, "{summary}");
    // timing.csv keeps every run's row from the invocation that trained it, those of
    // the conditions this invocation did not run included.
    let timing = std::fs::read_to_string(out.join("timing.csv")).unwrap();
    let rows = csv_rows(&timing);
    assert_eq!(rows.len(), 4, "{timing}");
    assert!(
        rows.iter().all(|r| r["episodes_this_session"] == "12"),
        "{timing}"
    );
    let o = mixrl(&[
        "reproduce",
        "--preset",
        "matd3",
        "--conditions",
        "mixrl,nope",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_error(&o, &["--conditions", "'nope'", "mixrl_paper"]);
}

/// Per-map means in pooled.csv of `out` are those of the map's seeds in `per_map` (each
/// map's results.csv rows, risman_plaza then library), over the 4 runs of both maps.
fn check_pooled_means(out: &Path, per_map: &[Vec<Row>]) {
    let pooled = csv_rows(&std::fs::read_to_string(out.join("pooled.csv")).unwrap());
    let mixrl_row = pooled
        .iter()
        .find(|r| r["metric"] == "eval_success" && r["condition"] == "mixrl")
        .unwrap();
    for (k, map) in ["risman_plaza", "library"].iter().enumerate() {
        let seeds: Vec<f64> = per_map[k]
            .iter()
            .filter(|r| r["condition"] == "mixrl")
            .map(|r| r["eval_success_rate"].parse().unwrap())
            .collect();
        let want = (seeds[0] + seeds[1]) / 2.0;
        let got: f64 = mixrl_row[format!("mean_{map}").as_str()].parse().unwrap();
        assert!((got - want).abs() < 1e-12, "{map}: {got} vs {want}");
    }
    assert_eq!(mixrl_row["runs"], "4");
}

/// `reproduce --maps`: each map's runs and tables in its own directory, the pooled
/// tables over the maps at the top with one P(mixrl > maddpg) per map and one pooled;
/// a repeated map, or a path among several maps, refused before anything is written.
#[test]
fn reproduce_over_two_maps_pools_them_as_strata() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("rm");
    let run = |maps: &str, out: &Path| {
        mixrl(&[
            "reproduce",
            "--quick",
            "--preset",
            "mappo",
            "--maps",
            maps,
            "--seeds",
            "2",
            "--episodes",
            "16",
            "--eval-episodes",
            "4",
            "--conditions",
            "maddpg,mixrl",
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let o = run("risman_plaza,library", &out);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let mut per_map = Vec::new();
    for map in ["risman_plaza", "library"] {
        let cfg: toml::Table =
            std::fs::read_to_string(out.join(map).join("runs/mixrl-s2/config.toml"))
                .unwrap()
                .parse()
                .unwrap();
        assert_eq!(cfg["run"]["map"].as_str(), Some(map));
        let rows = csv_rows(&std::fs::read_to_string(out.join(map).join("results.csv")).unwrap());
        assert_eq!(rows.len(), 4);
        per_map.push(rows);
    }
    // The top results.csv is every map's rows, map first, in map order.
    let all = csv_rows(&std::fs::read_to_string(out.join("results.csv")).unwrap());
    assert_eq!(all.len(), 8);
    for (k, map) in ["risman_plaza", "library"].iter().enumerate() {
        for (a, b) in all[4 * k..4 * k + 4].iter().zip(&per_map[k]) {
            assert_eq!(a["map"], *map);
            assert_eq!(a["eval_success_rate"], b["eval_success_rate"]);
            assert_eq!(a["seed"], b["seed"]);
        }
    }
    check_pooled_means(&out, &per_map);
    let imp = csv_rows(&std::fs::read_to_string(out.join("pooled_improvement.csv")).unwrap());
    let scopes: Vec<&str> = imp
        .iter()
        .filter(|r| r["metric"] == "eval_success")
        .map(|r| r["scope"].as_str())
        .collect();
    assert_eq!(scopes, ["risman_plaza", "library", "pooled"]);
    assert!(stdout(&o).contains("P(mixrl > maddpg) on eval_success, pooled: "));
    // Bad lists: refused, nothing written.
    let bad = tmp.path().join("bad");
    assert_error(
        &run("library,library", &bad),
        &["--maps", "'library' is listed twice"],
    );
    assert_error(&run("library,./x.toml", &bad), &["--maps", "'./x.toml'"]);
    assert!(!bad.exists());
}

/// Plans a 4-entry sweep (2 conditions × 2 seeds, 3 episodes each) on the tiny yard and
/// writes its Slurm script; returns (manifest, script).
fn plan_tiny_sweep(tmp: &Path) -> (PathBuf, PathBuf) {
    let cfg = write(tmp, "small.toml", SMALL);
    let sweep = tmp.join("sweep");
    let data_dir = tmp.join("data");
    let o = mixrl(&[
        "sweep",
        "plan",
        "--preset",
        "paper",
        "--out",
        sweep.to_str().unwrap(),
        "--seeds",
        "2",
        "--conditions",
        "mixrl,maddpg",
        "--episodes",
        "3",
        "--eval-episodes",
        "3",
        "--map",
        "tiny",
        "--fleet",
        "pair",
        "--criminal",
        "scripted",
        "--config",
        cfg.to_str().unwrap(),
        "--data-dir",
        data_dir.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let manifest = sweep.join("manifest.csv");
    assert_eq!(
        std::fs::read_to_string(&manifest).unwrap().lines().count(),
        5
    );
    let script = sweep.join("job.sh");
    let o = mixrl(&[
        "sweep",
        "emit",
        "slurm",
        "--manifest",
        manifest.to_str().unwrap(),
        "--out",
        script.to_str().unwrap(),
        "--cpus",
        "1",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    (manifest, script)
}

/// `sweep collect` into DIR/results.csv: every one of the 4 entries, in manifest order.
fn assert_tiny_sweep_collected(manifest: &Path) {
    let merged = manifest.with_file_name("results.csv");
    let o = mixrl(&[
        "sweep",
        "collect",
        "--manifest",
        manifest.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let rows = std::fs::read_to_string(&merged).unwrap();
    let lines: Vec<&str> = rows.lines().collect();
    assert_eq!(lines.len(), 5, "{rows}");
    assert!(
        lines[1].starts_with("0,mixrl,1,3,3,") && lines[4].starts_with("3,maddpg,2,3,3,"),
        "{rows}"
    );
}

#[test]
fn a_sweep_runs_through_a_slurm_job_array_and_collects_every_entry() {
    let data = tiny_data();
    let (manifest, script) = plan_tiny_sweep(data.path());
    let tmp = data.path();
    let m = manifest.to_str().unwrap();
    let o = mixrl(&["sweep", "collect", "--manifest", m]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("4 of 4 entries missing: 0,1,2,3"),
        "{}",
        stderr(&o)
    );
    let text = std::fs::read_to_string(&script).unwrap();
    assert!(
        text.starts_with("#!/bin/bash\n")
            && text.contains("#SBATCH --array=0-3\n")
            && text.contains("#SBATCH --requeue\n")
            && text.contains("#SBATCH --open-mode=append\n")
    );
    assert!(text.contains("--index \"$SLURM_ARRAY_TASK_ID\""));
    let o = mixrl(&["sweep", "emit", "shell", "--manifest", m]);
    assert!(
        stdout(&o).starts_with("seq 0 3 | xargs -P 2 -n 1 ")
            && stdout(&o).trim_end().ends_with("--index"),
        "{}",
        stdout(&o)
    );

    // Stub sbatch: run every array task of the script as Slurm would (task 1 twice, as
    // after a requeue); stub srun: run the command.
    let bin = tmp.join("stubs");
    std::fs::create_dir_all(&bin).unwrap();
    let sbatch = write(
        &bin,
        "sbatch",
        "#!/bin/bash\nset -e\nrange=$(sed -n 's/^#SBATCH --array=\\(.*\\)$/\\1/p' \"$1\")\nfor i in $(seq ${range%-*} ${range#*-}) 1; do\n  SLURM_ARRAY_TASK_ID=$i SLURM_CPUS_PER_TASK=1 bash \"$1\"\ndone\necho \"Submitted batch job 1\"\n",
    );
    let srun = write(&bin, "srun", "#!/bin/bash\nexec \"$@\"\n");
    for f in [&sbatch, &srun] {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(f, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap());
    let o = Command::new("sbatch")
        .arg(&script)
        .env("PATH", &path)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("[1] mixrl-s2: finished, skipped"), "{err}");
    assert_tiny_sweep_collected(&manifest);
    let o = mixrl(&["sweep", "run", "--manifest", m, "--index", "4"]);
    assert_error(&o, &["--index", "outside 0..4"]);
}

/// The same job array through a real Slurm (Debian's `slurmctld` + `slurmd` on this one
/// node) when a controller answers `sinfo`; skipped with a message otherwise. Submitted
/// twice: the second array finds every entry finished and appends "skipped" to each log,
/// which is what a requeued task does.
#[test]
fn a_sweep_runs_as_a_job_array_on_a_real_slurm_when_one_answers() {
    let up = Command::new("sinfo")
        .args(["-h", "-o", "%a %T"])
        .output()
        .is_ok_and(|o| {
            o.status.success()
                && String::from_utf8_lossy(&o.stdout)
                    .lines()
                    .any(|l| l.starts_with("up ") && !l.contains("down") && !l.contains("drain"))
        });
    if !up {
        // In CI (.ci/run starts tools/slurm-single-node.sh) a missing cluster is a
        // failure, not a skip.
        assert!(
            std::env::var_os("CI").is_none(),
            "CI is set but no Slurm controller answers sinfo with a node up"
        );
        eprintln!("skipped: no Slurm controller answers sinfo with a node up");
        return;
    }
    let data = tiny_data();
    let (manifest, script) = plan_tiny_sweep(data.path());
    for _ in 0..2 {
        let o = Command::new("sbatch")
            .args(["--wait", "--parsable"])
            .arg(&script)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
    }
    assert_tiny_sweep_collected(&manifest);
    let logs = manifest.with_file_name("logs");
    let mut texts: Vec<String> = std::fs::read_dir(&logs)
        .unwrap()
        .map(|e| std::fs::read_to_string(e.unwrap().path()).unwrap())
        .collect();
    texts.sort();
    assert_eq!(texts.len(), 8, "one log per task and submission: {texts:?}");
    let evaluated = texts
        .iter()
        .filter(|t| t.contains(": evaluated, success "))
        .count();
    let skipped = texts
        .iter()
        .filter(|t| t.contains(": finished, skipped"))
        .count();
    assert_eq!((evaluated, skipped), (4, 4), "{texts:?}");
}

#[test]
fn a_manifest_is_real_csv_a_comma_in_a_field_round_trips_and_bad_fields_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    let sweep = tmp.path().join("s");
    // A real map (a sweep plan configures its runs) at a path with a comma.
    let map = tmp.path().join("a,b.toml");
    std::fs::copy(crate::util::data_dir().join("maps/risman_plaza.toml"), &map).unwrap();
    let map = map.to_str().unwrap();
    let o = mixrl(&[
        "sweep",
        "plan",
        "--out",
        sweep.to_str().unwrap(),
        "--seeds",
        "1",
        "--conditions",
        "maddpg",
        "--map",
        map,
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let m = sweep.join("manifest.csv");
    let text = std::fs::read_to_string(&m).unwrap();
    assert!(text.contains(&format!("\"{map}\"")), "{text}");
    let o = mixrl(&["sweep", "emit", "shell", "--manifest", m.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // A field out of range names its line and column.
    std::fs::write(&m, text.replacen(",learned,", ",robot,", 1)).unwrap();
    let o = mixrl(&["sweep", "emit", "shell", "--manifest", m.to_str().unwrap()]);
    assert_error(&o, &["manifest.csv:2", "criminal", "learned or scripted"]);
}

#[test]
fn a_sweep_plans_tuning_seeds_under_a_preset_and_reads_old_manifests() {
    let tmp = tempfile::tempdir().unwrap();
    let sweep = tmp.path().join("tune");
    let plan = |extra: &[&str]| {
        let mut args = vec!["sweep", "plan", "--out", sweep.to_str().unwrap()];
        args.extend_from_slice(extra);
        mixrl(&args)
    };
    let o = plan(&[
        "--preset",
        "tuned",
        "--first-seed",
        "101",
        "--seeds",
        "2",
        "--conditions",
        "mixrl_paper,maddpg_prior",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let manifest = std::fs::read_to_string(sweep.join("manifest.csv")).unwrap();
    let rows = csv_rows(&manifest);
    assert!(manifest.lines().next().unwrap().ends_with(",preset"));
    let seeds: Vec<(&str, &str, &str)> = rows
        .iter()
        .map(|r| {
            (
                r["condition"].as_str(),
                r["seed"].as_str(),
                r["preset"].as_str(),
            )
        })
        .collect();
    assert_eq!(
        seeds,
        [
            ("mixrl_paper", "101", "tuned"),
            ("mixrl_paper", "102", "tuned"),
            ("maddpg_prior", "101", "tuned"),
            ("maddpg_prior", "102", "tuned")
        ]
    );
    // mixrl_paper is a condition of the tuned preset only.
    let o = plan(&["--preset", "paper", "--conditions", "mixrl_paper"]);
    assert_error(&o, &["--conditions", "'mixrl_paper'"]);
}

/// A manifest written before presets (11 fields) is read as the paper preset.
#[test]
fn an_old_manifest_is_read_as_the_paper_preset() {
    let tmp = tempfile::tempdir().unwrap();
    let old = tmp.path().join("old.csv");
    // Its run directory is under the manifest's, as `sweep plan` wrote it.
    let runs = format!("{}/runs/", tmp.path().display());
    let emit_old = |row: &str| {
        let row = row.replace("/nowhere/runs/", &runs);
        std::fs::write(
            &old,
            format!("index,condition,seed,episodes,eval_episodes,map,fleet,criminal,config,data_dir,run_dir\n{row}\n"),
        )
        .unwrap();
        mixrl(&[
            "sweep",
            "emit",
            "shell",
            "--manifest",
            old.to_str().unwrap(),
        ])
    };
    let o = emit_old("0,mixrl,1,3,3,risman_plaza,paper,learned,,,/nowhere/runs/mixrl-s1");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    for (row, field) in [
        (
            "0,mixrl_paper,1,3,3,risman_plaza,paper,learned,,,/nowhere/runs/mixrl-s1",
            "condition",
        ),
        (
            "0,mixrl,1,3,0,risman_plaza,paper,learned,,,/nowhere/runs/mixrl-s1",
            "eval_episodes",
        ),
        (
            "0,mixrl,1,3,3,risman_plaza,paper,nobody,,,/nowhere/runs/mixrl-s1",
            "criminal",
        ),
    ] {
        assert_error(&emit_old(row), &["old.csv:2", field]);
    }
}

#[test]
fn the_progress_line_counts_the_learners_captures_not_the_demonstrations() {
    // Under the matd3 preset the first 1,000 episodes are scripted demonstrations, whose
    // captures the progress line used to report as the run's success.
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(tmp, "none.toml", "");
    let run = tmp.join("demo");
    let o = train_ok(tmp, &cfg, &run, &["--preset", "matd3", "--episodes", "20"]);
    let err = stderr(&o);
    assert!(
        err.contains("demonstrations (scripted police act); the learners have not acted yet"),
        "{err}"
    );
    assert!(
        err.contains("every episode of this session was a scripted demonstration"),
        "{err}"
    );
    assert!(!err.contains("success (last"), "{err}");
    // The learners' own episodes: a rate with a Wilson interval inside [0, 100] %.
    let run = tmp.join("own");
    let o = train_ok(tmp, &cfg, &run, &["--episodes", "20"]);
    let err = stderr(&o);
    let line = err.lines().find(|l| l.starts_with("train: 20/20")).unwrap();
    assert!(line.contains("learners' captures (last 20) "), "{line}");
    let interval = line.rsplit('[').next().unwrap().trim_end_matches("%]");
    let (lo, hi) = interval.split_once('-').unwrap();
    let (lo, hi): (f64, f64) = (lo.parse().unwrap(), hi.parse().unwrap());
    assert!((0.0..=hi).contains(&lo) && hi <= 100.0, "{line}");
    assert!(!err.contains("scripted demonstration"), "{err}");
}

#[test]
fn a_resume_writes_through_no_symbolic_link_planted_in_the_run() {
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(tmp, "small.toml", SMALL);
    let run = tmp.join("r");
    let common = ["--episodes", "6", "--checkpoint-every", "2", "--seed", "4"];
    train_ok(
        tmp,
        &cfg,
        &run,
        &[&common[..], &["--stop-after", "3"]].concat(),
    );
    let victim = write(tmp, "victim.txt", "precious\n");
    let resume = || mixrl(&["train", "--resume", run.to_str().unwrap()]);
    for name in ["lock", "episodes.csv", "progress.csv"] {
        let path = run.join(name);
        let saved = tmp.join(format!("{name}.saved"));
        std::fs::rename(&path, &saved).unwrap();
        std::os::unix::fs::symlink(&victim, &path).unwrap();
        let o = resume();
        assert_error(&o, &[name, "is a symbolic link"]);
        assert_eq!(
            std::fs::read_to_string(&victim).unwrap(),
            "precious\n",
            "{name}"
        );
        std::fs::remove_file(&path).unwrap();
        std::fs::rename(&saved, &path).unwrap();
    }
    // checkpoints/ moved elsewhere and linked back: refused, and nothing there changes.
    let elsewhere = tmp.join("elsewhere");
    std::fs::rename(run.join("checkpoints"), &elsewhere).unwrap();
    std::os::unix::fs::symlink(&elsewhere, run.join("checkpoints")).unwrap();
    let before = files(&elsewhere);
    assert_error(&resume(), &["checkpoints", "is a symbolic link"]);
    assert_eq!(files(&elsewhere), before);
    std::fs::remove_file(run.join("checkpoints")).unwrap();
    std::fs::rename(&elsewhere, run.join("checkpoints")).unwrap();
    // A dangling link creates nothing.
    let missing = tmp.join("nowhere.txt");
    std::fs::remove_file(run.join("lock")).unwrap();
    std::os::unix::fs::symlink(&missing, run.join("lock")).unwrap();
    assert_error(&resume(), &["lock", "is a symbolic link"]);
    assert!(!missing.exists());
    // Without links the run resumes and finishes.
    std::fs::remove_file(run.join("lock")).unwrap();
    let o = resume();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(
        csv_rows(&std::fs::read_to_string(run.join("episodes.csv")).unwrap()).len(),
        6
    );
}

/// Plans a one-entry sweep into `out` (any bytes in its name); its manifest.
fn plan_sweep_into(tmp: &Path, out: &Path) -> PathBuf {
    let cfg = write(tmp, "small.toml", SMALL);
    let data_dir = tmp.join("data");
    let o = mixrl(&[
        "sweep",
        "plan",
        "--preset",
        "paper",
        "--out",
        out.to_str().unwrap(),
        "--seeds",
        "1",
        "--conditions",
        "maddpg",
        "--episodes",
        "2",
        "--eval-episodes",
        "2",
        "--map",
        "tiny",
        "--fleet",
        "pair",
        "--criminal",
        "scripted",
        "--config",
        cfg.to_str().unwrap(),
        "--data-dir",
        data_dir.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    out.join("manifest.csv")
}

#[test]
fn no_value_of_a_sweep_becomes_a_command_in_its_slurm_script() {
    let data = tiny_data();
    let tmp = data.path();
    let marker = tmp.join("X");
    let emit = |manifest: &Path, extra: &[&str]| {
        let script = tmp.join("job.sh");
        let _ = std::fs::remove_file(&script);
        let mut args = vec![
            "sweep",
            "emit",
            "slurm",
            "--manifest",
            manifest.to_str().unwrap(),
        ];
        args.extend(["--out", script.to_str().unwrap()]);
        args.extend(extra);
        (mixrl(&args), script)
    };
    // A newline in the sweep's directory, --time or --partition once ran `touch X`.
    let hostile = tmp.join(format!("sw\ntouch {}\n#", marker.display()));
    let m = plan_sweep_into(tmp, &hostile);
    let (o, script) = emit(&m, &[]);
    assert_error(&o, &["#SBATCH line", "control characters"]);
    assert!(!script.exists());
    let m = plan_sweep_into(tmp, &tmp.join("plain"));
    let touch = format!("1:00:00\ntouch {}", marker.display());
    for extra in [["--time", touch.as_str()], ["--partition", "p\ntouch X"]] {
        let (o, script) = emit(&m, &extra);
        assert_error(&o, &[extra[0]]);
        assert!(!script.exists(), "{extra:?}");
    }
    // Quotes and `$(...)` in a path stay data: the script runs (with a stand-in srun
    // that records its arguments) and nothing else happens.
    let odd = tmp.join(format!("it's $(touch {})", marker.display()).replace(' ', "_"));
    let m = plan_sweep_into(tmp, &odd);
    let (o, script) = emit(&m, &["--time", "0-01:00:00", "--partition", "gpu.a-1"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let bin = tmp.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let args_file = tmp.join("srun.args");
    write(
        &bin,
        "srun",
        &format!(
            "#!/bin/sh\nprintf '%s\\n' \"$@\" > '{}'\n",
            args_file.display()
        ),
    );
    Command::new("chmod")
        .arg("+x")
        .arg(bin.join("srun"))
        .status()
        .unwrap();
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap());
    let st = Command::new("bash")
        .arg(&script)
        .env("PATH", path)
        .env("SLURM_ARRAY_TASK_ID", "0")
        .status()
        .unwrap();
    assert!(st.success());
    let args = std::fs::read_to_string(&args_file).unwrap();
    assert!(args.lines().any(|l| l == m.to_str().unwrap()), "{args}");
    assert!(!marker.exists(), "a value of the sweep ran as a command");
}

/// `sweep plan` without `--conditions` plans the preset's conditions, as `reproduce`
/// runs them (four under tuned, three under paper), in the same order.
#[test]
fn sweep_plan_and_reproduce_run_the_same_conditions_by_default() {
    let tmp = tempfile::tempdir().unwrap();
    for (preset, want) in [
        (
            "tuned",
            vec!["maddpg", "mixrl_paper", "mixrl", "mixrl_prior"],
        ),
        ("paper", vec!["mixrl", "maddpg", "mixrl_prior"]),
    ] {
        let out = tmp.path().join(preset);
        let o = mixrl(&[
            "sweep",
            "plan",
            "--preset",
            preset,
            "--seeds",
            "1",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let m = std::fs::read_to_string(out.join("manifest.csv")).unwrap();
        let got: Vec<String> = csv_rows(&m)
            .iter()
            .map(|r| r["condition"].clone())
            .collect();
        assert_eq!(got, want, "{preset}: {m}");
    }
}
