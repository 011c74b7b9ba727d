//! Naive reference kernels in f64, written for clarity, not speed: the optimised f32 kernels
//! are tested against them, and they are themselves checked against finite differences.
//!
//! Tensors are row-major; one image at a time (`C×H×W`), linear layers on one vector.

use super::layout::{Arch, ArchError, Layer};

/// Convolution geometry for the reference kernels.
#[derive(Clone, Copy, Debug)]
pub struct Conv {
    pub cin: usize,
    pub h: usize,
    pub w: usize,
    pub cout: usize,
    pub k: usize,
    pub stride: usize,
    pub pad: usize,
}

impl Conv {
    pub fn out_hw(&self) -> (usize, usize) {
        (
            (self.h + 2 * self.pad - self.k) / self.stride + 1,
            (self.w + 2 * self.pad - self.k) / self.stride + 1,
        )
    }

    /// Input pixel `(iy, ix)` read by output `(oy, ox)` at kernel tap `(ky, kx)`, if inside.
    fn tap(&self, oy: usize, ox: usize, ky: usize, kx: usize) -> Option<(usize, usize)> {
        let iy = (oy * self.stride + ky) as isize - self.pad as isize;
        let ix = (ox * self.stride + kx) as isize - self.pad as isize;
        (iy >= 0 && ix >= 0 && (iy as usize) < self.h && (ix as usize) < self.w)
            .then_some((iy as usize, ix as usize))
    }

    /// `y[co, oy, ox] = b[co] + Σ_{ci, ky, kx} w[co, ci, ky, kx] · x[ci, oy·s − p + ky, ox·s − p + kx]`.
    pub fn forward(&self, x: &[f64], w: &[f64], b: &[f64]) -> Vec<f64> {
        let (ho, wo) = self.out_hw();
        let k = self.k;
        let mut y = vec![0.0; self.cout * ho * wo];
        for co in 0..self.cout {
            for oy in 0..ho {
                for ox in 0..wo {
                    let mut s = b[co];
                    for ci in 0..self.cin {
                        for ky in 0..k {
                            for kx in 0..k {
                                if let Some((iy, ix)) = self.tap(oy, ox, ky, kx) {
                                    s += w[((co * self.cin + ci) * k + ky) * k + kx]
                                        * x[(ci * self.h + iy) * self.w + ix];
                                }
                            }
                        }
                    }
                    y[(co * ho + oy) * wo + ox] = s;
                }
            }
        }
        y
    }

    /// Gradients `(dx, dw, db)` of `Σ dy · y` with respect to `x`, `w`, `b`.
    pub fn backward(&self, x: &[f64], w: &[f64], dy: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let (ho, wo) = self.out_hw();
        let k = self.k;
        let mut dx = vec![0.0; x.len()];
        let mut dw = vec![0.0; w.len()];
        let mut db = vec![0.0; self.cout];
        for co in 0..self.cout {
            for oy in 0..ho {
                for ox in 0..wo {
                    let g = dy[(co * ho + oy) * wo + ox];
                    db[co] += g;
                    for ci in 0..self.cin {
                        for ky in 0..k {
                            for kx in 0..k {
                                if let Some((iy, ix)) = self.tap(oy, ox, ky, kx) {
                                    let wi = ((co * self.cin + ci) * k + ky) * k + kx;
                                    let xi = (ci * self.h + iy) * self.w + ix;
                                    dw[wi] += g * x[xi];
                                    dx[xi] += g * w[wi];
                                }
                            }
                        }
                    }
                }
            }
        }
        (dx, dw, db)
    }
}

/// 2×2 / stride-2 max pooling of `C×H×W` (first maximum wins).
pub fn maxpool_forward(x: &[f64], c: usize, h: usize, w: usize) -> Vec<f64> {
    let (ho, wo) = (h / 2, w / 2);
    let mut y = vec![0.0; c * ho * wo];
    for ch in 0..c {
        for oy in 0..ho {
            for ox in 0..wo {
                y[(ch * ho + oy) * wo + ox] = x[pool_argmax(x, ch, h, w, oy, ox)];
            }
        }
    }
    y
}

fn pool_argmax(x: &[f64], ch: usize, h: usize, w: usize, oy: usize, ox: usize) -> usize {
    let mut best = (ch * h + 2 * oy) * w + 2 * ox;
    for (dy, dx) in [(0, 1), (1, 0), (1, 1)] {
        let i = (ch * h + 2 * oy + dy) * w + 2 * ox + dx;
        if x[i] > x[best] {
            best = i;
        }
    }
    best
}

/// Gradient of `Σ dy · maxpool(x)` with respect to `x`.
pub fn maxpool_backward(x: &[f64], c: usize, h: usize, w: usize, dy: &[f64]) -> Vec<f64> {
    let (ho, wo) = (h / 2, w / 2);
    let mut dx = vec![0.0; x.len()];
    for ch in 0..c {
        for oy in 0..ho {
            for ox in 0..wo {
                dx[pool_argmax(x, ch, h, w, oy, ox)] += dy[(ch * ho + oy) * wo + ox];
            }
        }
    }
    dx
}

/// `max(x, 0)`.
pub fn relu_forward(x: &[f64]) -> Vec<f64> {
    x.iter().map(|v| v.max(0.0)).collect()
}

/// `dy · [x > 0]`.
pub fn relu_backward(x: &[f64], dy: &[f64]) -> Vec<f64> {
    x.iter()
        .zip(dy)
        .map(|(&x, &g)| if x > 0.0 { g } else { 0.0 })
        .collect()
}

