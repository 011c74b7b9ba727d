//! The Q-network: a compiled layer list with reused workspaces, its flat parameters and
//! gradient, and the DQN learning step built from the pieces.
//!
//! ## Execution plan
//! Spatial layers (before `Flatten`) run per image on row-major `C×H×W` tensors. The batch is
//! cut into [`GRAD_GROUPS`] fixed contiguous groups of images that run in parallel; within one
//! image each convolution's GEMM is split into two fixed column parts that also run in
//! parallel (so a single observation uses both cores). Dense layers (after `Flatten`) run on
//! the whole batch as one GEMM each. A ReLU right after a convolution or linear layer is fused
//! into that layer, and a max pooling right after a convolution is fused with it (the full-size
//! convolution output never leaves a per-group scratch; the backward pass routes the gradient
//! through the recorded window maxima).
//!
//! ## Determinism
//! Every output element is computed by one task in an order that does not depend on the
//! scheduling. Weight gradients of the spatial layers are accumulated per group (images in
//! batch order) and the group partials are summed in group order. The partition depends on the
//! batch size only, never on the thread count, so results are bit-identical with 1 or 2 threads.

use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use rayon::prelude::*;

use super::activation::{dueling_backward, dueling_forward, relu_backward, relu_forward};
use super::conv::{
    ConvGeom, FORWARD_PARTS, Split, conv_backward, conv_forward, dw_t_len, grow, scratch_len,
    weight_grad_from_t,
};
use super::ftz::FtzGuard;
use super::layout::{Arch, ArchError, Layer, ParamLayout};
use super::linear::{linear_backward, linear_forward};
use super::pool::{
    maxpool_backward, maxpool_backward_argmax, maxpool_forward, maxpool_forward_argmax,
    maxpool_forward_argmax_halves,
};

/// Fixed number of image groups of a batch (the unit of parallel work and of gradient
/// partials). Independent of the thread count by design.
pub const GRAD_GROUPS: usize = 8;

/// One step of the compiled plan.
#[derive(Clone, Copy, Debug)]
enum Op {
    Conv {
        g: ConvGeom,
        w_off: usize,
        b_off: usize,
        relu: bool,
    },
    Pool {
        c: usize,
        h: usize,
        w: usize,
    },
    Relu {
        len: usize,
    },
    Linear {
        fin: usize,
        fout: usize,
        w_off: usize,
        b_off: usize,
        relu: bool,
    },
    /// [`Layer::Dueling`]: `actions + 1` inputs to `actions` Q-values.
    Dueling {
        actions: usize,
    },
}

impl Op {
    /// Output length per image.
    fn out_len(&self) -> usize {
        match *self {
            Op::Conv { g, .. } => g.out_len(),
            Op::Pool { c, h, w } => c * (h / 2) * (w / 2),
            Op::Relu { len } => len,
            Op::Linear { fout, .. } => fout,
            Op::Dueling { actions } => actions,
        }
    }
}

/// Workspace of one image group: stored activations of its images and scratch.
#[derive(Default)]
struct Group {
    /// `acts[l]`: output of spatial op `l` for each image of the group, `cap × out_len`
    /// (empty for a convolution fused with the pooling after it, see [`fused_with_pool`]).
    acts: Vec<Vec<f32>>,
    /// `argmax[l]` for a pooling fused with the convolution before it: the window maxima
    /// (`0..4`) of each image, `cap × out_len`; empty otherwise.
    argmax: Vec<Vec<u8>>,
    /// Output of a fused convolution for the current image (consumed by its pooling at once).
    tmp: Vec<f32>,
    cap: usize,
    cols: [Vec<f32>; FORWARD_PARTS],
    col: Vec<f32>,
    dcol: Vec<f32>,
    da: Vec<f32>,
    db: Vec<f32>,
    /// Gradient partial of the spatial parameters (the prefix of the flat buffer).
    partial: Vec<f32>,
    /// `dwt[l]`: the weight gradient of convolution `l` over the group's images so far, in
    /// [`conv_backward`]'s transposed, padded form; copied into `partial` after the group's
    /// last image (empty for other ops).
    dwt: Vec<Vec<f32>>,
}

