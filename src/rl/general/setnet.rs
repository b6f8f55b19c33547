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
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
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
    fn encoder(&self) -> MlpShape {
        MlpShape {
            inp: self.member,
            hidden: self.hidden,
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

    /// Forward pass on `b`; the output is `act.y` [n × out].
    pub fn forward(&self, b: SetBatch, act: &mut SetActivations) {
        let s = self.shape;
        let (pe, pb, ph) = self.parts();
        let rows = b.n * b.slots;
        let mview = View::rows(b.members, rows, s.member, s.member);
        mlp::forward(pe, s.encoder(), mview, &mut act.enc);
        act.body_x.clear();
        for r in 0..b.n {
            act.body_x.extend_from_slice(&b.own[r * s.own..(r + 1) * s.own]);
            let at = act.body_x.len();
            act.body_x.resize(at + s.embed, 0.0);
            let mask = &b.mask[r * b.slots..(r + 1) * b.slots];
            let count: f32 = mask.iter().sum();
            if count > 0.0 {
                for (j, &m) in mask.iter().enumerate() {
                    let e = &act.enc.y[(r * b.slots + j) * s.embed..][..s.embed];
                    for (p, v) in act.body_x[at..].iter_mut().zip(e) {
                        *p += m * v / count;
                    }
                }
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
        let mut de = vec![0f32; b.n * b.slots * s.embed];
        for r in 0..b.n {
            let mask = &b.mask[r * b.slots..(r + 1) * b.slots];
            let count: f32 = mask.iter().sum();
            for (j, &m) in mask.iter().enumerate() {
                if m > 0.0 {
                    let d = &mut de[(r * b.slots + j) * s.embed..][..s.embed];
                    for (x, g) in d.iter_mut().zip(&dpool[r * s.embed..(r + 1) * s.embed]) {
                        *x = m * g / count;
                    }
                }
            }
        }
        let rows = b.n * b.slots;
        let mview = View::rows(b.members, rows, s.member, s.member);
        let want = BackwardWants {
            grad: Some(ge),
            input: None,
        };
        mlp::backward(pe, s.encoder(), mview, &mut act.enc, &de, want);
        grad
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
                p.members[to * m..(to + 1) * m].copy_from_slice(&d.members[from * m..(from + 1) * m]);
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
                assert!((fd - f64::from(g[k])).abs() < tol, "{head:?} param {k}: {fd} vs {}", g[k]);
                checked += usize::from(g[k] != 0.0);
            }
            assert!(checked > 20, "{head:?}: only {checked} non-zero gradients checked");
        }
    }
}
