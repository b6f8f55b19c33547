//! Batched networks on candle: the same architecture for every agent, one weight tensor
//! per layer with the agent as the leading dimension, so one batched matrix product
//! serves all agents. Initial weights come from our seeded RNG (candle's CPU RNG cannot
//! be seeded). With [`super::CandleMaddpg`] this is the reference the hand-written
//! networks in `mlp.rs` are tested against; nothing else touches candle.

#![forbid(unsafe_code)]

use candle_core::{DType, Device, Result, Tensor, Var};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// One layer for `agents` agents: weights [agents, in, out], bias [agents, 1, out].
#[derive(Debug, Clone)]
pub struct BatchedLinear {
    /// Weights.
    pub w: Var,
    /// Bias.
    pub b: Var,
}

impl BatchedLinear {
    /// PyTorch's default `Linear` initialisation, from `rng`: uniform in ±1/√in for weights and bias.
    pub fn new(
        agents: usize,
        inp: usize,
        out: usize,
        rng: &mut ChaCha8Rng,
        dev: &Device,
    ) -> Result<Self> {
        let bound = 1.0 / (inp as f32).sqrt();
        let mut draw =
            |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-bound..bound)).collect() };
        let w = Tensor::from_vec(draw(agents * inp * out), (agents, inp, out), dev)?;
        let b = Tensor::from_vec(draw(agents * out), (agents, 1, out), dev)?;
        Ok(Self {
            w: Var::from_tensor(&w)?,
            b: Var::from_tensor(&b)?,
        })
    }

    /// x [agents, batch, in] → [agents, batch, out].
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        x.matmul(self.w.as_tensor())?
            .broadcast_add(self.b.as_tensor())
    }
}

/// A two-hidden-layer ReLU perceptron per agent.
#[derive(Debug, Clone)]
pub struct BatchedMlp {
    /// The three layers.
    pub layers: [BatchedLinear; 3],
}

impl BatchedMlp {
    /// in → hidden → hidden → out, for `agents` agents.
    pub fn new(
        agents: usize,
        inp: usize,
        hidden: usize,
        out: usize,
        rng: &mut ChaCha8Rng,
        dev: &Device,
    ) -> Result<Self> {
        Ok(Self {
            layers: [
                BatchedLinear::new(agents, inp, hidden, rng, dev)?,
                BatchedLinear::new(agents, hidden, hidden, rng, dev)?,
                BatchedLinear::new(agents, hidden, out, rng, dev)?,
            ],
        })
    }

    /// The output before any output activation: x [agents, batch, in] → [agents, batch, out].
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let h = self.layers[0].forward(x)?.relu()?;
        let h = self.layers[1].forward(&h)?.relu()?;
        self.layers[2].forward(&h)
    }

    /// The same as [`BatchedMlp::forward`] when every agent gets the same input x [batch, in]:
    /// the first layer is then one matrix product of x with all agents' weights side by
    /// side ([in, agents·hidden]) instead of `agents` products of a copied input.
    pub fn forward_shared(&self, x: &Tensor) -> Result<Tensor> {
        let w = self.layers[0].w.as_tensor();
        let (a, inp, h) = w.dims3()?;
        let n = x.dims()[0];
        let wide = w.transpose(0, 1)?.contiguous()?.reshape((inp, a * h))?;
        let h0 = x
            .matmul(&wide)?
            .reshape((n, a, h))?
            .transpose(0, 1)?
            .contiguous()?
            .broadcast_add(self.layers[0].b.as_tensor())?
            .relu()?;
        let h1 = self.layers[1].forward(&h0)?.relu()?;
        self.layers[2].forward(&h1)
    }

    /// Every parameter, in a fixed order (layer by layer, weight then bias).
    pub fn vars(&self) -> Vec<&Var> {
        self.layers.iter().flat_map(|l| [&l.w, &l.b]).collect()
    }

    /// A detached copy (for target networks).
    pub fn copy(&self) -> Result<Self> {
        let c = |v: &Var| Var::from_tensor(&v.as_tensor().copy()?);
        let l = |x: &BatchedLinear| -> Result<BatchedLinear> {
            Ok(BatchedLinear {
                w: c(&x.w)?,
                b: c(&x.b)?,
            })
        };
        Ok(Self {
            layers: [
                l(&self.layers[0])?,
                l(&self.layers[1])?,
                l(&self.layers[2])?,
            ],
        })
    }

    /// Polyak update of `self` towards `src`: θ ← τ·θ_src + (1 − τ)·θ.
    pub fn soft_update(&self, src: &Self, tau: f64) -> Result<()> {
        for (t, s) in self.vars().into_iter().zip(src.vars()) {
            let n = ((s.as_tensor() * tau)? + (t.as_tensor() * (1.0 - tau))?)?;
            t.set(&n)?;
        }
        Ok(())
    }
}