/// The compiled network with its workspaces; parameters are passed in (see [`QNet`]).
pub struct Engine {
    spatial: Vec<Op>,
    dense: Vec<Op>,
    in_len: usize,
    flat_len: usize,
    num_out: usize,
    /// Parameters of the spatial ops occupy `[0, spatial_params)` of the flat buffer.
    spatial_params: usize,
    groups: Vec<Group>,
    flat: Vec<f32>,
    dflat: Vec<f32>,
    dense_acts: Vec<Vec<f32>>,
    dd_a: Vec<f32>,
    dd_b: Vec<f32>,
    cap: usize,
}

/// Whether spatial op `l` is a convolution directly followed by a max pooling. Such a pair runs
/// as one step: the convolution output (with its fused ReLU) goes to a per-group scratch that is
/// still in cache when the pooling reads it, and only the pooled output and the window maxima
/// (one byte per output) are kept for the backward pass, which routes the gradient through
/// the recorded maxima and the ReLU mask (`pooled > 0`) without reading the full-size map.
fn fused_with_pool(ops: &[Op], l: usize) -> bool {
    matches!(ops[l], Op::Conv { .. }) && matches!(ops.get(l + 1), Some(Op::Pool { .. }))
}

fn group_range(g: usize, n: usize) -> (usize, usize) {
    (g * n / GRAD_GROUPS, (g + 1) * n / GRAD_GROUPS)
}

impl Engine {
    /// Compiles `arch` (validated) into a plan.
    pub fn new(arch: &Arch) -> Result<Self, ArchError> {
        let shapes = arch.validate()?;
        let layout = arch.layout()?;
        let mut params = layout.entries.iter();
        let (mut spatial, mut dense) = (Vec::new(), Vec::new());
        let mut flat_seen = false;
        let mut spatial_params = 0;
        let mut i = 0;
        while i < arch.layers.len() {
            let in_shape = if i == 0 { arch.input } else { shapes[i - 1] };
            let fused_relu = matches!(arch.layers.get(i + 1), Some(Layer::Relu));
            let [c, h, w] = in_shape;
            let op = match arch.layers[i] {
                Layer::Conv2d {
                    out_channels,
                    kernel,
                    stride,
                    padding,
                } => {
                    let (wt, b) = (params.next().unwrap(), params.next().unwrap());
                    spatial_params = b.offset + b.len;
                    Some(Op::Conv {
                        g: ConvGeom::new(c, h, w, out_channels, kernel, stride, padding),
                        w_off: wt.offset,
                        b_off: b.offset,
                        relu: fused_relu,
                    })
                }
                Layer::Linear { out_features } => {
                    let (wt, b) = (params.next().unwrap(), params.next().unwrap());
                    Some(Op::Linear {
                        fin: c,
                        fout: out_features,
                        w_off: wt.offset,
                        b_off: b.offset,
                        relu: fused_relu,
                    })
                }
                Layer::Relu => Some(Op::Relu { len: c * h * w }),
                Layer::Dueling => Some(Op::Dueling { actions: c - 1 }),
                Layer::MaxPool2d => Some(Op::Pool { c, h, w }),
                Layer::Flatten => {
                    flat_seen = true;
                    None
                }
            };
            let skip_relu = matches!(
                op,
                Some(Op::Conv { relu: true, .. } | Op::Linear { relu: true, .. })
            );
            if let Some(op) = op {
                if flat_seen {
                    dense.push(op)
                } else {
                    spatial.push(op)
                }
            }
            i += if skip_relu { 2 } else { 1 };
        }
        let flat_len = spatial
            .last()
            .map(|o| o.out_len())
            .unwrap_or(arch.input_len());
        let num_out = arch.num_outputs()?;
        let mut groups: Vec<Group> = (0..GRAD_GROUPS).map(|_| Group::default()).collect();
        let max_act = spatial
            .iter()
            .map(|o| o.out_len())
            .chain([arch.input_len()])
            .max()
            .unwrap_or(0);
        let tmp_len = (0..spatial.len())
            .filter(|&l| fused_with_pool(&spatial, l))
            .map(|l| spatial[l].out_len())
            .max()
            .unwrap_or(0);
        for grp in &mut groups {
            grp.acts = vec![Vec::new(); spatial.len()];
            grp.argmax = vec![Vec::new(); spatial.len()];
            grp.dwt = spatial
                .iter()
                .map(|op| match op {
                    Op::Conv { g, .. } => vec![0.0; dw_t_len(g)],
                    _ => Vec::new(),
                })
                .collect();
            grow(&mut grp.tmp, tmp_len);
            for op in &spatial {
                if let Op::Conv { g, .. } = op {
                    let (part, full) = scratch_len(g);
                    for c in &mut grp.cols {
                        grow(c, part);
                    }
                    grow(&mut grp.col, full);
                    grow(&mut grp.dcol, full);
                }
            }
            grow(&mut grp.da, max_act);
            grow(&mut grp.db, max_act);
            grow(&mut grp.partial, spatial_params);
        }
        Ok(Engine {
            dense_acts: vec![Vec::new(); dense.len()],
            spatial,
            dense,
            in_len: arch.input_len(),
            flat_len,
            num_out,
            spatial_params,
            groups,
            flat: Vec::new(),
            dflat: Vec::new(),
            dd_a: Vec::new(),
            dd_b: Vec::new(),
            cap: 0,
        })
    }

