//! Dense layers on plain arrays: the forward and backward passes of TQC's networks, without a graph.
//!
//! candle's autodiff builds a graph of tensors per update, allocates every intermediate and computes the weight
//! gradients of frozen networks too; for TQC's small networks that overhead was half of an update. Here a pass
//! keeps its activations in buffers reused from update to update, and the backward pass computes only what it
//! is asked for. Every product is the `gemm` call candle's CPU backend makes for the same shapes and strides, and
//! every element-wise step is the operation candle's autodiff performs, in its order (each gradient it
//! accumulates starts from a zero tensor, so `0.0 + x`), so an update gives candle's results bit for bit: a test
//! holds the two together over several updates.
//!
//! One of the five modules of vpush with `unsafe` code (see `simd.rs` for the others): `gemm` takes raw pointers
//! and strides; [`product`] checks every index it can reach before calling it.
#![allow(unsafe_code)]

use candle_core::{Storage, Tensor, Var};
use gemm::Parallelism;

use crate::{LearnError, Mlp};

/// A row-major matrix's layout as a product operand: `(rows, columns, row stride, column stride)`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Operand<'a> {
    values: &'a [f32],
    rows: usize,
    cols: usize,
    row_stride: usize,
    col_stride: usize,
}

impl<'a> Operand<'a> {
    /// A row-major `rows x cols` matrix.
    pub(crate) fn rows(values: &'a [f32], rows: usize, cols: usize) -> Self {
        Self {
            values,
            rows,
            cols,
            row_stride: cols,
            col_stride: 1,
        }
    }

    /// The transpose of a row-major `rows x cols` matrix (candle's `.t()`: the strides swapped, no copy).
    pub(crate) fn transposed(values: &'a [f32], rows: usize, cols: usize) -> Self {
        Self {
            values,
            rows: cols,
            cols: rows,
            row_stride: 1,
            col_stride: cols,
        }
    }

    /// Whether every element the layout names lies in the slice.
    fn fits(&self) -> bool {
        self.rows == 0
            || self.cols == 0
            || (self.rows - 1) * self.row_stride + (self.cols - 1) * self.col_stride
                < self.values.len()
    }
}

/// How candle runs its products: on rayon's threads when there are several (inside a pool of one, in order).
pub(crate) fn candle_parallelism() -> Parallelism {
    match candle_core::utils::get_num_threads() {
        n if n > 1 => Parallelism::Rayon(n),
        _ => Parallelism::None,
    }
}

/// `dst = lhs x rhs`, `dst` row-major and overwritten, by the call candle's CPU matmul makes.
pub(crate) fn product(
    lhs: Operand<'_>,
    rhs: Operand<'_>,
    dst: &mut [f32],
    parallelism: Parallelism,
) -> Result<(), LearnError> {
    let (m, k, n) = (lhs.rows, lhs.cols, rhs.cols);
    if rhs.rows != k || !lhs.fits() || !rhs.fits() || dst.len() < m * n {
        return Err(LearnError::Data(format!(
            "a product of {m} x {k} by {} x {n} into {} values does not fit its operands",
            rhs.rows,
            dst.len()
        )));
    }
    if m == 0 || n == 0 {
        return Ok(());
    }
    if k == 0 {
        dst[..m * n].fill(0.0);
        return Ok(());
    }
    // SAFETY: `fits` checked that every element of both operands that the strides reach lies in its slice, and
    // `dst` holds m x n values written row-major (row stride n, column stride 1); the three do not alias, as
    // `dst` is borrowed mutably.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            false,
            lhs.values.as_ptr(),
            lhs.col_stride as isize,
            lhs.row_stride as isize,
            rhs.values.as_ptr(),
            rhs.col_stride as isize,
            rhs.row_stride as isize,
            0.0,
            1.0,
            false,
            false,
            false,
            parallelism,
        );
    }
    Ok(())
}

