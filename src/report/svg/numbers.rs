//! The parts of plotting that are not drawing: escaping, names, extents, "nice" domains, number
//! formatting for ticks and labels, the empirical CDF, histograms and decimation of long series.
//! plotters has no equivalent of these (its histogram series counts into integer buckets of a
//! discrete axis, and it neither decimates nor computes ECDFs), so they stay here with their tests.

/// Escapes text for SVG/HTML content and attribute values.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c if (c as u32) < 0x20 && c != '\n' && c != '\t' => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// A name usable in an `id` (lower-case ASCII letters, digits and `-`).
pub fn slug(s: &str) -> String {
    let mut out = String::new();
    for c in s.chars() {
        if c.is_ascii_alphanumeric() {
            out.push(c.to_ascii_lowercase());
        } else if !out.ends_with('-') {
            out.push('-');
        }
    }
    let t = out.trim_matches('-').to_string();
    if t.is_empty() {
        "x".into()
    } else {
        t
    }
}

/// The smallest and largest finite values, `None` when there is none.
pub fn finite_extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    let mut ext: Option<(f64, f64)> = None;
    for v in values {
        if v.is_finite() {
            ext = Some(match ext {
                None => (v, v),
                Some((a, b)) => (a.min(v), b.max(v)),
            });
        }
    }
    ext
}

/// A "nice" step (1, 2 or 5 times a power of ten) giving about `target` intervals over `span`.
pub fn nice_step(span: f64, target: usize) -> f64 {
    let target = target.max(1) as f64;
    if !(span.is_finite() && span > 0.0) {
        return 1.0;
    }
    let raw = span / target;
    let mag = 10f64.powf(raw.log10().floor());
    let norm = raw / mag;
    let nice = if norm < 1.5 {
        1.0
    } else if norm < 3.0 {
        2.0
    } else if norm < 7.0 {
        5.0
    } else {
        10.0
    };
    nice * mag
}

/// `[lo, hi]` widened to multiples of the nice step (degenerate intervals get a margin, bad ones
/// become `[0, 1]`).
pub fn nice_domain(lo: f64, hi: f64, target: usize) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let (lo, hi) = if hi < lo { (hi, lo) } else { (lo, hi) };
    let (lo, hi) = if hi == lo {
        let pad = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        (lo - pad, hi + pad)
    } else {
        (lo, hi)
    };
    let step = nice_step(hi - lo, target);
    let a = (lo / step + 1e-9).floor() * step;
    let b = (hi / step - 1e-9).ceil() * step;
    (a, b)
}

/// Formats a number compactly with about `sig` significant digits (scientific for very large or
/// very small magnitudes).
pub fn fmt_sig(v: f64, sig: usize) -> String {
    if v.is_nan() {
        return "NaN".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf".into() } else { "-inf".into() };
    }
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e6).contains(&a) {
        let s = format!("{:.*e}", sig.saturating_sub(1), v);
        // 1.50e3 -> 1.5e3
        if let Some((m, e)) = s.split_once('e') {
            let m = if m.contains('.') {
                m.trim_end_matches('0').trim_end_matches('.')
            } else {
                m
            };
            return format!("{m}e{e}");
        }
        return s;
    }
    let digits = a.log10().floor() as i32;
    let decimals = (sig as i32 - 1 - digits).clamp(0, 12) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Formats a tick value of a linear axis whose ticks are `step` apart. A value within a