    /// Makes room for batches of `n` (allocates only when `n` exceeds every earlier batch).
    fn reserve(&mut self, n: usize) {
        if n <= self.cap {
            return;
        }
        self.cap = n;
        let per_group = n.div_ceil(GRAD_GROUPS);
        for grp in &mut self.groups {
            if grp.cap < per_group {
                grp.cap = per_group;
                for (l, op) in self.spatial.iter().enumerate() {
                    if fused_with_pool(&self.spatial, l) {
                        continue;
                    }
                    grow(&mut grp.acts[l], per_group * op.out_len());
                    if l > 0 && fused_with_pool(&self.spatial, l - 1) {
                        let a = &mut grp.argmax[l];
                        if a.len() < per_group * op.out_len() {
                            a.resize(per_group * op.out_len(), 0);
                        }
                    }
                }
            }
        }
        grow(&mut self.flat, n * self.flat_len);
        grow(&mut self.dflat, n * self.flat_len);
        let max_dense = self
            .dense
            .iter()
            .map(|o| o.out_len())
            .chain([self.flat_len])
            .max()
            .unwrap_or(0);
        for (a, op) in self.dense_acts.iter_mut().zip(&self.dense) {
            grow(a, n * op.out_len());
        }
        grow(&mut self.dd_a, n * max_dense);
        grow(&mut self.dd_b, n * max_dense);
    }

    /// Number of outputs per input.
    pub fn num_outputs(&self) -> usize {
        self.num_out
    }

    /// Forward pass of `n` inputs (`input`: `n × C×H×W`, row-major) with `params`; returns the
    /// outputs `[n, num_outputs]`. Activations are kept for [`Engine::backward`].
    ///
    /// The whole pass runs inside one `rayon::scope`, so a caller outside the pool enters it
    /// once, not once per parallel layer.
    pub fn forward(&mut self, params: &[f32], input: &[f32], n: usize) -> &[f32] {
        assert!(n > 0, "empty batch");
        assert!(
            input.len() >= n * self.in_len,
            "input shorter than n × input_len"
        );
        self.reserve(n);
        rayon::scope(|_| self.forward_in_pool(params, input, n));
        &self.dense_acts[self.dense.len() - 1][..n * self.num_out]
    }

