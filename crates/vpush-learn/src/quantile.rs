//! TQC's distributional target and loss, computed in plain loops.
//!
//! The quantile Huber loss over batch x critics x quantiles x target atoms dominates a TQC update when written as
//! tensor operations (measured with candle: 363-405 ms against 99 ms for 5 critics). Its gradient with respect to the
//! current quantiles is a single loop, so the update backpropagates `sum(current * gradient)` instead.

use rayon::prelude::*;

/// The pooled target atoms of each sample: the `nets x quantiles` target quantiles sorted ascending with the
/// `dropped` largest removed (truncation, Kuznetsov et al. 2020). `pooled` is (batch, nets x quantiles)
/// row-major; the result is (batch, nets x quantiles - dropped).
pub fn truncated_targets(pooled: &[f32], batch: usize, dropped: usize) -> Vec<f32> {
    if batch == 0 {
        return Vec::new();
    }
    let width = pooled.len() / batch;
    let kept = width.saturating_sub(dropped);
    let mut out = vec![0.0f32; batch * kept];
    // Each sample on its own (several at once where there are several threads).
    out.par_chunks_mut(kept.max(1))
        .zip(pooled.par_chunks(width.max(1)))
        .for_each_init(
            || Vec::with_capacity(width),
            |row, (out, pooled)| {
                row.clear();
                row.extend_from_slice(pooled);
                row.sort_by(f32::total_cmp);
                out.copy_from_slice(&row[..kept]);
            },
        );
    out
}

/// The quantile Huber loss (kappa = 1) of current quantiles (batch, nets, quantiles) against target atoms
/// (batch, atoms), averaged over every (sample, net, quantile, atom) as in sb3-contrib, and its gradient with
/// respect to the current quantiles. Quantile q sits at tau = (q + 0.5) / quantiles.
///
/// Each current quantile sums its terms over the atoms in their order; the loop runs the atoms outside and the
/// quantiles inside, so that the compiler can take several quantiles at once (the terms as selects) while each
/// keeps that order.
pub fn quantile_huber(
    current: &[f32],
    targets: &[f32],
    batch: usize,
    quantiles: usize,
) -> (f32, Vec<f32>) {
    let mut grad = vec![0.0f32; current.len()];
    if batch == 0 || quantiles == 0 || current.is_empty() || targets.is_empty() {
        return (0.0, grad);
    }
    let per_sample = current.len() / batch;
    let atoms = targets.len() / batch;
    let norm = 1.0 / (current.len() * atoms) as f64;
    let taus: Vec<f32> = (0..per_sample)
        .map(|j| ((j % quantiles) as f32 + 0.5) / quantiles as f32)
        .collect();
    // Each sample's terms on its own (the samples at once where there are several threads), its loss sums kept
    // so that the total adds them in order.
    let mut sample_losses = vec![0.0f32; current.len()];
    (grad
        .par_chunks_mut(per_sample)
        .zip(sample_losses.par_chunks_mut(per_sample)))
    .enumerate()
    .for_each(|(b, (g, l))| {
        let row = &current[b * per_sample..(b + 1) * per_sample];
        for &t in &targets[b * atoms..(b + 1) * atoms] {
            for (((l, g), &c), &tau) in l.iter_mut().zip(g.iter_mut()).zip(row).zip(&taus) {
                let (loss_term, grad_term) = huber_term(t - c, tau);
                *l += loss_term;
                *g -= grad_term;
            }
        }
        g.iter_mut()
            .for_each(|g| *g = (f64::from(*g) * norm) as f32);
    });
    let loss = sample_losses
        .iter()
        .fold(0.0f64, |sum, l| sum + f64::from(*l));
    ((loss * norm) as f32, grad)
}

