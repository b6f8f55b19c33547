//! Hand-written batched perceptrons: forward, backward and Adam for many agents' small
//! networks, on the `gemm` crate's single-threaded kernels with preallocated buffers.
//!
//! Why not candle's autograd: at our shapes (64 hidden units, batch 1024) candle measured
//! 12 MADDPG updates/s against PyTorch's 16.5, its backprop graph and element-wise maps
//! costing as much as the matrix products. The same update here is a fixed sequence of
//! matrix products and loops; candle's version (`CandleMaddpg`, feature `candle-ref`) stays as the
//! reference it is tested against.
//!
//! Parameters of one network live in one flat `f32` vector per agent, in the order
//! W1 [in × h], b1 [h], W2 [h × h], b2 [h], W3 [h × out], b3 [out] (row-major, `x · W`),
//! and the agents' vectors are concatenated. Gradients, Adam moments and target networks
//! use the same layout, so clipping, Adam and soft updates are plain loops.

#![forbid(unsafe_code)]

pub(crate) use super::kernel::View;
use super::kernel::{dense_row, dense_row_onto, matmul};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Shapes of a two-hidden-layer ReLU perceptron.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MlpShape {
    /// Input width.
    pub inp: usize,
    /// Hidden units (both layers).
    pub hidden: usize,
    /// Output width.
    pub out: usize,
}

impl MlpShape {
    /// Parameters per agent.
    pub fn len(&self) -> usize {
        let (i, h, o) = (self.inp, self.hidden, self.out);
        i * h + h + h * h + h + h * o + o
    }

    /// Never empty (every width is at least 1); here for clippy's `len` convention.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Offsets of W1, b1, W2, b2, W3, b3 in an agent's vector.
    pub(crate) fn offsets(&self) -> [usize; 6] {
        let (i, h, o) = (self.inp, self.hidden, self.out);
        let w1 = 0;
        let b1 = w1 + i * h;
        let w2 = b1 + h;
        let b2 = w2 + h * h;
        let w3 = b2 + h;
        let b3 = w3 + h * o;
        [w1, b1, w2, b2, w3, b3]
    }
}

/// `agents` networks of one shape, parameters concatenated agent by agent.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    /// Agents.
    pub agents: usize,
    /// Layer widths.
    pub shape: MlpShape,
    /// Every parameter (agents × shape.len()).
    pub params: Vec<f32>,
}

impl Mlp {
    /// PyTorch's default `Linear` initialisation from `rng` (uniform in ±1/√fan_in for weights
    /// and biases). Draws in the order of `BatchedMlp::new` (feature `candle-ref`) (layer by layer: every
    /// agent's weights, then every agent's biases), so both start from the same numbers.
    pub fn new(agents: usize, shape: MlpShape, rng: &mut ChaCha8Rng) -> Self {
        let p = shape.len();
        let off = shape.offsets();
        let mut params = vec![0f32; agents * p];
        let layers = [
            (shape.inp, shape.hidden, off[0], off[1]),
            (shape.hidden, shape.hidden, off[2], off[3]),
            (shape.hidden, shape.out, off[4], off[5]),
        ];
        for (inp, out, w, b) in layers {
            let bound = 1.0 / (inp as f32).sqrt();
            for a in 0..agents {
                for k in 0..inp * out {
                    params[a * p + w + k] = rng.random_range(-bound..bound);
                }
            }
            for a in 0..agents {
                for k in 0..out {
                    params[a * p + b + k] = rng.random_range(-bound..bound);
                }
            }
        }
        Self {
            agents,
            shape,
            params,
        }
    }

    /// Agent `a`'s parameters.
    pub fn agent(&self, a: usize) -> &[f32] {
        let p = self.shape.len();
        &self.params[a * p..(a + 1) * p]
    }

    /// Polyak update towards `src`: θ ← τ·θ_src + (1 − τ)·θ.
    pub fn soft_update(&mut self, src: &Mlp, tau: f32) {
        soft_update(&mut self.params, &src.params, tau);
    }

    /// Output of agent `a` for one input `x` (no batch), written to `y` (shape.out values).
    /// Plain loops: at batch 1 they beat any matrix-product call.
    pub fn forward_one(&self, a: usize, x: &[f32], y: &mut [f32], scratch: &mut [f32]) {
        assert_eq!(x.len(), self.shape.inp, "input width");
        let h = self.shape.hidden;
        let (h1, h2) = scratch[..2 * h].split_at_mut(h);
        self.first_layer_prefix(a, x, h1);
        self.forward_one_rest(a, h1, h2, y);
    }