/// `y = W x + b`, `W` `[fout, fin]`.
pub fn linear_forward(x: &[f64], w: &[f64], b: &[f64], fin: usize, fout: usize) -> Vec<f64> {
    (0..fout)
        .map(|o| b[o] + (0..fin).map(|i| w[o * fin + i] * x[i]).sum::<f64>())
        .collect()
}

/// Gradients `(dx, dw, db)` of `Σ dy · y`.
pub fn linear_backward(
    x: &[f64],
    w: &[f64],
    dy: &[f64],
    fin: usize,
    fout: usize,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut dx = vec![0.0; fin];
    let mut dw = vec![0.0; fin * fout];
    for o in 0..fout {
        for i in 0..fin {
            dw[o * fin + i] = dy[o] * x[i];
            dx[i] += dy[o] * w[o * fin + i];
        }
    }
    (dx, dw, dy.to_vec())
}

/// The dueling aggregation of one input `[v, a_1, …, a_n]`: `q_i = v + a_i − mean(a)`.
pub fn dueling_forward(x: &[f64]) -> Vec<f64> {
    let (v, a) = (x[0], &x[1..]);
    let mean = a.iter().sum::<f64>() / a.len() as f64;
    a.iter().map(|ai| v + ai - mean).collect()
}

/// The adjoint of [`dueling_forward`]: `[Σ dq, dq_1 − mean(dq), …]`.
pub fn dueling_backward(dq: &[f64]) -> Vec<f64> {
    let sum: f64 = dq.iter().sum();
    let mean = sum / dq.len() as f64;
    std::iter::once(sum)
        .chain(dq.iter().map(|d| d - mean))
        .collect()
}

/// Forward of one input through `arch` with flat f64 parameters (same layout as
/// [`Arch::layout`]); returns every layer's output (the last is the network output).
pub fn net_forward(arch: &Arch, params: &[f64], x: &[f64]) -> Result<Vec<Vec<f64>>, ArchError> {
    let shapes = arch.validate()?;
    let layout = arch.layout()?;
    let mut entries = layout.entries.iter();
    let mut acts: Vec<Vec<f64>> = Vec::with_capacity(arch.layers.len());
    for (i, layer) in arch.layers.iter().enumerate() {
        let [c, h, w] = if i == 0 { arch.input } else { shapes[i - 1] };
        let input = if i == 0 { x } else { &acts[i - 1][..] };
        let y = match *layer {
            Layer::Conv2d {
                out_channels,
                kernel,
                stride,
                padding,
            } => {
                let (we, be) = (entries.next().unwrap(), entries.next().unwrap());
                let conv = Conv {
                    cin: c,
                    h,
                    w,
                    cout: out_channels,
                    k: kernel,
                    stride,
                    pad: padding,
                };
                conv.forward(
                    input,
                    &params[we.offset..][..we.len],
                    &params[be.offset..][..be.len],
                )
            }
            Layer::Linear { out_features } => {
                let (we, be) = (entries.next().unwrap(), entries.next().unwrap());
                linear_forward(
                    input,
                    &params[we.offset..][..we.len],
                    &params[be.offset..][..be.len],
                    c,
                    out_features,
                )
            }
            Layer::Relu => relu_forward(input),
            Layer::MaxPool2d => maxpool_forward(input, c, h, w),
            Layer::Flatten => input.to_vec(),
            Layer::Dueling => dueling_forward(input),
        };
        acts.push(y);
    }
    Ok(acts)
}

/// Gradient of `Σ dout · net(x)` with respect to the flat parameters.
pub fn net_backward(
    arch: &Arch,
    params: &[f64],
    x: &[f64],
    dout: &[f64],
) -> Result<Vec<f64>, ArchError> {
    let shapes = arch.validate()?;
    let layout = arch.layout()?;
    let acts = net_forward(arch, params, x)?;
    // Parameter entries of each layer, by layer index.
    let mut entry_of = vec![None; arch.layers.len()];
    let mut e = 0;
    for (i, layer) in arch.layers.iter().enumerate() {
        if matches!(layer, Layer::Conv2d { .. } | Layer::Linear { .. }) {
            entry_of[i] = Some((&layout.entries[e], &layout.entries[e + 1]));
            e += 2;
        }
    }
    let mut grad = vec![0.0; layout.len];
    let mut dy = dout.to_vec();
    for i in (0..arch.layers.len()).rev() {
        let [c, h, w] = if i == 0 { arch.input } else { shapes[i - 1] };
        let input = if i == 0 { x } else { &acts[i - 1][..] };
        dy = match arch.layers[i] {
            Layer::Conv2d {
                out_channels,
                kernel,
                stride,
                padding,
            } => {
                let (we, be) = entry_of[i].unwrap();
                let conv = Conv {
                    cin: c,
                    h,
                    w,
                    cout: out_channels,
                    k: kernel,
                    stride,
                    pad: padding,
                };
                let (dx, dw, db) = conv.backward(input, &params[we.offset..][..we.len], &dy);
                grad[we.offset..][..we.len].copy_from_slice(&dw);
                grad[be.offset..][..be.len].copy_from_slice(&db);
                dx
            }
            Layer::Linear { out_features } => {
                let (we, be) = entry_of[i].unwrap();
                let (dx, dw, db) =
                    linear_backward(input, &params[we.offset..][..we.len], &dy, c, out_features);
                grad[we.offset..][..we.len].copy_from_slice(&dw);
                grad[be.offset..][..be.len].copy_from_slice(&db);
                dx
            }
            Layer::Relu => relu_backward(input, &dy),
            Layer::MaxPool2d => maxpool_backward(input, c, h, w, &dy),
            Layer::Flatten => dy,
            Layer::Dueling => dueling_backward(&dy),
        };
    }
    Ok(grad)
}