/// Adam with its moments in our hands (candle's AdamW keeps them private), so a run can
/// be checkpointed and resumed exactly. Gradients are clipped per agent to a global L2
/// norm over the network's parameters before the step.
#[derive(Debug)]
pub struct CandleAdam {
    /// Learning rate.
    pub lr: f64,
    /// β1 (0.9), β2 (0.999), ε (1e-8): PyTorch's defaults.
    pub betas: (f64, f64, f64),
    /// Largest per-agent gradient norm.
    pub clip: f64,
    /// Steps taken.
    pub t: u64,
    /// First and second moments, one pair per parameter.
    pub moments: Vec<(Tensor, Tensor)>,
}

impl CandleAdam {
    /// Adam for the parameters `vars`.
    pub fn new(vars: &[&Var], lr: f64, clip: f64) -> Result<Self> {
        let moments = vars
            .iter()
            .map(|v| Ok((v.as_tensor().zeros_like()?, v.as_tensor().zeros_like()?)))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            lr,
            betas: (0.9, 0.999, 1e-8),
            clip,
            t: 0,
            moments,
        })
    }

    /// One step on `vars` with gradients `grads` (same order; `None` = zero gradient).
    /// The leading dimension of every parameter is the agent; each agent's gradient is
    /// scaled to a global norm of at most `clip` over all of that agent's parameters.
    pub fn step(&mut self, vars: &[&Var], grads: &[Option<Tensor>]) -> Result<()> {
        let (b1, b2, eps) = self.betas;
        self.t += 1;
        let agents = vars[0].as_tensor().dims()[0];
        let zeros: Vec<Tensor> = vars
            .iter()
            .map(|v| v.as_tensor().zeros_like())
            .collect::<Result<_>>()?;
        let g: Vec<&Tensor> = grads
            .iter()
            .zip(&zeros)
            .map(|(g, z)| g.as_ref().unwrap_or(z))
            .collect();
        // Per-agent squared norm: sum over every parameter's non-agent dims.
        let mut sq = Tensor::zeros((agents,), DType::F32, vars[0].as_tensor().device())?;
        for x in &g {
            sq = (sq + x.sqr()?.flatten_from(1)?.sum(1)?)?;
        }
        let norm = sq.sqrt()?;
        // scale = min(1, clip / norm), safe at norm 0.
        let scale = (norm.clamp(self.clip, f64::INFINITY)?.recip()? * self.clip)?;
        let bc1 = 1.0 - b1.powi(self.t as i32);
        let bc2 = 1.0 - b2.powi(self.t as i32);
        for ((v, x), (m, s)) in vars.iter().zip(&g).zip(self.moments.iter_mut()) {
            let rank = x.rank();
            let mut shape = vec![agents];
            shape.extend(std::iter::repeat_n(1, rank - 1));
            let gx = x.broadcast_mul(&scale.reshape(shape)?)?;
            *m = ((&*m * b1)? + (&gx * (1.0 - b1))?)?;
            *s = ((&*s * b2)? + (gx.sqr()? * (1.0 - b2))?)?;
            let mhat = (&*m / bc1)?;
            let vhat = (&*s / bc2)?;
            let upd = (mhat / (vhat.sqrt()? + eps)?)?;
            v.set(&(v.as_tensor() - (upd * self.lr)?)?)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    #[test]
    fn shared_input_forward_equals_the_batched_forward() {
        let dev = Device::Cpu;
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let m = BatchedMlp::new(3, 7, 5, 1, &mut rng, &dev).unwrap();
        let x: Vec<f32> = (0..4 * 7).map(|k| (k as f32 * 0.37).sin()).collect();
        let x = Tensor::from_vec(x, (4, 7), &dev).unwrap();
        let shared = m
            .forward_shared(&x)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let copied = m
            .forward(
                &x.unsqueeze(0)
                    .unwrap()
                    .broadcast_as((3, 4, 7))
                    .unwrap()
                    .contiguous()
                    .unwrap(),
            )
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        assert_eq!(shared.len(), 12);
        for (a, b) in shared.iter().zip(&copied) {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
    }
}
