//! A network whose input does not fix the team: a robot's own features, its capability
//! vector, and its teammates as a masked set.
//!
//! Each teammate's row (its relative state and capabilities) goes through one shared
//! encoder φ; the encodings are averaged over the teammates present (a team of one pools
//! to zeros); the body reads (own features, pooled encoding). Two heads:
//!
//! - [`Head::Concat`]: the body's output is the network's (capabilities reach it only as
//!   part of the own features: CASH's RNN-EXP analogue);
//! - [`Head::Hyper`]: the body's output, after a ReLU, is multiplied by a linear layer
//!   whose weights and bias a hypernetwork writes from the robot's capability vector
//!   (CASH's hypernetwork head): y = z · W(c) + b(c).
//!
//! Every part is an [`MlpShape`] network of `mlp.rs`; their parameters are concatenated
//! (encoder, body, hypernetwork) in one vector, so Adam and clipping are plain loops.

#![forbid(unsafe_code)]

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::rl::mlp::{self, Activations, BackwardWants, Mlp, MlpShape, View};

/// How capabilities condition the output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Head {
    /// Capabilities concatenated into the input only.
    #[default]
    Concat,
    /// A hypernetwork on the capabilities writes the last layer.
    Hyper,
}

impl Head {
    /// Its name in files.
    pub fn name(self) -> &'static str {
        match self {
            Head::Concat => "concat",
            Head::Hyper => "hyper",
        }
    }
}

/// Widths of a set network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetShape {
    /// Own features per row.
    pub own: usize,
    /// Features per teammate.
    pub member: usize,
    /// Capability vector per row (the hypernetwork's input).
    pub cap: usize,
    /// Encoding width of a teammate.
    pub embed: usize,
    /// Hidden units of every part.
    pub hidden: usize,
    /// Output width.
    pub out: usize,
    /// The head.
    pub head: Head,
}

impl SetShape {
    /// The teammate encoder: `embed` units wide throughout (it runs once per teammate,
    /// so it is kept narrow).
    fn encoder(&self) -> MlpShape {
        MlpShape {
            inp: self.member,
            hidden: self.embed,
            out: self.embed,
        }
    }

    fn body(&self) -> MlpShape {
        MlpShape {
            inp: self.own + self.embed,
            hidden: self.hidden,
            out: match self.head {
                Head::Concat => self.out,
                Head::Hyper => self.hidden,
            },
        }
    }

    fn hyper(&self) -> Option<MlpShape> {
        (self.head == Head::Hyper).then_some(MlpShape {
            inp: self.cap,
            hidden: self.hidden,
            out: self.hidden * self.out + self.out,
        })
    }

    /// Offsets of the encoder, body and hypernetwork in the parameter vector, and its
    /// length.
    fn offsets(&self) -> [usize; 4] {
        let e = self.encoder().len();
        let b = e + self.body().len();
        let h = b + self.hyper().map_or(0, |s| s.len());
        [0, e, b, h]
    }

    /// Parameters.
    pub fn len(&self) -> usize {
        self.offsets()[3]
    }

    /// Never empty; here for clippy's `len` convention.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A batch of rows: `n` rows of own features and capabilities, each with `slots`
/// teammate rows of which `mask` says which are present.
#[derive(Debug, Clone, Copy)]
pub struct SetBatch<'a> {
    /// Rows.
    pub n: usize,
    /// Teammate slots per row.
    pub slots: usize,
    /// Own features [n × own].
    pub own: &'a [f32],
    /// Teammates [n × slots × member] (absent ones' values are ignored).
    pub members: &'a [f32],
    /// 1 for a present teammate, 0 for an empty slot [n × slots].
    pub mask: &'a [f32],
    /// Capability vectors [n × cap] (read by the hypernetwork head only).
    pub cap: &'a [f32],
}