/// millionth of a step of zero is the zero tick that rounding moved (e.g. `-1.11e-16`): "0".
pub fn fmt_tick(v: f64, step: f64) -> String {
    if v == 0.0 || (step > 0.0 && step.is_finite() && v.abs() < 1e-6 * step) {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e6).contains(&a) {
        return fmt_sig(v, 3);
    }
    let decimals = if step > 0.0 && step.is_finite() {
        (-(step.log10().floor()) as i32).clamp(0, 8) as usize
    } else {
        2
    };
    let s = format!("{v:.decimals$}");
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

/// The empirical CDF of the finite values with `total` as the denominator (so that, e.g., runs
/// that never settled keep the curve below 1): points `(v_i, (i+1)/total)` of the sorted values,
/// preceded by `(v_0, 0)`, to be drawn as a step-after line.
pub fn ecdf(values: &[f64], total: usize) -> (Vec<f64>, Vec<f64>) {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let n = total.max(v.len()).max(1) as f64;
    let mut xs = Vec::with_capacity(v.len() + 1);
    let mut ys = Vec::with_capacity(v.len() + 1);
    if let Some(&first) = v.first() {
        xs.push(first);
        ys.push(0.0);
    }
    for (i, x) in v.iter().enumerate() {
        xs.push(*x);
        ys.push((i + 1) as f64 / n);
    }
    (xs, ys)
}

/// A histogram of the finite values: `bins` equal bins over `range` (default: the data's extent,
/// widened when degenerate). Returns the `bins + 1` edges and the counts; values at the upper
/// edge fall in the last bin, values outside `range` are left out. No finite value: no bins.
pub fn histogram(values: &[f64], bins: usize, range: Option<(f64, f64)>) -> (Vec<f64>, Vec<f64>) {
    let finite: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let Some((mut lo, mut hi)) = range.or_else(|| finite_extent(finite.iter().copied())) else {
        return (Vec::new(), Vec::new());
    };
    if finite.is_empty() {
        return (Vec::new(), Vec::new());
    }
    if hi <= lo {
        let pad = if lo == 0.0 { 0.5 } else { lo.abs() * 0.05 };
        lo -= pad;
        hi += pad;
    }
    let bins = bins.max(1);
    let w = (hi - lo) / bins as f64;
    let edges: Vec<f64> = (0..=bins).map(|i| lo + i as f64 * w).collect();
    let mut counts = vec![0.0; bins];
    for x in finite {
        if x < lo || x > hi {
            continue;
        }
        let i = (((x - lo) / w) as usize).min(bins - 1);
        counts[i] += 1.0;
    }
    (edges, counts)
}

/// Fewer points for plotting: at most about `max_points`, keeping the first and last points and
/// the minimum and maximum of every bucket (so spikes survive). NaN in `y` is kept as a gap.
pub fn decimate(x: &[f64], y: &[f64], max_points: usize) -> (Vec<f64>, Vec<f64>) {
    let n = x.len().min(y.len());
    if n <= max_points.max(4) {
        return (x[..n].to_vec(), y[..n].to_vec());
    }
    let buckets = (max_points.max(4) - 2) / 2;
    let mut ox = vec![x[0]];
    let mut oy = vec![y[0]];
    let inner = n - 2;
    for b in 0..buckets {
        let s = 1 + b * inner / buckets;
        let e = 1 + (b + 1) * inner / buckets;
        if s >= e {
            continue;
        }
        let (mut imin, mut imax) = (usize::MAX, usize::MAX);
        let mut gap = None;
        for i in s..e {
            if y[i].is_nan() {
                gap.get_or_insert(i);
                continue;
            }
            if imin == usize::MAX || y[i] < y[imin] {
                imin = i;
            }
            if imax == usize::MAX || y[i] > y[imax] {
                imax = i;
            }
        }
        let mut idx: Vec<usize> = [imin, imax, gap.unwrap_or(usize::MAX)]
            .into_iter()
            .filter(|&i| i != usize::MAX)
            .collect();
        idx.sort_unstable();
        idx.dedup();
        for i in idx {
            ox.push(x[i]);
            oy.push(y[i]);
        }
    }
    ox.push(x[n - 1]);
    oy.push(y[n - 1]);
    (ox, oy)
}

/// Cuts `s` to `n` characters, with an ellipsis when cut.
pub fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        let mut t: String = s.chars().take(n.saturating_sub(1)).collect();
        t.push('…');
        t
    }
}

