//! The convolution layer every network of vpush is made of, defined once: its shape ([`ConvSpec`]), the candle
//! graph training differentiates ([`ConvSpec::forward`]), and the one direct kernel inference runs
//! ([`PackedConv::forward`]), packed from the same weights.
//!
//! The kernel works on feature maps stored `[row][col][channel]`, so one kernel row's input channels are
//! contiguous, and computes a block of [`LANES`] output channels of one output pixel in registers, reading the
//! weights in the order it uses them. Candle's CPU convolutions are several times slower on these small maps
//! (criterion medians: 1.06 ms against 0.32 ms for the VAE encoder on one 48 x 96 map).

use candle_core::Tensor;

use crate::LearnError;

/// Output channels computed together (two AVX registers); packed weights are padded to whole blocks.
pub const LANES: usize = 16;

/// The shape of one 2D convolution (square kernel, the same stride and zero padding along both axes).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConvSpec {
    /// Input channels.
    pub c_in: usize,
    /// Output channels.
    pub c_out: usize,
    /// Kernel side, pixels.
    pub kernel: usize,
    /// Stride, pixels.
    pub stride: usize,
    /// Zero padding on every side, pixels.
    pub padding: usize,
}

impl ConvSpec {
    /// A stack of layers of one kernel, stride and padding from `c_in` input channels through `channels`.
    pub fn stack(
        c_in: usize,
        channels: &[usize],
        kernel: usize,
        stride: usize,
        padding: usize,
    ) -> Vec<Self> {
        let mut c_in = c_in;
        channels
            .iter()
            .map(|&c_out| {
                let spec = Self {
                    c_in,
                    c_out,
                    kernel,
                    stride,
                    padding,
                };
                c_in = c_out;
                spec
            })
            .collect()
    }

    /// The output side of an input side.
    pub fn out_side(&self, side: usize) -> usize {
        (side + 2 * self.padding).saturating_sub(self.kernel) / self.stride.max(1) + 1
    }

    /// The training graph: `x` (batch, c_in, rows, cols) convolved with `weight` (c_out, c_in, k, k), plus
    /// `bias` (c_out).
    pub fn forward(
        &self,
        x: &Tensor,
        weight: &Tensor,
        bias: &Tensor,
    ) -> Result<Tensor, LearnError> {
        Ok(x.conv2d(weight, self.padding, self.stride, 1, 1)?
            .broadcast_add(&bias.reshape((1, (), 1, 1))?)?)
    }

    /// The layer packed for [`PackedConv::forward`] from candle's weight (c_out, c_in, k, k) and `bias`
    /// (c_out; the value every output starts from).
    pub fn pack(&self, weight: &Tensor, bias: &[f32]) -> Result<PackedConv, LearnError> {
        let w: Vec<f32> = weight.flatten_all()?.to_vec1()?;
        let taps = self.kernel * self.kernel;
        if w.len() != self.c_out * self.c_in * taps || bias.len() != self.c_out {
            return Err(LearnError::Data(format!(
                "a {0} x {0} convolution from {1} to {2} channels has {3} weights and {2} biases, not {4} and {5}",
                self.kernel,
                self.c_in,
                self.c_out,
                self.c_out * self.c_in * taps,
                w.len(),
                bias.len()
            )));
        }
        let blocks = self.c_out.div_ceil(LANES);
        let c_in = self.c_in;
        let mut weights = vec![0.0; blocks * taps * c_in * LANES];
        let mut start = vec![0.0; blocks * LANES];
        for o in 0..self.c_out {
            let (block, lane) = (o / LANES, o % LANES);
            start[o] = bias[o];
            for i in 0..c_in {
                for tap in 0..taps {
                    weights[((block * taps + tap) * c_in + i) * LANES + lane] =
                        w[(o * c_in + i) * taps + tap];
                }
            }
        }
        Ok(PackedConv {
            spec: *self,
            weights,
            start,
        })
    }
}

/// A convolution packed for the direct kernel.
#[derive(Clone, Debug)]
pub struct PackedConv {
    spec: ConvSpec,
    /// `[block][ky][kx][c_in][LANES]`, zero in the channels past `c_out`.
    weights: Vec<f32>,
    /// `[block][LANES]`: what each output starts from (the bias).
    start: Vec<f32>,
}

impl PackedConv {
    /// The shape.
    pub fn spec(&self) -> &ConvSpec {
        &self.spec
    }

    /// The output `[out_rows][out_cols][c_out]` of `x` (`[rows][cols][c_in]`), before any activation, with its
    /// size. Each output is its start value plus the products in the order kernel row, kernel column, input
    /// channel.
    #[inline(always)]
    pub fn forward(&self, x: &[f32], rows: usize, cols: usize) -> (Vec<f32>, usize, usize) {
        let ConvSpec {
            c_in,
            c_out,
            kernel,
            stride,
            padding,
        } = self.spec;
        // Zero padding on every side, so the taps need no bounds tests.
        let (pr, pc) = (rows + 2 * padding, cols + 2 * padding);
        let mut padded = vec![0.0f32; pr * pc * c_in];
        for r in 0..rows {
            let to = ((r + padding) * pc + padding) * c_in;
            padded[to..to + cols * c_in]
                .copy_from_slice(&x[r * cols * c_in..(r + 1) * cols * c_in]);
        }
        let (out_rows, out_cols) = (self.spec.out_side(rows), self.spec.out_side(cols));
        let mut out = vec![0.0f32; out_rows * out_cols * c_out];
        let block_len = kernel * kernel * c_in * LANES;
        for (block, (weights, start)) in self
            .weights
            .chunks_exact(block_len)
            .zip(self.start.chunks_exact(LANES))
            .enumerate()
        {
            let first = block * LANES;
            let n = LANES.min(c_out - first);
            for r in 0..out_rows {
                for c in 0..out_cols {
                    let mut acc = [0.0f32; LANES];
                    acc.copy_from_slice(start);
                    let mut taps = weights.chunks_exact(LANES);
                    for ky in 0..kernel {
                        // The taps of a kernel row are contiguous in the padded row.
                        let from = ((stride * r + ky) * pc + stride * c) * c_in;
                        for v in &padded[from..from + kernel * c_in] {
                            let Some(w) = taps.next() else { break };
                            for (a, w) in acc.iter_mut().zip(w) {
                                *a += v * w;
                            }
                        }
                    }
                    let pixel = (r * out_cols + c) * c_out + first;
                    out[pixel..pixel + n].copy_from_slice(&acc[..n]);
                }
            }
        }
        (out, out_rows, out_cols)
    }
}
