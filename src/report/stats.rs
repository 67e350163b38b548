//! The statistics of the paper's tables (method.md §4): mean and std over runs, % improvement
//! and % std reduction of RB over a baseline, and one-sided tests at α = 0.05 — Welch's t-test on
//! the per-run converged scores, and the Mann–Whitney U test.

use statrs::distribution::{ContinuousCDF, Normal, StudentsT};

/// Mean and sample standard deviation (n − 1); std is 0 for a single value.
pub fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    if x.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = x.iter().sum::<f64>() / n;
    if x.len() < 2 {
        return (m, 0.0);
    }
    let v = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, v.sqrt())
}

/// % improvement of `ours` over `baseline`, relative to the baseline's magnitude (the convention
/// that reproduces the paper's Table 2 figures: (241.2 − 210.8) / 210.8 = 14.4 %).
pub fn percent_improvement(ours: f64, baseline: f64) -> f64 {
    100.0 * (ours - baseline) / baseline.abs()
}

/// % reduction of the std relative to the baseline's std ((39.3 − 19.3) / 39.3 = 50.9 %).
pub fn percent_std_reduction(ours: f64, baseline: f64) -> f64 {
    100.0 * (baseline - ours) / baseline
}

/// A percentage as the Markdown tables print it: one decimal, or "–" where it is undefined (a
/// baseline whose std or score is 0, as `report.json`'s `null`).
pub fn fmt_percent(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.1} %")
    } else {
        "–".to_string()
    }
}

/// A one-sided test result for H1: `a` scores higher than `b`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct OneSided {
    pub statistic: f64,
    pub p_value: f64,
    /// H = 1 when H0 is rejected at α.
    pub reject: bool,
}

/// Welch's unequal-variance t-test, one-sided (H1: mean a > mean b), with the Welch–Satterthwaite
/// degrees of freedom.
pub fn welch_t_test_greater(a: &[f64], b: &[f64], alpha: f64) -> Option<OneSided> {
    if a.len() < 2 || b.len() < 2 {
        return None;
    }
    let (ma, sa) = mean_std(a);
    let (mb, sb) = mean_std(b);
    let (va, vb) = (sa * sa / a.len() as f64, sb * sb / b.len() as f64);
    let se = (va + vb).sqrt();
    if se == 0.0 {
        let p = if ma > mb { 0.0 } else { 1.0 };
        return Some(OneSided {
            statistic: f64::INFINITY * (ma - mb).signum(),
            p_value: p,
            reject: p < alpha,
        });
    }
    let t = (ma - mb) / se;
    let df =
        (va + vb).powi(2) / (va * va / (a.len() as f64 - 1.0) + vb * vb / (b.len() as f64 - 1.0));
    let dist = StudentsT::new(0.0, 1.0, df).ok()?;
    let p = 1.0 - dist.cdf(t);
    Some(OneSided {
        statistic: t,
        p_value: p,
        reject: p < alpha,
    })
}

/// Mann–Whitney U, one-sided (H1: a is stochastically greater than b), normal approximation with
/// tie correction and continuity correction (as scipy's `method="asymptotic"`). Returns U of `a`.
pub fn mann_whitney_greater(a: &[f64], b: &[f64], alpha: f64) -> Option<OneSided> {
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let (n1, n2) = (a.len() as f64, b.len() as f64);
    // Ranks of the pooled sample, ties get their average rank.
    let mut pooled: Vec<(f64, bool)> = a
        .iter()
        .map(|&x| (x, true))
        .chain(b.iter().map(|&x| (x, false)))
        .collect();
    pooled.sort_by(|x, y| x.0.total_cmp(&y.0));
    let n = pooled.len();
    let (mut rank_sum_a, mut tie_term) = (0.0f64, 0.0f64);
    let mut i = 0;
    while i < n {
        let mut j = i;
        while j + 1 < n && pooled[j + 1].0 == pooled[i].0 {
            j += 1;
        }
        let avg_rank = (i + j) as f64 / 2.0 + 1.0;
        let t = (j - i + 1) as f64;
        tie_term += t * t * t - t;
        rank_sum_a += pooled[i..=j].iter().filter(|p| p.1).count() as f64 * avg_rank;
        i = j + 1;
    }
    let u = rank_sum_a - n1 * (n1 + 1.0) / 2.0;
    let mu = n1 * n2 / 2.0;
    let nn = n1 + n2;
    let var = n1 * n2 / 12.0 * ((nn + 1.0) - tie_term / (nn * (nn - 1.0)));
    if var <= 0.0 {
        return None;
    }
    let z = (u - mu - 0.5) / var.sqrt();
    let p = 1.0 - Normal::new(0.0, 1.0).ok()?.cdf(z);
    Some(OneSided {
        statistic: u,
        p_value: p,
        reject: p < alpha,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_table2_percentages() {
        assert!((percent_improvement(241.2, 210.8) - 14.42).abs() < 0.01);
        assert!((percent_improvement(241.2, 188.9) - 27.69).abs() < 0.01);
        assert!((percent_std_reduction(19.3, 28.6) - 32.52).abs() < 0.01);
        assert!((percent_std_reduction(19.3, 39.3) - 50.89).abs() < 0.01);
    }

    /// Welch's test by hand: a = [1,2,3,4,5] (mean 3, var 2.5), b = [2,4,6,8,10] − 4
    /// = [−2,0,2,4,6] (mean 2, var 10): se = sqrt(2.5/5 + 10/5) = sqrt(2.5) = 1.5811,
    /// t = 1/1.5811 = 0.63246, df = 2.5² / (0.5²/4 + 2²/4) = 6.25/1.0625 = 5.8824;
    /// scipy 1.x `ttest_ind(a, b, equal_var=False, alternative="greater")` gives p = 0.2754323.
    #[test]
    fn welch_by_hand() {
        let a = [1.0, 2.0, 3.0, 4.0, 5.0];
        let b = [-2.0, 0.0, 2.0, 4.0, 6.0];
        let r = welch_t_test_greater(&a, &b, 0.05).unwrap();
        assert!((r.statistic - 0.632_456).abs() < 1e-5);
        assert!((r.p_value - 0.275_432_3).abs() < 1e-6, "{}", r.p_value);
        assert!(!r.reject);
    }

    /// U by hand: a = [5, 6, 7], b = [1, 2, 3, 4]: every a beats every b, U = 12 = n1·n2;
    /// μ = 6, σ² = 3·4·8/12 = 8, z = (12 − 6 − 0.5)/2.828 = 1.9445, p = 0.0259150 (scipy
    /// `mannwhitneyu(a, b, alternative="greater", method="asymptotic")` agrees; for the tied
    /// samples below it gives U = 4.5, p = 0.6039263).
    #[test]
    fn mann_whitney_by_hand() {
        let r = mann_whitney_greater(&[5.0, 6.0, 7.0], &[1.0, 2.0, 3.0, 4.0], 0.05).unwrap();
        assert_eq!(r.statistic, 12.0);
        assert!((r.p_value - 0.025_915_0).abs() < 1e-6, "{}", r.p_value);
        assert!(r.reject);
        // Ties share ranks: identical samples give U = n1·n2/2.
        let r = mann_whitney_greater(&[1.0, 1.0, 2.0], &[1.0, 1.0, 2.0], 0.05).unwrap();
        assert_eq!(r.statistic, 4.5);
        assert!((r.p_value - 0.603_926_3).abs() < 1e-6, "{}", r.p_value);
        assert!(!r.reject);
    }
}