    /// The body of [`Engine::forward`], on a thread of the pool.
    fn forward_in_pool(&mut self, params: &[f32], input: &[f32], n: usize) {
        let _ftz = FtzGuard::new();
        let (spatial, in_len, flat_len) = (&self.spatial, self.in_len, self.flat_len);

        // Spatial layers: per image, groups in parallel.
        if spatial.is_empty() {
            self.flat[..n * flat_len].copy_from_slice(&input[..n * flat_len]);
        } else {
            self.groups
                .par_iter_mut()
                .enumerate()
                .for_each(|(gi, grp)| {
                    let _ftz = FtzGuard::new();
                    let (i0, i1) = group_range(gi, n);
                    for (slot, i) in (i0..i1).enumerate() {
                        let x = &input[i * in_len..(i + 1) * in_len];
                        spatial_forward(spatial, params, x, slot, grp, n == 1);
                    }
                });
            let last = spatial.len() - 1;
            for gi in 0..GRAD_GROUPS {
                let (i0, i1) = group_range(gi, n);
                let src = &self.groups[gi].acts[last][..(i1 - i0) * flat_len];
                self.flat[i0 * flat_len..i1 * flat_len].copy_from_slice(src);
            }
        }

        // Dense layers: whole batch.
        for j in 0..self.dense.len() {
            let (before, rest) = self.dense_acts.split_at_mut(j);
            let x = if j == 0 {
                &self.flat[..]
            } else {
                &before[j - 1][..]
            };
            let y = &mut rest[0];
            match self.dense[j] {
                Op::Linear {
                    fin,
                    fout,
                    w_off,
                    b_off,
                    relu,
                } => linear_forward(
                    x,
                    &params[w_off..w_off + fin * fout],
                    &params[b_off..b_off + fout],
                    n,
                    fin,
                    fout,
                    y,
                    relu,
                ),
                Op::Relu { len } => relu_forward(&x[..n * len], &mut y[..n * len]),
                Op::Dueling { actions } => dueling_forward(x, n, actions, y),
                _ => unreachable!("spatial op after flatten"),
            }
        }
    }

    /// Backward pass after [`Engine::forward`] on the same `params`, `input` and `n`.
    /// `dout` is the gradient with respect to the outputs (`[n, num_outputs]`); parameter
    /// gradients are **added** to `grad` (zero it first for a fresh gradient). Inside one
    /// `rayon::scope`, as the forward.
    pub fn backward(
        &mut self,
        params: &[f32],
        input: &[f32],
        n: usize,
        dout: &[f32],
        grad: &mut [f32],
    ) {
        assert!(n <= self.cap && dout.len() >= n * self.num_out && grad.len() >= params.len());
        rayon::scope(|_| self.backward_in_pool(params, input, n, dout, grad));
    }