/// Copies a parameter's values into `out` (resized; no allocation once it has the size).
pub(crate) fn read_var(var: &Var, out: &mut Vec<f32>) -> Result<(), LearnError> {
    let (storage, layout) = var.as_tensor().storage_and_layout();
    let Storage::Cpu(cpu) = &*storage else {
        return Err(LearnError::Data("a parameter is not on the CPU".into()));
    };
    let all = cpu.as_slice::<f32>()?;
    let values = match layout.contiguous_offsets() {
        Some((start, end)) => &all[start..end],
        None => return Err(LearnError::Data("a parameter is not contiguous".into())),
    };
    out.clear();
    out.extend_from_slice(values);
    Ok(())
}

/// Sets a parameter to `values` (its shape kept).
pub(crate) fn write_var(var: &Var, values: &[f32]) -> Result<(), LearnError> {
    var.set(&Tensor::from_slice(
        values,
        var.shape(),
        &candle_core::Device::Cpu,
    )?)?;
    Ok(())
}

/// One layer's weights (`inputs x outputs`, row-major, as [`Mlp`] stores them) and biases.
#[derive(Clone, Debug, Default)]
pub(crate) struct DenseLayer {
    pub(crate) inputs: usize,
    pub(crate) outputs: usize,
    pub(crate) weight: Vec<f32>,
    pub(crate) bias: Vec<f32>,
}

impl DenseLayer {
    /// `x W` for `rows` inputs `x` (candle's `x.matmul(w)`).
    fn times_weight(
        &self,
        x: &[f32],
        rows: usize,
        out: &mut Vec<f32>,
        parallelism: Parallelism,
    ) -> Result<(), LearnError> {
        out.resize(rows * self.outputs, 0.0);
        let (x, w) = (
            Operand::rows(x, rows, self.inputs),
            Operand::rows(&self.weight, self.inputs, self.outputs),
        );
        product(x, w, out, parallelism)
    }

    /// `g W^T`, the gradient at the layer's input from `g` at its output (candle's `g.matmul(&w.t())`).
    fn times_weight_transposed(
        &self,
        g: &[f32],
        rows: usize,
        out: &mut Vec<f32>,
        parallelism: Parallelism,
    ) -> Result<(), LearnError> {
        out.resize(rows * self.inputs, 0.0);
        let g = Operand::rows(g, rows, self.outputs);
        let w = Operand::transposed(&self.weight, self.inputs, self.outputs);
        product(g, w, out, parallelism)
    }
}

/// A plain copy of an [`Mlp`]: linear layers with ReLU between them.
#[derive(Clone, Debug, Default)]
pub(crate) struct DenseNet {
    pub(crate) layers: Vec<DenseLayer>,
}

/// The gradients of a [`DenseNet`]'s parameters, layer by layer.
#[derive(Clone, Debug, Default)]
pub(crate) struct DenseGrads {
    pub(crate) layers: Vec<DenseLayer>,
}

/// What a forward pass keeps for its backward pass: each layer's pre-activation and (but the last) its ReLU.
#[derive(Clone, Debug, Default)]
pub(crate) struct DensePass {
    rows: usize,
    pre: Vec<Vec<f32>>,
    post: Vec<Vec<f32>>,
    /// The backward pass's gradients between layers.
    back: [Vec<f32>; 2],
}

impl DensePass {
    /// The last layer's output (`rows x outputs`).
    pub(crate) fn output(&self) -> &[f32] {
        self.pre.last().map_or(&[], |v| v.as_slice())
    }
}

impl DenseNet {
    /// Copies the current weights of `mlp` in (reusing this copy's memory).
    pub(crate) fn read(&mut self, mlp: &Mlp) -> Result<(), LearnError> {
        self.layers
            .resize_with(mlp.layers().len(), DenseLayer::default);
        for (layer, (w, b)) in self.layers.iter_mut().zip(mlp.layers()) {
            let (inputs, outputs) = w.as_tensor().dims2()?;
            layer.inputs = inputs;
            layer.outputs = outputs;
            read_var(w, &mut layer.weight)?;
            read_var(b, &mut layer.bias)?;
        }
        Ok(())
    }

