//! MAPPO runs (`maddpg.algorithm = "mappo"`) on the built binary: the same guarantees as
//! MADDPG's (thread count, cut and killed runs resumed byte-identical, evaluation and the
//! simulator on the learned policies), learning the two-police rule on the tiny yard, and
//! its config errors.

use crate::train::{
    assert_killed_runs_resume_as, assert_same_files, eval_success, tiny_data, train_args, train_ok,
    write, Kills,
};
use crate::util::{assert_error, mixrl, stderr, stdout};

/// Small MAPPO networks: 4 worlds per iteration, 2 epochs of 2 minibatches.
const SMALL_MAPPO: &str = "[maddpg]\nalgorithm = \"mappo\"\nhidden = 16\n\
    [ppo]\nworlds = 4\nepochs = 2\nminibatches = 2\n";

fn episodes_rows(run: &std::path::Path) -> usize {
    std::fs::read_to_string(run.join("episodes.csv"))
        .unwrap()
        .lines()
        .count()
}

#[test]
fn mappo_runs_are_the_same_at_any_thread_count_and_a_cut_run_resumes_byte_identical() {
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(tmp, "mappo.toml", SMALL_MAPPO);
    let common = ["--episodes", "16", "--checkpoint-every", "8", "--seed", "5"];
    let one = tmp.join("one");
    train_ok(
        tmp,
        &cfg,
        &one,
        &[&common[..], &["--threads", "1"]].concat(),
    );
    let two = tmp.join("two");
    train_ok(
        tmp,
        &cfg,
        &two,
        &[&common[..], &["--threads", "2"]].concat(),
    );
    assert_same_files(&one, &two);
    assert_eq!(episodes_rows(&one), 17);
    // One update per iteration of 4 episodes, a row per police robot.
    let progress = std::fs::read_to_string(one.join("progress.csv")).unwrap();
    assert_eq!(progress.lines().count(), 1 + 4 * 2, "{progress}");
    // Cut at episode 10: the run stops at the end of that iteration (12); the checkpoint
    // is at 8, so episodes 9-12 are on disk but not in it and the resume redoes them.
    let cut = tmp.join("cut");
    train_ok(
        tmp,
        &cfg,
        &cut,
        &[&common[..], &["--stop-after", "10"]].concat(),
    );
    assert_eq!(episodes_rows(&cut), 13);
    let o = mixrl(&["train", "--resume", cut.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_same_files(&one, &cut);
    // Evaluation and the simulator run the learned policies.
    let o = mixrl(&["eval", "--run", one.to_str().unwrap(), "--episodes", "5"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = mixrl(&[
        "simulate",
        "--policy",
        one.to_str().unwrap(),
        "--episodes",
        "3",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).starts_with("tiny: team p1+p2 (learned policies)"));
}

#[test]
fn a_killed_mappo_run_resumes_byte_identical() {
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(tmp, "mappo.toml", SMALL_MAPPO);
    let common = [
        "--episodes",
        "48",
        "--checkpoint-every",
        "4",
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
            kills: 3,
            checkpoints: 11,
            every: 4,
            per_checkpoint: wall.div_f64(12.0),
            seed: 0xC0DE,
        },
    );
}

#[test]
fn mappo_learns_the_papers_two_police_rule_on_the_tiny_yard() {
    // Two Iris against the scripted criminal, two police within 1.0 m capture, the matd3
    // preset's rewards and observations with MAPPO and no demonstrations.
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(
        tmp,
        "mappo_yard.toml",
        "[maddpg]\nalgorithm = \"mappo\"\nhidden = 32\n\
         [learn]\ndemo_episodes = 0\n[ppo]\nworlds = 16\nminibatches = 4\n",
    );
    let run = tmp.join("mappo");
    train_ok(
        tmp,
        &cfg,
        &run,
        &["--preset", "matd3", "--episodes", "1600", "--seed", "2"],
    );
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(config.contains("quorum = 2") && config.contains("algorithm = \"mappo\""));
    let after = eval_success(&run);
    assert!(
        after >= 0.6,
        "MAPPO: success {after} on the two-police rule"
    );
}

#[test]
fn ppo_settings_are_checked_and_refused_outside_mappo_runs() {
    let data = tiny_data();
    let tmp = data.path();
    let run = tmp.join("r");
    let cfg = write(
        tmp,
        "bad.toml",
        "[maddpg]\nalgorithm = \"mappo\"\n[ppo]\ngae_lambda = 2.0\n",
    );
    let o = crate::train::train(tmp, &cfg, &run, &["--episodes", "4"]);
    assert_error(&o, &["bad.toml", "ppo.gae_lambda", "2 is outside [0, 1]"]);
    assert!(!run.join("config.toml").exists());
    let cfg = write(tmp, "stray.toml", "[ppo]\nworlds = 8\n");
    let o = crate::train::train(tmp, &cfg, &run, &["--episodes", "4"]);
    assert_error(
        &o,
        &["stray.toml", "is for maddpg.algorithm = \"mappo\" only"],
    );
}

#[test]
fn the_mappo_preset_writes_a_mappo_run_with_its_ppo_section() {
    let data = tiny_data();
    let tmp = data.path();
    let cfg = write(tmp, "none.toml", "");
    let run = tmp.join("p");
    train_ok(tmp, &cfg, &run, &["--preset", "mappo", "--episodes", "8"]);
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    let t: toml::Table = config.parse().unwrap();
    assert_eq!(t["run"]["preset"].as_str(), Some("mappo"));
    assert_eq!(t["maddpg"]["algorithm"].as_str(), Some("mappo"));
    // The interceptor's demonstrations, 1,000 episodes (chosen on tuning seeds 101-105).
    assert_eq!(t["learn"]["demo_episodes"].as_integer(), Some(1000));
    assert_eq!(t["learn"]["demonstrator"].as_str(), Some("intercept"));
    assert_eq!(
        t["learn"]["scripted_criminal_episodes"].as_integer(),
        Some(8000)
    );
    // The engagement reward in potential form, R_position too (the matd3 preset's).
    assert_eq!(t["learn"]["objective"].as_str(), Some("potential"));
    assert_eq!(t["learn"]["position"].as_str(), Some("potential"));
    assert_eq!(t["ppo"]["worlds"].as_integer(), Some(32));
    // The matd3 preset's files keep no [ppo] section.
    let matd3 = tmp.join("m");
    train_ok(tmp, &cfg, &matd3, &["--preset", "matd3", "--episodes", "1"]);
    let config = std::fs::read_to_string(matd3.join("config.toml")).unwrap();
    assert!(!config.contains("[ppo]"), "{config}");
    // `tuned` (the default of `mixrl train`) is the mappo preset's values under its own name.
    let tuned = tmp.join("t");
    train_ok(tmp, &cfg, &tuned, &["--preset", "tuned", "--episodes", "8"]);
    let t2: toml::Table = std::fs::read_to_string(tuned.join("config.toml"))
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(t2["run"]["preset"].as_str(), Some("tuned"));
    for section in ["sim", "maddpg", "learn", "ppo"] {
        assert_eq!(t2[section], t[section], "[{section}]");
    }
}