/// One (quantile, atom) term at difference `d` = atom - quantile: the weighted Huber loss and the weighted
/// derivative of the loss with respect to `d`.
#[inline(always)]
fn huber_term(d: f32, tau: f32) -> (f32, f32) {
    let weight = if d < 0.0 { 1.0 - tau } else { tau };
    let a = d.abs();
    let huber = if a <= 1.0 { 0.5 * d * d } else { a - 0.5 };
    (weight * huber, weight * d.clamp(-1.0, 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncation_drops_the_largest_pooled_atoms_of_each_sample() {
        // Two samples, two nets of two quantiles pooled: [n0q0, n0q1, n1q0, n1q1].
        let pooled = [3.0, 1.0, 4.0, 2.0, -1.0, 5.0, 0.0, 9.0];
        assert_eq!(truncated_targets(&pooled, 2, 2), vec![1.0, 2.0, -1.0, 0.0]);
    }

    #[test]
    fn quantile_huber_matches_a_hand_computed_example() {
        // One sample, one net, two quantiles (tau 0.25 and 0.75), current [0, 2], targets [0.5, 3].
        // q0 = 0: d = 0.5 (weight 0.25, huber 0.125), d = 3 (weight 0.25, huber 2.5) -> 0.65625
        // q1 = 2: d = -1.5 (weight 0.25, huber 1.0), d = 1 (weight 0.75, huber 0.5) -> 0.625
        // mean over 2 x 2 = (0.65625 + 0.625) / 4 = 0.3203125
        let (loss, grad) = quantile_huber(&[0.0, 2.0], &[0.5, 3.0], 1, 2);
        assert!((loss - 0.320_312_5).abs() < 1e-6, "{loss}");
        // dL/dc0 = -(0.25 * 0.5 + 0.25 * 1) / 4 = -0.09375; dL/dc1 = -(0.25 * -1 + 0.75 * 1) / 4 = -0.125
        assert!((grad[0] + 0.093_75).abs() < 1e-6, "{grad:?}");
        assert!((grad[1] + 0.125).abs() < 1e-6, "{grad:?}");
    }

    /// The loss as first written, one current quantile at a time over the atoms.
    fn quantile_huber_one_at_a_time(
        current: &[f32],
        targets: &[f32],
        batch: usize,
        quantiles: usize,
    ) -> (f32, Vec<f32>) {
        let mut grad = vec![0.0f32; current.len()];
        let per_sample = current.len() / batch;
        let atoms = targets.len() / batch;
        let norm = 1.0 / (current.len() * atoms) as f64;
        let mut loss = 0.0f64;
        for b in 0..batch {
            let target = &targets[b * atoms..(b + 1) * atoms];
            for j in 0..per_sample {
                let i = b * per_sample + j;
                let tau = ((j % quantiles) as f32 + 0.5) / quantiles as f32;
                let c = current[i];
                let (mut l, mut g) = (0.0f32, 0.0f32);
                for &t in target {
                    let (loss_term, grad_term) = huber_term(t - c, tau);
                    l += loss_term;
                    g -= grad_term;
                }
                loss += f64::from(l);
                grad[i] = (f64::from(g) * norm) as f32;
            }
        }
        ((loss * norm) as f32, grad)
    }

    #[test]
    fn the_loss_over_atoms_outside_is_the_loss_one_quantile_at_a_time_bit_for_bit() {
        // TQC's shapes (2 nets of 25 quantiles, 46 atoms) and an odd one; differences on both sides of the
        // Huber threshold and of zero.
        for (batch, nets, quantiles, atoms) in [(16, 2, 25, 46), (3, 3, 7, 5)] {
            let width = nets * quantiles;
            let current: Vec<f32> = (0..batch * width)
                .map(|k| ((k * 37 % 101) as f32 - 50.0) * 0.061)
                .collect();
            let targets: Vec<f32> = (0..batch * atoms)
                .map(|k| ((k * 53 % 97) as f32 - 48.0) * 0.047)
                .collect();
            let (loss, grad) = quantile_huber(&current, &targets, batch, quantiles);
            let (want_loss, want_grad) =
                quantile_huber_one_at_a_time(&current, &targets, batch, quantiles);
            assert_eq!(loss.to_bits(), want_loss.to_bits());
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&grad), bits(&want_grad));
        }
    }

    #[test]
    fn the_hand_written_gradient_agrees_with_finite_differences() {
        let current = [0.3, -0.7, 1.9, 0.05, 2.5, -3.0];
        let targets = [0.1, 1.2, -0.4, 2.2, 0.0, -2.0];
        let (_, grad) = quantile_huber(&current, &targets, 2, 3);
        for i in 0..current.len() {
            let h = 1e-3;
            let (mut up, mut down) = (current, current);
            up[i] += h;
            down[i] -= h;
            let fd = (quantile_huber(&up, &targets, 2, 3).0
                - quantile_huber(&down, &targets, 2, 3).0)
                / (2.0 * h);
            assert!((fd - grad[i]).abs() < 1e-3, "{i}: {fd} vs {}", grad[i]);
        }
    }
}