    /// The forward pass of `rows` inputs: candle's `h.matmul(w)?.broadcast_add(b)?.relu()` per layer.
    pub(crate) fn forward(
        &self,
        input: &[f32],
        rows: usize,
        pass: &mut DensePass,
        parallelism: Parallelism,
    ) -> Result<(), LearnError> {
        let n = self.layers.len();
        pass.rows = rows;
        pass.pre.resize_with(n, Vec::new);
        pass.post.resize_with(n.saturating_sub(1), Vec::new);
        for (k, layer) in self.layers.iter().enumerate() {
            let (before, rest) = pass.post.split_at_mut(k.min(n - 1));
            let x = if k == 0 { input } else { &before[k - 1][..] };
            let pre = &mut pass.pre[k];
            layer.times_weight(x, rows, pre, parallelism)?;
            for row in pre.chunks_exact_mut(layer.outputs) {
                for (v, b) in row.iter_mut().zip(&layer.bias) {
                    *v += b;
                }
            }
            if k + 1 < n {
                let post = &mut rest[0];
                post.clear();
                post.extend(pre.iter().map(|v| v.max(0.0)));
            }
        }
        Ok(())
    }

    /// Backpropagates `grad_output` (`rows x outputs`, already accumulated as candle does) through `pass`, the
    /// forward pass of `input`. With `grads`, writes the parameters' gradients; with `input_grad`, the input's
    /// (`rows x inputs`).
    pub(crate) fn backward(
        &self,
        input: &[f32],
        pass: &mut DensePass,
        grad_output: &[f32],
        mut grads: Option<&mut DenseGrads>,
        input_grad: Option<&mut Vec<f32>>,
        parallelism: Parallelism,
    ) -> Result<(), LearnError> {
        let rows = pass.rows;
        if let Some(g) = grads.as_deref_mut() {
            g.layers.resize_with(self.layers.len(), DenseLayer::default);
        }
        let [grad_pre, grad_post] = &mut pass.back;
        grad_pre.clear();
        grad_pre.extend_from_slice(grad_output);
        for (k, layer) in self.layers.iter().enumerate().rev() {
            let x = if k == 0 { input } else { &pass.post[k - 1][..] };
            if let Some(g) = grads.as_deref_mut() {
                layer_grads(layer, x, rows, grad_pre, &mut g.layers[k], parallelism)?;
            }
            if k == 0 && input_grad.is_none() {
                break;
            }
            layer.times_weight_transposed(grad_pre, rows, grad_post, parallelism)?;
            if k == 0 {
                break;
            }
            // ReLU's gradient: candle multiplies by (pre-activation >= 0) and adds the product to zeros.
            grad_pre.clear();
            grad_pre.extend(
                grad_post
                    .iter()
                    .zip(&pass.pre[k - 1])
                    .map(|(g, a)| 0.0 + g * f32::from(u8::from(*a >= 0.0))),
            );
        }
        if let Some(out) = input_grad {
            out.clear();
            out.extend_from_slice(grad_post);
        }
        Ok(())
    }
}