    /// The first layer's sums over an input's leading part `prefix` (before the ReLU):
    /// what [`Mlp::forward_one_after`] goes on from, so that inputs sharing a prefix
    /// (the critic's state before each agent's one-hot) compute it once.
    pub fn first_layer_prefix(&self, a: usize, prefix: &[f32], out: &mut [f32]) {
        assert!(prefix.len() <= self.shape.inp, "input width");
        let (h, off) = (self.shape.hidden, self.shape.offsets());
        let p = self.agent(a);
        let w = &p[off[0]..off[0] + prefix.len() * h];
        dense_row(prefix, w, &p[off[1]..off[2]], &mut out[..h]);
    }

    /// [`Mlp::forward_one`] of `prefix ++ tail` from `partial`, the prefix's
    /// [`Mlp::first_layer_prefix`]: the same operations in the same order, the same bits.
    pub fn forward_one_after(
        &self,
        a: usize,
        partial: &[f32],
        tail: &[f32],
        y: &mut [f32],
        scratch: &mut [f32],
    ) {
        assert!(tail.len() <= self.shape.inp, "input width");
        let (h, off) = (self.shape.hidden, self.shape.offsets());
        let p = self.agent(a);
        let (h1, h2) = scratch[..2 * h].split_at_mut(h);
        h1.copy_from_slice(&partial[..h]);
        dense_row_onto(tail, &p[off[1] - tail.len() * h..off[1]], h1);
        self.forward_one_rest(a, h1, h2, y);
    }

    /// From the first layer's sums `h1` on: its ReLU, the second layer into `h2`, the
    /// output into `y`.
    fn forward_one_rest(&self, a: usize, h1: &mut [f32], h2: &mut [f32], y: &mut [f32]) {
        let (o, off) = (self.shape.out, self.shape.offsets());
        let p = self.agent(a);
        h1.iter_mut().for_each(|v| *v = v.max(0.0));
        dense_row(h1, &p[off[2]..off[3]], &p[off[3]..off[4]], h2);
        h2.iter_mut().for_each(|v| *v = v.max(0.0));
        dense_row(h2, &p[off[4]..off[5]], &p[off[5]..off[5] + o], &mut y[..o]);
    }
}

/// θ ← τ·src + (1 − τ)·θ, element-wise.
pub fn soft_update(dst: &mut [f32], src: &[f32], tau: f32) {
    for (t, s) in dst.iter_mut().zip(src) {
        *t = tau * s + (1.0 - tau) * *t;
    }
}

/// One agent's activations for a batch: post-ReLU hidden layers and the output.
#[derive(Debug, Clone, Default)]
pub struct Activations {
    /// Rows in the batch.
    pub n: usize,
    /// First hidden layer after ReLU [n × h].
    pub h1: Vec<f32>,
    /// Second hidden layer after ReLU [n × h].
    pub h2: Vec<f32>,
    /// Output [n × out].
    pub y: Vec<f32>,
    d1: Vec<f32>,
    d2: Vec<f32>,
}

impl Activations {
    fn resize(&mut self, n: usize, s: MlpShape) {
        self.n = n;
        for v in [&mut self.h1, &mut self.h2, &mut self.d1, &mut self.d2] {
            v.resize(n * s.hidden, 0.0);
        }
        self.y.resize(n * s.out, 0.0);
    }
}

fn bias_relu(h: &mut [f32], b: &[f32]) {
    for row in h.chunks_exact_mut(b.len()) {
        for (v, bb) in row.iter_mut().zip(b) {
            *v = (*v + bb).max(0.0);
        }
    }
}

fn add_bias(y: &mut [f32], b: &[f32]) {
    for row in y.chunks_exact_mut(b.len()) {
        for (v, bb) in row.iter_mut().zip(b) {
            *v += bb;
        }
    }
}

fn column_sums(g: &mut [f32], d: &[f32]) {
    g.fill(0.0);
    for row in d.chunks_exact(g.len()) {
        for (s, v) in g.iter_mut().zip(row) {
            *s += v;
        }
    }
}

fn relu_mask(d: &mut [f32], h: &[f32]) {
    // A select, not a branch, so that it vectorises.
    for (dv, hv) in d.iter_mut().zip(h) {
        *dv = if *hv > 0.0 { *dv } else { 0.0 };
    }
}

