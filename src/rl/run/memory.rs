//! What a run's learner will hold, estimated from its config before any network or
//! buffer is allocated (issue 26: a run too large for this process is refused with the
//! estimate, exit 2, instead of aborting on allocation).

#![forbid(unsafe_code)]

use super::config::{GeneralSetup, RunConfig, RunSetup};
use crate::limits::Estimate;
use crate::rl::config::Algorithm;
use crate::rl::general::{task_env, CapTable, Task, Widths, SLOTS};
use crate::rl::mlp::MlpShape;
use crate::rl::CriminalMode;

/// f32 copies of every parameter a learner keeps: the parameters, their gradients,
/// Adam's two moments and the target networks.
const COPIES: u64 = 5;

/// Bytes of an f32.
const F32: u64 = 4;

/// The learner of `config` on `built`: its networks (with their copies), the replay
/// buffer it can fill (MADDPG/MATD3) or the rollouts of its worlds (MAPPO), and the
/// minibatch activations.
pub(crate) fn learner_memory(config: &RunConfig, built: &RunSetup) -> Estimate {
    let m = &config.maddpg;
    let learn = built.learn.clone();
    let police = built.team.len();
    let obs = built.arena.obs_len(police) + learn.extra_obs();
    let all = police + 1;
    let agents = match config.run.criminal {
        CriminalMode::Learned => all,
        CriminalMode::Scripted => police,
    };
    let steps = u64::from(built.arena.config.max_steps);
    let what = format!("training {} agents with hidden = {}", agents, m.hidden);
    let e = Estimate::new(what);
    let shape = |inp: usize, out: usize| {
        MlpShape {
            inp,
            hidden: m.hidden,
            out,
        }
        .len() as u64
    };
    match (&config.ppo, m.algorithm) {
        (Some(p), Algorithm::Mappo) => {
            let types = built.arena.db.robots().len();
            let nets = agents as u64;
            let params = nets * (shape(obs + types, 2) + shape(all * obs + agents, 1));
            let rows = (p.worlds as u64)
                .saturating_mul(steps)
                .saturating_mul(agents as u64);
            let per_row = (obs + all * obs + 16) as u64;
            e.part("networks", params * COPIES, F32)
                .part("rollouts", rows.saturating_mul(per_row), F32)
                .part("activations", rows.saturating_mul(4 * m.hidden as u64), F32)
        }
        _ => {
            let observed = if learn.critic_state { all } else { agents };
            let joint = observed * obs + 2 * agents;
            let critics = if m.algorithm == Algorithm::Matd3 {
                2
            } else {
                1
            } * agents as u64;
            let params = agents as u64 * shape(obs, 2) + critics * shape(joint, 1);
            let rows = (m.buffer_size as u64).min(config.run.episodes.saturating_mul(steps));
            let per_row = (2 * observed * obs + 3 * agents + 1) as u64;
            let batch = m.batch_size as u64 * critics * (joint + 2 * m.hidden) as u64 * 4;
            e.part("networks", params * COPIES, F32)
                .part("replay buffer", rows.saturating_mul(per_row), F32)
                .part("minibatch activations", batch, F32)
        }
    }
}

/// A generalist run's learner: its two set networks (with their copies), the rollouts of
/// its worlds at the longest horizon and the largest team, and the minibatch activations.
pub(crate) fn general_memory(config: &RunConfig, g: &GeneralSetup) -> Estimate {
    let (Some(p), Some(t)) = (&config.ppo, &config.tasks) else {
        return Estimate::new("a generalist run");
    };
    let caps = CapTable::new(&g.db);
    let probe = Task {
        map: 0,
        team: g.tasks.teams[0].clone(),
    };
    let w = Widths::of(&task_env(&g.tasks, &probe, &g.config, 0), &caps);
    let steps = g
        .tasks
        .maps
        .iter()
        .map(|m| u64::from(m.1.config.max_steps))
        .max()
        .unwrap_or(0);
    let rows = (p.worlds as u64)
        .saturating_mul(steps)
        .saturating_mul(t.sizes[1] as u64);
    let per_row =
        (w.own + w.cap + w.critic_own + SLOTS * (w.member + w.critic_member + 1) + 8) as u64;
    let h = config.maddpg.hidden as u64;
    let params = 2 * (per_row + 2 * t.embed as u64 + 2 * h) * h;
    Estimate::new(format!("a generalist with hidden = {h}"))
        .part("networks", params * COPIES, F32)
        .part("rollouts", rows.saturating_mul(per_row), F32)
        .part("activations", rows.saturating_mul(6 * h), F32)
}