/// A layer's weight gradient (`x^T g`, by candle's call for `lhs.t().matmul(grad)`) and bias gradient (the sum
/// over rows in their order, as candle's reduction over the first dimension).
fn layer_grads(
    layer: &DenseLayer,
    x: &[f32],
    rows: usize,
    grad_pre: &[f32],
    out: &mut DenseLayer,
    parallelism: Parallelism,
) -> Result<(), LearnError> {
    out.inputs = layer.inputs;
    out.outputs = layer.outputs;
    out.weight.resize(layer.inputs * layer.outputs, 0.0);
    product(
        Operand::transposed(x, rows, layer.inputs),
        Operand::rows(grad_pre, rows, layer.outputs),
        &mut out.weight,
        parallelism,
    )?;
    out.bias.clear();
    out.bias.resize(layer.outputs, 0.0);
    for row in grad_pre.chunks_exact(layer.outputs) {
        for (b, g) in out.bias.iter_mut().zip(row) {
            *b += g;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The `m x n` product by the definition, each element a chain of fused multiply-adds over k in order, of
    /// the matrices whose elements `lhs(row, k)` and `rhs(k, col)` give.
    fn by_definition(
        (m, k, n): (usize, usize, usize),
        lhs: impl Fn(usize, usize) -> f32,
        rhs: impl Fn(usize, usize) -> f32,
    ) -> Vec<f32> {
        let mut out = Vec::with_capacity(m * n);
        for r in 0..m {
            for c in 0..n {
                out.push((0..k).fold(0.0f32, |acc, i| lhs(r, i).mul_add(rhs(i, c), acc)));
            }
        }
        out
    }

    #[test]
    fn products_of_rows_and_transposes_are_the_products_by_definition() {
        let values = |n: usize, seed: usize| -> Vec<f32> {
            (0..n)
                .map(|k| (((k * 7919 + seed * 104_729) % 1_999) as f32 - 999.0) / 331.0)
                .collect()
        };
        let close = |got: &[f32], want: &[f32]| {
            for (got, want) in got.iter().zip(want) {
                assert!(
                    (got - want).abs() <= 1e-5 * (1.0 + want.abs()),
                    "{got} vs {want}"
                );
            }
        };
        // x W, g W^T and x^T g, as the layers use them, at a few shapes (edges of gemm's tiles included); the
        // definitions index the stored row-major arrays themselves.
        for (m, k, n) in [(1, 1, 1), (5, 3, 7), (17, 48, 33), (64, 37, 10)] {
            let (a, b) = (values(m * k, 1), values(k * n, 2));
            let mut dst = vec![f32::NAN; m * n];
            let (x, w) = (Operand::rows(&a, m, k), Operand::rows(&b, k, n));
            product(x, w, &mut dst, Parallelism::None).expect("x W");
            close(
                &dst,
                &by_definition((m, k, n), |r, i| a[r * k + i], |i, c| b[i * n + c]),
            );
            // b stored as n x k, used as its transpose.
            let (g, wt) = (Operand::rows(&a, m, k), Operand::transposed(&b, n, k));
            product(g, wt, &mut dst, Parallelism::None).expect("g W^T");
            close(
                &dst,
                &by_definition((m, k, n), |r, i| a[r * k + i], |i, c| b[c * k + i]),
            );
            // a stored as k x m, used as its transpose.
            let (xt, g) = (Operand::transposed(&a, k, m), Operand::rows(&b, k, n));
            product(xt, g, &mut dst, Parallelism::None).expect("x^T g");
            close(
                &dst,
                &by_definition((m, k, n), |r, i| a[i * m + r], |i, c| b[i * n + c]),
            );
        }
    }

    #[test]
    fn a_product_whose_operands_do_not_fit_is_an_error() {
        let (a, b) = (vec![1.0f32; 6], vec![1.0f32; 6]);
        let mut dst = vec![0.0f32; 4];
        // 2 x 3 by 3 x 2: fits.
        assert!(product(
            Operand::rows(&a, 2, 3),
            Operand::rows(&b, 3, 2),
            &mut dst,
            Parallelism::None
        )
        .is_ok());
        assert_eq!(dst, vec![3.0; 4]);
        // The inner sizes differ, a slice is too short, the destination is too short.
        assert!(product(
            Operand::rows(&a, 2, 3),
            Operand::rows(&b, 2, 3),
            &mut dst,
            Parallelism::None
        )
        .is_err());
        assert!(product(
            Operand::rows(&a, 3, 3),
            Operand::rows(&b, 3, 2),
            &mut dst,
            Parallelism::None
        )
        .is_err());
        assert!(product(
            Operand::rows(&a, 2, 3),
            Operand::transposed(&b, 3, 3),
            &mut dst,
            Parallelism::None
        )
        .is_err());
        let mut short = vec![0.0f32; 3];
        assert!(product(
            Operand::rows(&a, 2, 3),
            Operand::rows(&b, 3, 2),
            &mut short,
            Parallelism::None
        )
        .is_err());
    }
}
