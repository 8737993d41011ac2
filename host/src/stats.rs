//! The few statistics the commands and the report print, in one place: mean with range,
//! median, and the mean with its 95 % interval.

/// The mean, smallest and largest of some values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Spread {
    pub(crate) mean: f64,
    pub(crate) min: f64,
    pub(crate) max: f64,
}

/// The mean and range of `values`; for none, a mean of −0 and an empty range (min +∞, max
/// −∞). The sum starts at −0, as `Iterator::sum` does, so the mean has the same bits.
pub(crate) fn spread(values: impl IntoIterator<Item = f64>) -> Spread {
    let (mut n, mut sum) = (0usize, -0.0);
    let (mut min, mut max) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in values {
        n += 1;
        sum += x;
        min = min.min(x);
        max = max.max(x);
    }
    Spread {
        mean: sum / n.max(1) as f64,
        min,
        max,
    }
}

/// The median, counting `None` (a value that did not converge) as the lowest; the mean of the
/// two middle values for an even count.
pub(crate) fn median(values: impl IntoIterator<Item = Option<f64>>) -> Option<f64> {
    let mut xs: Vec<Option<f64>> = values.into_iter().collect();
    xs.sort_by(|a, b| {
        let key = |x: &Option<f64>| x.unwrap_or(f64::NEG_INFINITY);
        key(a).total_cmp(&key(b))
    });
    let n = xs.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => xs[n / 2],
        _ => Some((xs[n / 2 - 1]? + xs[n / 2]?) / 2.0),
    }
}

/// The mean of `values` and the half-width of its 95 % interval (normal approximation, sample
/// variance; 0 for one value), if there are any.
pub(crate) fn mean_interval(values: &[f64]) -> Option<(f64, f64)> {
    let n = values.len() as f64;
    let mean = (!values.is_empty()).then(|| values.iter().sum::<f64>() / n)?;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    Some((mean, 1.96 * (var / n).sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_median_and_interval_on_small_cases() {
        let s = spread([1.0, -2.0, 4.0]);
        assert_eq!((s.mean, s.min, s.max), (1.0, -2.0, 4.0));
        assert!(spread([]).mean == 0.0 && spread([-0.0]).mean.is_sign_negative());
        assert_eq!(median([Some(3.0), None, Some(1.0)]), Some(1.0));
        assert_eq!(median([Some(3.0), Some(1.0)]), Some(2.0));
        assert_eq!(median([Some(3.0), None]), None);
        assert_eq!(median([]), None);
        // Values 1, 3: sample variance 2, half-width 1.96·sqrt(2/2).
        assert_eq!(mean_interval(&[1.0, 3.0]), Some((2.0, 1.96)));
        assert_eq!(mean_interval(&[5.0]), Some((5.0, 0.0)));
        assert_eq!(mean_interval(&[]), None);
    }
}