/// Forward pass of one agent's network `p` on the batch `x` (n rows, `x.cols == inp`).
pub(crate) fn forward(p: &[f32], s: MlpShape, x: View, act: &mut Activations) {
    let (h, o, n) = (s.hidden, s.out, x.rows);
    let off = s.offsets();
    act.resize(n, s);
    matmul(
        &mut act.h1,
        h,
        x,
        View::rows(&p[off[0]..off[1]], s.inp, h, h),
        false,
    );
    bias_relu(&mut act.h1, &p[off[1]..off[2]]);
    matmul(
        &mut act.h2,
        h,
        View::rows(&act.h1, n, h, h),
        View::rows(&p[off[2]..off[3]], h, h, h),
        false,
    );
    bias_relu(&mut act.h2, &p[off[3]..off[4]]);
    matmul(
        &mut act.y,
        o,
        View::rows(&act.h2, n, h, h),
        View::rows(&p[off[4]..off[5]], h, o, o),
        false,
    );
    add_bias(&mut act.y, &p[off[5]..off[5] + o]);
}

/// What a backward pass computes besides the hidden layers' gradients.
pub(crate) struct BackwardWants<'a> {
    /// Parameter gradients (overwritten), same layout as `p`.
    pub grad: Option<&'a mut [f32]>,
    /// Gradient with respect to input columns `cols.0 .. cols.0 + cols.1`, written as
    /// [n × cols.1] (overwritten).
    pub input: Option<(&'a mut [f32], (usize, usize))>,
}

/// Backward pass of one agent's network from the output gradient `dy` [n × out], after
/// [`forward`] on the same `x` filled `act`.
pub(crate) fn backward(
    p: &[f32],
    s: MlpShape,
    x: View,
    act: &mut Activations,
    dy: &[f32],
    want: BackwardWants,
) {
    let (h, o, n) = (s.hidden, s.out, x.rows);
    let off = s.offsets();
    let Activations { h1, h2, d1, d2, .. } = act;
    let dy_v = View::rows(dy, n, o, o);
    // dH2 = dY · W3ᵀ ⊙ [h2 > 0]
    matmul(
        d2,
        h,
        dy_v,
        View::rows(&p[off[4]..off[5]], h, o, o).t(),
        false,
    );
    relu_mask(d2, h2);
    // dH1 = dH2 · W2ᵀ ⊙ [h1 > 0]
    matmul(
        d1,
        h,
        View::rows(d2, n, h, h),
        View::rows(&p[off[2]..off[3]], h, h, h).t(),
        false,
    );
    relu_mask(d1, h1);
    if let Some(g) = want.grad {
        let (g, rest) = g.split_at_mut(off[1]);
        matmul(g, h, x.t(), View::rows(d1, n, h, h), false);
        let (gb1, rest) = rest.split_at_mut(h);
        column_sums(gb1, d1);
        let (gw2, rest) = rest.split_at_mut(h * h);
        matmul(
            gw2,
            h,
            View::rows(h1, n, h, h).t(),
            View::rows(d2, n, h, h),
            false,
        );
        let (gb2, rest) = rest.split_at_mut(h);
        column_sums(gb2, d2);
        let (gw3, gb3) = rest.split_at_mut(h * o);
        matmul(gw3, o, View::rows(h2, n, h, h).t(), dy_v, false);
        column_sums(&mut gb3[..o], dy);
    }
    if let Some((dx, (c0, w))) = want.input {
        // dX[:, c0..c0+w] = dH1 · W1[c0..c0+w, :]ᵀ
        let w1 = &p[off[0] + c0 * h..off[0] + (c0 + w) * h];
        matmul(
            dx,
            w,
            View::rows(d1, n, h, h),
            View::rows(w1, w, h, h).t(),
            false,
        );
    }
}

/// Adam (PyTorch's defaults β1 0.9, β2 0.999, ε 1e-8) over many agents' parameters with
/// its moments in our hands, so a run can be checkpointed and resumed exactly. Each
/// agent's gradient is first scaled to a global L2 norm of at most `clip`.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    /// Learning rate.
    pub lr: f64,
    /// Largest per-agent gradient norm.
    pub clip: f64,
    /// Steps taken.
    pub t: u64,
    /// First moments (same layout as the parameters).
    pub m: Vec<f32>,
    /// Second moments.
    pub v: Vec<f32>,
}

/// β1, β2, ε.
pub const ADAM_BETAS: (f64, f64, f64) = (0.9, 0.999, 1e-8);

impl Adam {
    /// Adam for `len` parameters.
    pub fn new(len: usize, lr: f64, clip: f64) -> Self {
        Self {
            lr,
            clip,
            t: 0,
            m: vec![0.0; len],
            v: vec![0.0; len],
        }
    }