    /// The body of [`Engine::backward`], on a thread of the pool.
    fn backward_in_pool(
        &mut self,
        params: &[f32],
        input: &[f32],
        n: usize,
        dout: &[f32],
        grad: &mut [f32],
    ) {
        let _ftz = FtzGuard::new();
        let flat_len = self.flat_len;

        // Dense layers, last to first; the gradient ends in `dflat` ([n, flat_len]).
        self.dd_a[..n * self.num_out].copy_from_slice(&dout[..n * self.num_out]);
        for j in (0..self.dense.len()).rev() {
            let x = if j == 0 {
                &self.flat[..]
            } else {
                &self.dense_acts[j - 1][..]
            };
            let y = &self.dense_acts[j][..];
            let dx: &mut [f32] = if j == 0 {
                &mut self.dflat
            } else {
                &mut self.dd_b
            };
            let need_dx = j > 0 || !self.spatial.is_empty();
            match self.dense[j] {
                Op::Linear {
                    fin,
                    fout,
                    w_off,
                    b_off,
                    relu,
                } => {
                    let (gw, gb) = grad.split_at_mut(b_off);
                    linear_backward(
                        x,
                        &params[w_off..w_off + fin * fout],
                        n,
                        fin,
                        fout,
                        relu.then_some(&y[..n * fout]),
                        &mut self.dd_a,
                        &mut gw[w_off..w_off + fin * fout],
                        &mut gb[..fout],
                        need_dx.then_some(dx),
                    );
                }
                Op::Relu { len } => {
                    relu_backward(&y[..n * len], &self.dd_a[..n * len], &mut dx[..n * len])
                }
                Op::Dueling { actions } => dueling_backward(&self.dd_a, n, actions, dx),
                _ => unreachable!(),
            }
            if j > 0 {
                std::mem::swap(&mut self.dd_a, &mut self.dd_b);
            }
        }
        if self.spatial.is_empty() {
            return;
        }

        // Spatial layers: per image, groups in parallel, each into its own partial.
        let (spatial, in_len, sp) = (&self.spatial, self.in_len, self.spatial_params);
        let dflat = &self.dflat;
        self.groups
            .par_iter_mut()
            .enumerate()
            .for_each(|(gi, grp)| {
                let _ftz = FtzGuard::new();
                grp.partial[..sp].fill(0.0);
                for d in &mut grp.dwt {
                    d.fill(0.0);
                }
                let (i0, i1) = group_range(gi, n);
                for (slot, i) in (i0..i1).enumerate() {
                    let x = &input[i * in_len..(i + 1) * in_len];
                    grp.da[..flat_len].copy_from_slice(&dflat[i * flat_len..(i + 1) * flat_len]);
                    spatial_backward(spatial, params, x, slot, grp);
                }
                for (op, dwt) in spatial.iter().zip(&grp.dwt) {
                    if let Op::Conv { g, w_off, .. } = *op {
                        weight_grad_from_t(dwt, &g, &mut grp.partial[w_off..]);
                    }
                }
            });

        // Fixed-order reduction of the group partials: grad[k] += p0[k] + p1[k] + p2[k] + p3[k].
        const CHUNK: usize = 4096;
        let groups = &self.groups;
        grad[..sp]
            .par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(c, out)| {
                let _ftz = FtzGuard::new();
                let base = c * CHUNK;
                for (k, o) in out.iter_mut().enumerate() {
                    let mut s = groups[0].partial[base + k];
                    for grp in &groups[1..] {
                        s += grp.partial[base + k];
                    }
                    *o += s;
                }
            });
    }
}

/// Forward through the spatial ops for one image stored in `slot` of `grp`. With `alone` (a
/// batch of one image, so no other group's work for the second core), a fused pooling runs its
/// channels in two halves ([`maxpool_forward_argmax_halves`]), as the convolutions run their
/// columns; else each convolution runs as one part where that wastes less ([`Split::Whole`]).
fn spatial_forward(
    ops: &[Op],
    params: &[f32],
    x: &[f32],
    slot: usize,
    grp: &mut Group,
    alone: bool,
) {
    let split = if alone { Split::Parts } else { Split::Whole };
    let mut l = 0;
    while l < ops.len() {
        let (before, rest) = grp.acts.split_at_mut(l);
        // The op before `l` is never a fused convolution (it is consumed with its pooling).
        let input = if l == 0 {
            x
        } else {
            let len = ops[l - 1].out_len();
            &before[l - 1][slot * len..(slot + 1) * len]
        };
        if fused_with_pool(ops, l) {
            let (
                Op::Conv {
                    g,
                    w_off,
                    b_off,
                    relu,
                },
                Op::Pool { c, h, w },
            ) = (ops[l], ops[l + 1])
            else {
                unreachable!("fused_with_pool checked the pair")
            };
            conv_forward(
                input,
                &params[w_off..w_off + g.cout * g.kdim()],
                &params[b_off..b_off + g.cout],
                &g,
                &mut grp.cols,
                &mut grp.tmp,
                relu,
                split,
            );
            let len = ops[l + 1].out_len();
            let out = &mut rest[1][slot * len..(slot + 1) * len];
            let idx = &mut grp.argmax[l + 1][slot * len..(slot + 1) * len];
            if alone {
                maxpool_forward_argmax_halves(&grp.tmp, c, h, w, out, idx);
            } else {
                maxpool_forward_argmax(&grp.tmp, c, h, w, out, idx);
            }
            l += 2;
            continue;
        }
        let len = ops[l].out_len();
        let out = &mut rest[0][slot * len..(slot + 1) * len];
        match ops[l] {
            Op::Conv {
                g,
                w_off,
                b_off,
                relu,
            } => conv_forward(
                input,
                &params[w_off..w_off + g.cout * g.kdim()],
                &params[b_off..b_off + g.cout],
                &g,
                &mut grp.cols,
                out,
                relu,
                split,
            ),
            Op::Pool { c, h, w } => maxpool_forward(input, c, h, w, out),
            Op::Relu { .. } => relu_forward(input, out),
            Op::Linear { .. } | Op::Dueling { .. } => unreachable!("dense op before flatten"),
        }
        l += 1;
    }
}

