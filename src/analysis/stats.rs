//! Statistics for validation: block averages and least-squares fits.

use statrs::statistics::Statistics;

/// Mean and standard error of the mean of independent block values.
pub fn mean_and_error(blocks: &[f64]) -> (f64, f64) {
    let mean = blocks.mean();
    if blocks.len() < 2 {
        return (mean, f64::NAN);
    }
    (mean, blocks.std_dev() / (blocks.len() as f64).sqrt())
}

/// Splits a time series into `n` equal consecutive blocks and returns the block means.
pub fn block_means(series: &[f64], n: usize) -> Vec<f64> {
    let len = series.len() / n;
    (0..n).map(|b| series[b * len..(b + 1) * len].mean()).collect()
}

/// Least-squares parabola u = c0 + c1 y + c2 y^2 through points (y, u); returns [c0, c1, c2].
pub fn fit_parabola(y: &[f64], u: &[f64]) -> [f64; 3] {
    let a = faer::Mat::<f64>::from_fn(y.len(), 3, |i, j| y[i].powi(j as i32));
    let b = faer::Mat::<f64>::from_fn(u.len(), 1, |i, _| u[i]);
    use faer::linalg::solvers::SolveLstsq;
    let qr = a.qr();
    let x = qr.solve_lstsq(&b);
    [x[(0, 0)], x[(1, 0)], x[(2, 0)]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parabola_fit_recovers_exact_coefficients() {
        let y: Vec<f64> = (0..20).map(|k| k as f64 * 0.5).collect();
        let u: Vec<f64> = y.iter().map(|y| 0.3 - 0.2 * y + 0.05 * y * y).collect();
        let c = fit_parabola(&y, &u);
        for (got, want) in c.iter().zip([0.3, -0.2, 0.05]) {
            assert!((got - want).abs() < 1e-12, "{c:?}");
        }
    }

    #[test]
    fn block_statistics() {
        let (m, e) = mean_and_error(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m, 2.5);
        assert!((e - (1.6666666666666667f64 / 4.0).sqrt()).abs() < 1e-15);
        assert_eq!(block_means(&[1.0, 3.0, 5.0, 7.0, 9.0], 2), vec![2.0, 6.0]);
    }
}
