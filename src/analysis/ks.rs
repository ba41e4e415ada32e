//! Two-sample Kolmogorov-Smirnov test (docs/MODEL.md sec. 9): D = sup |F1 - F2| and its asymptotic
//! p-value p = Q(lambda), lambda = (sqrt(Ne) + 0.12 + 0.11 / sqrt(Ne)) D, Ne = n1 n2 / (n1 + n2).

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Ks {
    pub d: f64,
    pub p: f64,
}

/// Q(l) = 2 sum_{j>=1} (-1)^(j-1) exp(-2 j^2 l^2); 1 for l -> 0 where the series does not converge.
pub fn q(lambda: f64) -> f64 {
    if lambda < 0.2 {
        return 1.0;
    }
    let mut sum = 0.0;
    let mut sign = 1.0;
    for j in 1..=200 {
        let term = sign * (-2.0 * (j * j) as f64 * lambda * lambda).exp();
        sum += term;
        if term.abs() < 1e-16 * sum.abs() {
            break;
        }
        sign = -sign;
    }
    (2.0 * sum).clamp(0.0, 1.0)
}

/// D and p for two samples (need not be sorted).
pub fn two_sample(a: &[f64], b: &[f64]) -> Ks {
    assert!(
        !a.is_empty() && !b.is_empty(),
        "K-S needs two non-empty samples"
    );
    let mut a = a.to_vec();
    let mut b = b.to_vec();
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    let (n1, n2) = (a.len() as f64, b.len() as f64);
    let (mut i, mut j, mut d) = (0usize, 0usize, 0.0f64);
    while i < a.len() && j < b.len() {
        let x = a[i].min(b[j]);
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
        d = d.max((i as f64 / n1 - j as f64 / n2).abs());
    }
    let ne = n1 * n2 / (n1 + n2);
    let lambda = (ne.sqrt() + 0.12 + 0.11 / ne.sqrt()) * d;
    Ks { d, p: q(lambda) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_samples_give_d_0_and_p_1() {
        let a: Vec<f64> = (0..500).map(|i| i as f64 * 1.7).collect();
        let r = two_sample(&a, &a);
        assert_eq!(r.d, 0.0);
        assert_eq!(r.p, 1.0);
    }

    #[test]
    fn disjoint_samples_give_d_1() {
        let a: Vec<f64> = (0..100).map(|i| i as f64).collect();
        let b: Vec<f64> = (0..80).map(|i| 1000.0 + i as f64).collect();
        let r = two_sample(&a, &b);
        assert_eq!(r.d, 1.0);
        assert!(r.p < 1e-20);
    }

    /// docs/MODEL.md: for 500 vs 500 the critical D at alpha = 0.05 is 0.0859 (1.358 / sqrt(Ne));
    /// with the small-sample correction of lambda that D gives p = 0.047.
    #[test]
    fn critical_d_for_500_vs_500_is_at_p_005() {
        let ne: f64 = 250.0;
        let lambda = (ne.sqrt() + 0.12 + 0.11 / ne.sqrt()) * 0.0859;
        assert!((q(lambda) - 0.05).abs() < 0.005, "Q = {}", q(lambda));
        // The asymptotic form Q(1.358) is the textbook 0.05.
        assert!((q(1.358) - 0.05).abs() < 0.0005, "Q(1.358) = {}", q(1.358));
    }

    /// A worked example: samples {1..5} and {4..8}: the CDFs differ most at x = 3 (0.6 - 0),
    /// so D = 0.6; lambda = (sqrt(2.5) + 0.12 + 0.11/sqrt(2.5)) 0.6 = 1.0624 and by hand
    /// Q = 2 (e^-2.2574 - e^-9.0296 + ...) = 0.2090.
    #[test]
    fn small_worked_example() {
        let r = two_sample(&[1.0, 2.0, 3.0, 4.0, 5.0], &[4.0, 5.0, 6.0, 7.0, 8.0]);
        assert!((r.d - 0.6).abs() < 1e-12);
        let lambda = (2.5f64.sqrt() + 0.12 + 0.11 / 2.5f64.sqrt()) * 0.6;
        assert!((r.p - q(lambda)).abs() < 1e-15);
        assert!((r.p - 0.2090).abs() < 0.0005, "p = {}", r.p);
    }
}