/// One forward pass's intermediate values, for the backward pass.
#[derive(Debug, Clone, Default)]
pub struct SetActivations {
    /// The present teammates' rows, gathered.
    compact: Vec<f32>,
    /// The batch row of each gathered teammate.
    row_of: Vec<usize>,
    /// Teammates present per batch row.
    count: Vec<f32>,
    enc: Activations,
    /// (own, pooled encoding) per row.
    body_x: Vec<f32>,
    body: Activations,
    hyper: Activations,
    /// ReLU of the body's output (hypernetwork head).
    z: Vec<f32>,
    /// The network's output [n × out].
    pub y: Vec<f32>,
}

/// A set network's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct SetNet {
    /// Widths.
    pub shape: SetShape,
    /// Encoder, body and hypernetwork parameters, concatenated.
    pub params: Vec<f32>,
}

/// Scale `shape`'s last layer (W3 and b3) in `p` by `gain`.
fn scale_last(p: &mut [f32], shape: MlpShape, gain: f32) {
    let off = shape.offsets();
    p[off[4]..].iter_mut().for_each(|w| *w *= gain);
}

impl SetNet {
    /// PyTorch-style initialisation of every part from `rng`; the output layer (the
    /// hypernetwork's, with that head) scaled by `gain` (MAPPO's 0.01 for a policy).
    pub fn new(shape: SetShape, gain: f32, rng: &mut ChaCha8Rng) -> Self {
        let mut params = Mlp::new(1, shape.encoder(), rng).params;
        let mut body = Mlp::new(1, shape.body(), rng).params;
        match shape.hyper() {
            None => scale_last(&mut body, shape.body(), gain),
            Some(h) => {
                let mut hyper = Mlp::new(1, h, rng).params;
                scale_last(&mut hyper, h, gain);
                params.extend_from_slice(&body);
                body = hyper;
            }
        }
        params.extend_from_slice(&body);
        debug_assert_eq!(params.len(), shape.len());
        Self { shape, params }
    }

    fn parts(&self) -> (&[f32], &[f32], &[f32]) {
        let o = self.shape.offsets();
        (
            &self.params[o[0]..o[1]],
            &self.params[o[1]..o[2]],
            &self.params[o[2]..o[3]],
        )
    }

    /// Forward pass on `b`; the output is `act.y` [n × out]. Only the teammates present
    /// are encoded (a mask value above 0 counts as present).
    pub fn forward(&self, b: SetBatch, act: &mut SetActivations) {
        let s = self.shape;
        let (pe, pb, ph) = self.parts();
        gather_present(b, s.member, act);
        let m = act.row_of.len();
        let mview = View::rows(&act.compact, m, s.member, s.member);
        mlp::forward(pe, s.encoder(), mview, &mut act.enc);
        act.body_x.clear();
        act.body_x.resize(b.n * (s.own + s.embed), 0.0);
        let w = s.own + s.embed;
        for r in 0..b.n {
            act.body_x[r * w..r * w + s.own].copy_from_slice(&b.own[r * s.own..(r + 1) * s.own]);
        }
        for (p, &r) in act.row_of.iter().enumerate() {
            let inv = 1.0 / act.count[r];
            let e = &act.enc.y[p * s.embed..(p + 1) * s.embed];
            for (x, v) in act.body_x[r * w + s.own..(r + 1) * w].iter_mut().zip(e) {
                *x += v * inv;
            }
        }
        let bview = View::rows(&act.body_x, b.n, s.own + s.embed, s.own + s.embed);
        mlp::forward(pb, s.body(), bview, &mut act.body);
        let Some(hs) = s.hyper() else {
            act.y.clone_from(&act.body.y);
            return;
        };
        mlp::forward(ph, hs, View::rows(b.cap, b.n, s.cap, s.cap), &mut act.hyper);
        act.z.clear();
        act.z.extend(act.body.y.iter().map(|v| v.max(0.0)));
        act.y.clear();
        act.y.resize(b.n * s.out, 0.0);
        let (h, o) = (s.hidden, s.out);
        for r in 0..b.n {
            let w = &act.hyper.y[r * hs.out..(r + 1) * hs.out];
            let z = &act.z[r * h..(r + 1) * h];
            for k in 0..o {
                let mut v = w[h * o + k];
                for (i, zi) in z.iter().enumerate() {
                    v += zi * w[i * o + k];
                }
                act.y[r * o + k] = v;
            }
        }
    }

