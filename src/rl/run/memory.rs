//! What a run's learner will hold, estimated from its config before any network or
//! buffer is allocated (issue 26: a run too large for this process is refused with the
//! estimate, exit 2, instead of aborting on allocation).

#![forbid(unsafe_code)]

use super::config::{RunConfig, RunSetup};
use crate::limits::Estimate;
use crate::rl::config::Algorithm;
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