/// A pixel value with at most one decimal (`1.5`, `2`).
pub fn f1(v: f64) -> String {
    let r = (v * 10.0).round() / 10.0;
    if r == r.trunc() {
        format!("{}", r as i64)
    } else {
        format!("{r:.1}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escaping_slugs_and_cuts() {
        assert_eq!(
            escape("a<b & \"c\" 'd'>"),
            "a&lt;b &amp; &quot;c&quot; &#39;d&#39;&gt;"
        );
        assert_eq!(slug("Log BLF (v2)"), "log-blf-v2");
        assert_eq!(slug("***"), "x");
        assert_eq!(truncate("abcdef", 4), "abc…");
        assert_eq!(truncate("ab", 4), "ab");
        assert_eq!((f1(1.25), f1(2.0)), ("1.3".to_string(), "2".to_string()));
        assert_eq!(nice_step(10.0, 5), 2.0);
        assert_eq!(nice_step(1.0, 5), 0.2);
        assert_eq!(nice_step(0.0, 5), 1.0);
    }

    #[test]
    fn nice_domains() {
        assert_eq!(nice_domain(0.3, 9.7, 5), (0.0, 10.0));
        assert_eq!(nice_domain(-12.0, 3.0, 5), (-15.0, 5.0));
        let (a, b) = nice_domain(5.0, 5.0, 5);
        assert!(a < 5.0 && b > 5.0);
        assert_eq!(nice_domain(0.0, 0.0, 5), (-1.0, 1.0));
        assert_eq!(nice_domain(f64::NAN, 1.0, 5), (0.0, 1.0));
        assert_eq!(nice_domain(4.0, 2.0, 5), (2.0, 4.0));
    }

    #[test]
    fn number_formatting() {
        assert_eq!(fmt_sig(0.0, 3), "0");
        assert_eq!(fmt_sig(1563.2, 3), "1563");
        assert_eq!(fmt_sig(0.01234, 3), "0.0123");
        assert_eq!(fmt_sig(2.5e-5, 3), "2.5e-5");
        assert_eq!(fmt_sig(1.5e7, 3), "1.5e7");
        assert_eq!(fmt_sig(f64::INFINITY, 3), "inf");
        assert_eq!(fmt_tick(-0.0, 0.5), "0");
        assert_eq!(fmt_tick(2.0, 0.5), "2.0");
        assert_eq!(fmt_tick(40.0, 20.0), "40");
        assert_eq!(fmt_tick(2e6, 1e6), "2e6");
        // Zero reached by adding steps in floating point: 0.1 + 0.2 - 0.3 = 5.55e-17.
        assert_eq!(fmt_tick(-1.11e-16, 0.1), "0");
        assert_eq!(fmt_tick(0.1 + 0.2 - 0.3, 0.1), "0");
        assert_eq!(fmt_tick(2e-9, 1e-9), "2e-9");
        assert_eq!(fmt_tick(1e-4, 1e-4), "1e-4");
    }

    #[test]
    fn ecdf_and_histogram() {
        let (x, y) = ecdf(&[3.0, 1.0, f64::NAN, 2.0], 4);
        assert_eq!(x, vec![1.0, 1.0, 2.0, 3.0]);
        assert_eq!(y, vec![0.0, 0.25, 0.5, 0.75]);
        let (x, y) = ecdf(&[], 10);
        assert!(x.is_empty() && y.is_empty());
        let (e, c) = histogram(&[0.0, 0.5, 1.0, 1.0, 2.0], 2, None);
        assert_eq!(e, vec![0.0, 1.0, 2.0]);
        assert_eq!(c, vec![2.0, 3.0]);
        let (e, c) = histogram(&[5.0, 5.0], 4, None);
        assert_eq!(e.len(), 5);
        assert_eq!(c.iter().sum::<f64>(), 2.0);
        let (e, c) = histogram(&[f64::NAN], 4, None);
        assert!(e.is_empty() && c.is_empty());
        let (_, c) = histogram(&[-1.0, 0.25, 3.0], 2, Some((0.0, 1.0)));
        assert_eq!(c, vec![1.0, 0.0]);
    }

    #[test]
    fn decimation_keeps_ends_and_spikes() {
        let x: Vec<f64> = (0..10_000).map(|i| i as f64).collect();
        let mut y: Vec<f64> = x.iter().map(|v| (v / 100.0).sin()).collect();
        y[4321] = 50.0;
        let (dx, dy) = decimate(&x, &y, 400);
        assert!(dx.len() <= 402, "{}", dx.len());
        assert_eq!(dx[0], 0.0);
        assert_eq!(*dx.last().unwrap(), 9999.0);
        assert!(dy.contains(&50.0));
        assert!(dx.windows(2).all(|w| w[0] <= w[1]));
        let (sx, _) = decimate(&x[..10], &y[..10], 400);
        assert_eq!(sx.len(), 10);
    }
}