    /// Gradient of the parameters (same layout) from the output gradient `dy` [n × out],
    /// after [`SetNet::forward`] on the same batch filled `act`.
    pub fn backward(&self, b: SetBatch, act: &mut SetActivations, dy: &[f32]) -> Vec<f32> {
        let s = self.shape;
        let o = s.offsets();
        let (pe, pb, ph) = self.parts();
        let mut grad = vec![0f32; s.len()];
        let (ge, rest) = grad.split_at_mut(o[1]);
        let (gb, gh) = rest.split_at_mut(o[2] - o[1]);
        let body_dy = match s.hyper() {
            None => dy.to_vec(),
            Some(hs) => {
                let (dz, dw) = hyper_output_grads(s, &act.hyper.y, &act.z, dy, b.n);
                let cap = View::rows(b.cap, b.n, s.cap, s.cap);
                let want = BackwardWants {
                    grad: Some(gh),
                    input: None,
                };
                mlp::backward(ph, hs, cap, &mut act.hyper, &dw, want);
                dz
            }
        };
        let w = s.own + s.embed;
        let mut dpool = vec![0f32; b.n * s.embed];
        let want = BackwardWants {
            grad: Some(gb),
            input: Some((&mut dpool, (s.own, s.embed))),
        };
        let bview = View::rows(&act.body_x, b.n, w, w);
        mlp::backward(pb, s.body(), bview, &mut act.body, &body_dy, want);
        let m = act.row_of.len();
        let mut de = vec![0f32; m * s.embed];
        for (p, &r) in act.row_of.iter().enumerate() {
            let inv = 1.0 / act.count[r];
            let g = &dpool[r * s.embed..(r + 1) * s.embed];
            for (x, g) in de[p * s.embed..(p + 1) * s.embed].iter_mut().zip(g) {
                *x = g * inv;
            }
        }
        let mview = View::rows(&act.compact, m, s.member, s.member);
        let want = BackwardWants {
            grad: Some(ge),
            input: None,
        };
        mlp::backward(pe, s.encoder(), mview, &mut act.enc, &de, want);
        grad
    }
}

/// Gather `b`'s present teammates' rows (width `member`) into `act`.
fn gather_present(b: SetBatch, member: usize, act: &mut SetActivations) {
    act.compact.clear();
    act.row_of.clear();
    act.count.clear();
    for r in 0..b.n {
        let mut c = 0.0;
        for j in 0..b.slots {
            if b.mask[r * b.slots + j] > 0.0 {
                let at = (r * b.slots + j) * member;
                act.compact.extend_from_slice(&b.members[at..at + member]);
                act.row_of.push(r);
                c += 1.0;
            }
        }
        act.count.push(c);
    }
}