    /// One step for one agent: `t` is the step number after incrementing (1 for the first).
    pub(crate) fn step_agent(
        lr: f64,
        clip: f64,
        t: u64,
        p: &mut [f32],
        g: &[f32],
        m: &mut [f32],
        v: &mut [f32],
    ) {
        let (b1, b2, eps) = ADAM_BETAS;
        let norm = g.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>().sqrt();
        let scale = if norm > clip { clip / norm } else { 1.0 } as f32;
        let bc1 = (1.0 - b1.powi(t as i32)) as f32;
        let bc2 = (1.0 - b2.powi(t as i32)) as f32;
        let (b1, b2, eps, lr) = (b1 as f32, b2 as f32, eps as f32, lr as f32);
        // Moments of parameters whose gradient stays zero (dead units, constant inputs)
        // decay geometrically into subnormal floats, which x86 computes on ~100× slower;
        // they are flushed to zero (far below ε, so the step is unchanged).
        let flush = |x: f32| if x.abs() < f32::MIN_POSITIVE { 0.0 } else { x };
        for (((p, g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
            let g = g * scale;
            *m = flush(b1 * *m + (1.0 - b1) * g);
            *v = flush(b2 * *v + (1.0 - b2) * g * g);
            *p -= lr * (*m / bc1) / ((*v / bc2).sqrt() + eps);
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    fn naive_matmul(a: View, b: View) -> Vec<f32> {
        let mut c = vec![0f32; a.rows * b.cols];
        for r in 0..a.rows {
            for col in 0..b.cols {
                let mut s = 0f32;
                for k in 0..a.cols {
                    s += a.data[r * a.rs + k * a.cs] * b.data[k * b.rs + col * b.cs];
                }
                c[r * b.cols + col] = s;
            }
        }
        c
    }

    #[test]
    fn strided_matmul_equals_the_naive_product() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut v =
            |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-1.0..1.0)).collect() };
        let a = v(7 * 9);
        let b = v(9 * 5);
        for (av, bv) in [
            (View::rows(&a, 7, 9, 9), View::rows(&b, 9, 5, 5)),
            (View::rows(&a, 9, 7, 7).t(), View::rows(&b, 5, 9, 9).t()),
            (View::rows(&a, 7, 4, 9), View::rows(&b, 4, 5, 5)),
        ] {
            let want = naive_matmul(av, bv);
            let mut got = vec![0f32; av.rows * bv.cols];
            matmul(&mut got, bv.cols, av, bv, false);
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() < 1e-5, "{g} vs {w}");
            }
            matmul(&mut got, bv.cols, av, bv, true);
            for (g, w) in got.iter().zip(&want) {
                assert!((g - 2.0 * w).abs() < 1e-5, "accumulate: {g} vs {}", 2.0 * w);
            }
        }
    }

    /// Finite differences of L = Σ y ⊙ c (c fixed) against the analytic gradient.
    #[test]
    fn backward_matches_finite_differences() {
        let s = MlpShape {
            inp: 5,
            hidden: 6,
            out: 2,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let net = Mlp::new(1, s, &mut rng);
        let n = 4;
        let x: Vec<f32> = (0..n * 5)
            .map(|k| ((k * 7 % 11) as f32 - 5.0) * 0.3)
            .collect();
        let c: Vec<f32> = (0..n * 2).map(|k| (k as f32 * 0.9).cos()).collect();
        let loss = |p: &[f32], x: &[f32]| -> f64 {
            let mut a = Activations::default();
            forward(p, s, View::rows(x, n, 5, 5), &mut a);
            a.y.iter().zip(&c).map(|(y, c)| f64::from(y * c)).sum()
        };
        let mut act = Activations::default();
        let xv = View::rows(&x, n, 5, 5);
        forward(&net.params, s, xv, &mut act);
        let mut grad = vec![0f32; s.len()];
        let mut dx = vec![0f32; n * 2];
        backward(
            &net.params,
            s,
            xv,
            &mut act,
            &c,
            BackwardWants {
                grad: Some(&mut grad),
                input: Some((&mut dx, (1, 2))),
            },
        );
        let eps = 1e-3f32;
        for k in 0..s.len() {
            let mut p = net.params.clone();
            p[k] += eps;
            let up = loss(&p, &x);
            p[k] -= 2.0 * eps;
            let down = loss(&p, &x);
            let fd = (up - down) / (2.0 * f64::from(eps));
            assert!(
                (fd - f64::from(grad[k])).abs() < 2e-3,
                "param {k}: fd {fd} vs {}",
                grad[k]
            );
        }
        for r in 0..n {
            for j in 0..2 {
                let mut xp = x.clone();
                xp[r * 5 + 1 + j] += eps;
                let up = loss(&net.params, &xp);
                xp[r * 5 + 1 + j] -= 2.0 * eps;
                let down = loss(&net.params, &xp);
                let fd = (up - down) / (2.0 * f64::from(eps));
                assert!((fd - f64::from(dx[r * 2 + j])).abs() < 2e-3);
            }
        }
    }

    #[test]
    fn forward_one_after_a_shared_prefix_is_forward_one_bit_for_bit() {
        let s = MlpShape {
            inp: 13,
            hidden: 16,
            out: 1,
        };
        let net = Mlp::new(2, s, &mut ChaCha8Rng::seed_from_u64(4));
        let prefix: Vec<f32> = (0..10).map(|k| (k as f32 * 0.7).cos()).collect();
        for a in 0..2 {
            let mut partial = [0f32; 16];
            net.first_layer_prefix(a, &prefix, &mut partial);
            for hot in 0..3 {
                let tail: Vec<f32> = (0..3).map(|k| f32::from(u8::from(k == hot))).collect();
                let x = [&prefix[..], &tail[..]].concat();
                let (mut want, mut got) = ([0f32; 1], [0f32; 1]);
                net.forward_one(a, &x, &mut want, &mut [0.0; 32]);
                net.forward_one_after(a, &partial, &tail, &mut got, &mut [0.0; 32]);
                assert_eq!(
                    want[0].to_bits(),
                    got[0].to_bits(),
                    "agent {a}, one-hot {hot}"
                );
            }
        }
    }

    #[test]
    fn forward_one_equals_the_batched_forward() {
        let s = MlpShape {
            inp: 9,
            hidden: 16,
            out: 2,
        };
        let net = Mlp::new(3, s, &mut ChaCha8Rng::seed_from_u64(1));
        let x: Vec<f32> = (0..9).map(|k| (k as f32).sin()).collect();
        for a in 0..3 {
            let mut act = Activations::default();
            forward(net.agent(a), s, View::rows(&x, 1, 9, 9), &mut act);
            let mut y = [0f32; 2];
            net.forward_one(a, &x, &mut y, &mut [0.0; 32]);
            assert!((y[0] - act.y[0]).abs() < 1e-5 && (y[1] - act.y[1]).abs() < 1e-5);
        }
    }

    #[test]
    fn adam_flushes_moments_that_would_become_subnormal() {
        let mut p = vec![1.0f32; 2];
        let (mut m, mut v) = (vec![1e-37f32, -1e-37], vec![1e-37f32, 1.0]);
        Adam::step_agent(0.01, 1.0, 5, &mut p, &[0.0, 0.0], &mut m, &mut v);
        // 0.9 · 1e-37 and 0.999 · 1e-37 are still normal (f32::MIN_POSITIVE is 1.18e-38):
        // kept. 0.9 · 1.2e-38 and 0.999 · 1.1e-38 would be subnormal: flushed to zero.
        assert!(m[0] > 0.0 && m[1] < 0.0 && v[0] > 0.0);
        let (mut m, mut v) = (vec![1.2e-38f32, -1.2e-38], vec![1.1e-38f32, 1.0]);
        Adam::step_agent(0.01, 1.0, 5, &mut p, &[0.0, 0.0], &mut m, &mut v);
        assert_eq!((m[0], m[1], v[0]), (0.0, 0.0, 0.0));
        assert!(v[1] > 0.99);
        assert!(m.iter().chain(&v).all(|x| x.is_normal() || *x == 0.0));
    }

    #[test]
    fn adam_first_step_moves_each_parameter_by_lr_against_its_gradient_sign() {
        // m̂ = g, v̂ = g² after one step, so the step is lr · g / (|g| + ε).
        let mut p = vec![1.0f32, -2.0, 0.5];
        let g = [0.3f32, -0.1, 0.0];
        let (mut m, mut v) = (vec![0.0; 3], vec![0.0; 3]);
        Adam::step_agent(0.01, 100.0, 1, &mut p, &g, &mut m, &mut v);
        assert!((p[0] - 0.99).abs() < 1e-6 && (p[1] + 1.99).abs() < 1e-6);
        assert_eq!(p[2], 0.5);
    }
}