/// Backward through the spatial ops for one image in `slot`; the output gradient is in
/// `grp.da`; parameter gradients go to `grp.partial`.
fn spatial_backward(ops: &[Op], params: &[f32], x: &[f32], slot: usize, grp: &mut Group) {
    let mut l = ops.len();
    while l > 0 {
        l -= 1;
        let op = ops[l];
        if l > 0 && fused_with_pool(ops, l - 1) {
            // Pooling `l` with its convolution `l − 1`: unpool through the recorded maxima
            // (and the ReLU mask) into `db`, then the convolution's backward writes its input
            // gradient into `da`, ready for op `l − 2`.
            let cl = l - 1;
            let (
                Op::Pool { c, h, w },
                Op::Conv {
                    g,
                    w_off,
                    b_off,
                    relu,
                },
            ) = (op, ops[cl])
            else {
                unreachable!("fused_with_pool checked the pair")
            };
            let plen = op.out_len();
            let pooled = &grp.acts[l][slot * plen..(slot + 1) * plen];
            let idx = &grp.argmax[l][slot * plen..(slot + 1) * plen];
            maxpool_backward_argmax(idx, c, h, w, &grp.da, relu.then_some(pooled), &mut grp.db);
            let input = if cl == 0 {
                x
            } else {
                let len = ops[cl - 1].out_len();
                &grp.acts[cl - 1][slot * len..(slot + 1) * len]
            };
            conv_backward(
                input,
                &params[w_off..w_off + g.cout * g.kdim()],
                &g,
                None,
                &mut grp.db,
                &mut grp.col,
                &mut grp.dcol,
                &mut grp.dwt[cl],
                &mut grp.partial[b_off..b_off + g.cout],
                (cl > 0).then_some(&mut grp.da[..]),
            );
            l = cl;
            continue;
        }
        let input = if l == 0 {
            x
        } else {
            let len = ops[l - 1].out_len();
            &grp.acts[l - 1][slot * len..(slot + 1) * len]
        };
        let len = op.out_len();
        let out = &grp.acts[l][slot * len..(slot + 1) * len];
        match op {
            Op::Conv {
                g,
                w_off,
                b_off,
                relu,
            } => {
                conv_backward(
                    input,
                    &params[w_off..w_off + g.cout * g.kdim()],
                    &g,
                    relu.then_some(out),
                    &mut grp.da,
                    &mut grp.col,
                    &mut grp.dcol,
                    &mut grp.dwt[l],
                    &mut grp.partial[b_off..b_off + g.cout],
                    (l > 0).then_some(&mut grp.db[..]),
                );
            }
            Op::Pool { c, h, w } => maxpool_backward(input, c, h, w, &grp.da, &mut grp.db),
            Op::Relu { len } => relu_backward(out, &grp.da[..len], &mut grp.db[..len]),
            Op::Linear { .. } | Op::Dueling { .. } => unreachable!(),
        }
        std::mem::swap(&mut grp.da, &mut grp.db);
    }
}