/// Under the hypernetwork head y = z·W + b per row: the gradient of the body's output
/// (through the ReLU that made z) and of the hypernetwork's output (W row-major, then b).
fn hyper_output_grads(
    s: SetShape,
    w_all: &[f32],
    z_all: &[f32],
    dy: &[f32],
    n: usize,
) -> (Vec<f32>, Vec<f32>) {
    let (h, o) = (s.hidden, s.out);
    let width = h * o + o;
    let mut dz = vec![0f32; n * h];
    let mut dw = vec![0f32; n * width];
    for r in 0..n {
        let w = &w_all[r * width..(r + 1) * width];
        let z = &z_all[r * h..(r + 1) * h];
        let g = &dy[r * o..(r + 1) * o];
        for i in 0..h {
            let mut acc = 0.0;
            for k in 0..o {
                acc += w[i * o + k] * g[k];
                dw[r * width + i * o + k] = z[i] * g[k];
            }
            // z = ReLU(body output): no gradient where it was cut.
            dz[r * h + i] = if z[i] > 0.0 { acc } else { 0.0 };
        }
        dw[r * width + h * o..(r + 1) * width].copy_from_slice(g);
    }
    (dz, dw)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn shape(head: Head) -> SetShape {
        SetShape {
            own: 5,
            member: 4,
            cap: 3,
            embed: 6,
            hidden: 8,
            out: 2,
            head,
        }
    }

    struct Data {
        own: Vec<f32>,
        members: Vec<f32>,
        mask: Vec<f32>,
        cap: Vec<f32>,
    }

    /// Three rows with 3 slots: teammates present 2, 0 and 3.
    fn data(s: SetShape, rng: &mut ChaCha8Rng) -> Data {
        let mut v = |k: usize| (0..k).map(|_| rng.random_range(-1.0..1.0)).collect();
        Data {
            own: v(3 * s.own),
            members: v(9 * s.member),
            mask: vec![1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0],
            cap: v(3 * s.cap),
        }
    }

    fn batch(d: &Data) -> SetBatch<'_> {
        SetBatch {
            n: 3,
            slots: 3,
            own: &d.own,
            members: &d.members,
            mask: &d.mask,
            cap: &d.cap,
        }
    }

    fn out(net: &SetNet, d: &Data) -> Vec<f32> {
        let mut act = SetActivations::default();
        net.forward(batch(d), &mut act);
        act.y
    }

    #[test]
    fn the_output_is_the_same_for_a_permuted_team_and_ignores_empty_slots() {
        for head in [Head::Concat, Head::Hyper] {
            let s = shape(head);
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let net = SetNet::new(s, 1.0, &mut rng);
            let d = data(s, &mut rng);
            let y = out(&net, &d);
            // Row 2's teammates in the order 2, 0, 1; row 0's empty slot filled with junk.
            let mut p = Data {
                members: d.members.clone(),
                own: d.own.clone(),
                mask: d.mask.clone(),
                cap: d.cap.clone(),
            };
            let m = s.member;
            for (to, from) in [(6, 8), (7, 6), (8, 7)] {
                p.members[to * m..(to + 1) * m]
                    .copy_from_slice(&d.members[from * m..(from + 1) * m]);
            }
            p.members[2 * m..3 * m].fill(9.0);
            let yp = out(&net, &p);
            for (a, b) in y.iter().zip(&yp) {
                assert!((a - b).abs() < 1e-6, "{head:?}: {a} vs {b}");
            }
            // A different teammate does change row 0's output.
            p.members[0] += 1.0;
            assert!((out(&net, &p)[0] - y[0]).abs() > 1e-6, "{head:?}");
        }
    }

    /// The backward pass equals central differences of a scalar loss Σ y·c.
    #[test]
    fn the_gradient_matches_finite_differences() {
        for head in [Head::Concat, Head::Hyper] {
            let s = shape(head);
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let mut net = SetNet::new(s, 1.0, &mut rng);
            let d = data(s, &mut rng);
            let c: Vec<f32> = (0..3 * s.out).map(|k| 0.5 - 0.3 * k as f32).collect();
            let loss = |net: &SetNet| -> f64 {
                let y = out(net, &d);
                y.iter().zip(&c).map(|(a, b)| f64::from(a * b)).sum()
            };
            let mut act = SetActivations::default();
            net.forward(batch(&d), &mut act);
            let g = net.backward(batch(&d), &mut act, &c);
            let eps = 1e-3f32;
            let mut checked = 0;
            for k in (0..s.len()).step_by(7) {
                let x = net.params[k];
                net.params[k] = x + eps;
                let up = loss(&net);
                net.params[k] = x - eps;
                let down = loss(&net);
                net.params[k] = x;
                let fd = (up - down) / (2.0 * f64::from(eps));
                let tol = 2e-3 * (1.0 + fd.abs());
                assert!(
                    (fd - f64::from(g[k])).abs() < tol,
                    "{head:?} param {k}: {fd} vs {}",
                    g[k]
                );
                checked += usize::from(g[k] != 0.0);
            }
            assert!(
                checked > 20,
                "{head:?}: only {checked} non-zero gradients checked"
            );
        }
    }

    /// The hypernetwork head's forward pass written with candle's tensors (f64) on the
    /// same parameters, and its gradient by autograd, against the hand-written backward.
    #[cfg(feature = "candle-ref")]
    #[test]
    fn the_hypernetwork_gradient_equals_candles_autograd() -> candle_core::Result<()> {
        use candle_core::{Device, Tensor, Var};
        let dev = Device::Cpu;
        let s = shape(Head::Hyper);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let net = SetNet::new(s, 1.0, &mut rng);
        let d = data(s, &mut rng);
        let c: Vec<f32> = (0..3 * s.out).map(|k| 0.7 - 0.2 * k as f32).collect();
        let mut act = SetActivations::default();
        net.forward(batch(&d), &mut act);
        let mine = net.backward(batch(&d), &mut act, &c);

        let f64s = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<f64>>();
        let theta = Var::from_tensor(&Tensor::from_vec(f64s(&net.params), s.len(), &dev)?)?;
        let o = s.offsets();
        // A perceptron of `shape` whose parameters start at `at` in θ.
        let mlp = |x: &Tensor, shape: MlpShape, at: usize| -> candle_core::Result<Tensor> {
            let off = shape.offsets();
            let (i, h, out) = (shape.inp, shape.hidden, shape.out);
            let p = |k: usize, len: usize| theta.as_tensor().narrow(0, at + off[k], len);
            let h1 = x
                .matmul(&p(0, i * h)?.reshape((i, h))?)?
                .broadcast_add(&p(1, h)?)?
                .relu()?;
            let h2 = h1
                .matmul(&p(2, h * h)?.reshape((h, h))?)?
                .broadcast_add(&p(3, h)?)?
                .relu()?;
            h2.matmul(&p(4, h * out)?.reshape((h, out))?)?
                .broadcast_add(&p(5, out)?)
        };
        // Present teammates: rows 0 (slots 0, 1) and 2 (slots 0, 1, 2); row 1 has none.
        let present = [(0usize, 0usize), (0, 1), (2, 0), (2, 1), (2, 2)];
        let mut xm = Vec::new();
        let mut pool = vec![0f64; 3 * present.len()];
        for (p, &(r, j)) in present.iter().enumerate() {
            let at = (r * 3 + j) * s.member;
            xm.extend(f64s(&d.members[at..at + s.member]));
            pool[r * present.len() + p] = if r == 0 { 0.5 } else { 1.0 / 3.0 };
        }
        let xm = Tensor::from_vec(xm, (present.len(), s.member), &dev)?;
        let e = mlp(&xm, s.encoder(), o[0])?;
        let pooled = Tensor::from_vec(pool, (3, present.len()), &dev)?.matmul(&e)?;
        let own = Tensor::from_vec(f64s(&d.own), (3, s.own), &dev)?;
        let z = mlp(&Tensor::cat(&[&own, &pooled], 1)?, s.body(), o[1])?.relu()?;
        let cap = Tensor::from_vec(f64s(&d.cap), (3, s.cap), &dev)?;
        let hy = mlp(&cap, s.hyper().unwrap(), o[2])?;
        let (h, out) = (s.hidden, s.out);
        let w = hy.narrow(1, 0, h * out)?.reshape((3, h, out))?;
        let b = hy.narrow(1, h * out, out)?;
        let y = z.unsqueeze(1)?.matmul(&w)?.squeeze(1)?.add(&b)?;
        for (a, b) in y.flatten_all()?.to_vec1::<f64>()?.iter().zip(&act.y) {
            assert!((a - f64::from(*b)).abs() < 1e-5, "output {a} vs {b}");
        }
        let ct = Tensor::from_vec(f64s(&c), (3, out), &dev)?;
        let grads = y.mul(&ct)?.sum_all()?.backward()?;
        let theirs = grads.get(theta.as_tensor()).unwrap().to_vec1::<f64>()?;
        let mut nonzero = 0;
        for (k, (m, t)) in mine.iter().zip(&theirs).enumerate() {
            let m = f64::from(*m);
            assert!(
                (m - t).abs() < 1e-4 * (1.0 + t.abs()),
                "param {k}: {m} vs {t}"
            );
            nonzero += usize::from(*t != 0.0);
        }
        assert!(
            nonzero > s.len() / 4,
            "{nonzero} of {} gradients non-zero",
            s.len()
        );
        Ok(())
    }
}