/// PyTorch's default initialisation of `nn.Conv2d` and `nn.Linear`: every weight and bias
/// uniform in `±1/√fan_in`, drawn in layout order from `Pcg64::seed_from_u64(seed)`
/// (24-bit uniforms `u ∈ [0, 1)`, value `b·(2u − 1)`).
pub fn init_params(layout: &ParamLayout, seed: u64) -> Vec<f32> {
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut params = vec![0.0f32; layout.len];
    for e in &layout.entries {
        let bound = 1.0 / (e.fan_in as f32).sqrt();
        for p in &mut params[e.offset..e.offset + e.len] {
            let u = (rng.next_u32() >> 8) as f32 * (1.0 / (1u32 << 24) as f32);
            *p = bound * (2.0 * u - 1.0);
        }
    }
    params
}

/// A Q-network: architecture, compiled engine with workspaces, flat parameters and gradient.
pub struct QNet {
    arch: Arch,
    layout: ParamLayout,
    engine: Engine,
    params: Vec<f32>,
    grad: Vec<f32>,
}

impl QNet {
    /// A network with PyTorch-default initial parameters from `seed` ([`init_params`]).
    pub fn new(arch: &Arch, seed: u64) -> Result<Self, ArchError> {
        let layout = arch.layout()?;
        let params = init_params(&layout, seed);
        Self::with_params(arch, params)
    }

    /// A network with the given flat parameters (length must match the layout).
    pub fn with_params(arch: &Arch, params: Vec<f32>) -> Result<Self, ArchError> {
        let layout = arch.layout()?;
        if params.len() != layout.len {
            return Err(ArchError::Structure(format!(
                "{} parameters given, the architecture has {}",
                params.len(),
                layout.len
            )));
        }
        Ok(QNet {
            engine: Engine::new(arch)?,
            arch: arch.clone(),
            grad: vec![0.0; layout.len],
            layout,
            params,
        })
    }

    pub fn arch(&self) -> &Arch {
        &self.arch
    }
    pub fn layout(&self) -> &ParamLayout {
        &self.layout
    }
    /// Number of Q-values per observation.
    pub fn num_actions(&self) -> usize {
        self.engine.num_outputs()
    }
    /// Values per observation (`C·H·W`).
    pub fn input_len(&self) -> usize {
        self.engine.in_len
    }
    /// The flat parameters ([`QNet::layout`] names them).
    pub fn params(&self) -> &[f32] {
        &self.params
    }
    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }
    /// The flat gradient (same layout as the parameters).
    pub fn grad(&self) -> &[f32] {
        &self.grad
    }
    pub fn grad_mut(&mut self) -> &mut [f32] {
        &mut self.grad
    }
    /// Sets the gradient to zero.
    pub fn zero_grad(&mut self) {
        self.grad.fill(0.0);
    }
    /// Parameters and gradient together (e.g. for an optimizer step).
    pub fn params_and_grad(&mut self) -> (&mut [f32], &[f32]) {
        (&mut self.params, &self.grad)
    }

    /// Q-values `[n, num_actions]` of `n` observations (`input`: `n × 3×128×128` row-major, in
    /// `[0, 1]`). Does not allocate after the first call with this `n` or a larger one.
    pub fn forward(&mut self, input: &[f32], n: usize) -> &[f32] {
        self.engine.forward(&self.params, input, n)
    }

    /// Like [`QNet::forward`] but with other parameters of the same layout (e.g. to evaluate
    /// target parameters on this network's workspaces). Do not call [`QNet::backward`] after it.
    pub fn forward_with(&mut self, params: &[f32], input: &[f32], n: usize) -> &[f32] {
        assert_eq!(params.len(), self.layout.len);
        self.engine.forward(params, input, n)
    }

    /// Backward pass after [`QNet::forward`] on the same `input` and `n`: adds the parameter
    /// gradient of `Σ dq · Q` to [`QNet::grad`] (call [`QNet::zero_grad`] first).
    pub fn backward(&mut self, input: &[f32], n: usize, dq: &[f32]) {
        self.engine
            .backward(&self.params, input, n, dq, &mut self.grad);
    }
}
