//! Axis ticks: steps of 1, 2 or 5 x 10^k on linear axes, decades on log
//! axes, and their labels.

/// An axis' ticks, in the axis' own units (log10 of the value on a log
/// axis).
#[derive(Debug, Clone, PartialEq)]
pub struct Ticks {
    /// Labelled ticks.
    pub major: Vec<f64>,
    /// Unlabelled ticks between them (log axes: 2..9 x 10^k).
    pub minor: Vec<f64>,
    /// The labels of `major`.
    pub labels: Vec<String>,
}

/// The step of 1, 2 or 5 x 10^k closest to `span / target` (on a log
/// scale), for about `target` intervals over `span`.
pub fn nice_step(span: f64, target: usize) -> f64 {
    let raw = (span.abs() / target.max(1) as f64).max(f64::MIN_POSITIVE);
    let k = raw.log10().floor();
    let p = 10f64.powf(k);
    let f = raw / p;
    // Geometric midpoints between 1, 2, 5 and 10.
    let m = if f < 2f64.sqrt() {
        1.0
    } else if f < 10f64.sqrt() {
        2.0
    } else if f < 50f64.sqrt() {
        5.0
    } else {
        10.0
    };
    m * p
}

/// Ticks on a linear axis over `[lo, hi]`: every multiple of a
/// [`nice_step`] inside it, for about `target` intervals.
pub fn linear_ticks(lo: f64, hi: f64, target: usize) -> Ticks {
    let step = nice_step(hi - lo, target);
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    let major: Vec<f64> = (first..=last).map(|n| n as f64 * step).collect();
    let labels = major.iter().map(|&v| tick_label(v, step)).collect();
    Ticks {
        major,
        minor: Vec::new(),
        labels,
    }
}

/// Ticks on a log axis over `[lo, hi]` in log10 units: the decades inside
/// (every second or more when there are over nine), and 2..9 x 10^k between
/// them when the axis spans at most six decades.
pub fn log_ticks(lo: f64, hi: f64) -> Ticks {
    let (first, last) = ((lo - 1e-9).ceil() as i64, (hi + 1e-9).floor() as i64);
    let decades = (last - first).max(0);
    // At most nine labelled decades.
    let stride = (decades + 9) / 9;
    let major: Vec<f64> = (first..=last)
        .filter(|k| (k - first) % stride == 0)
        .map(|k| k as f64)
        .collect();
    let mut minor = Vec::new();
    if hi - lo <= 6.0 {
        for k in (lo.floor() as i64)..=(hi.ceil() as i64) {
            for m in 2..=9 {
                let v = k as f64 + (m as f64).log10();
                if v >= lo && v <= hi {
                    minor.push(v);
                }
            }
        }
    }
    let labels = major.iter().map(|&k| decade_label(k as i32)).collect();
    Ticks { major, minor, labels }
}

/// Superscript digits and minus sign.
fn superscript(n: i32) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::new();
    if n < 0 {
        s.push('⁻');
    }
    for c in n.unsigned_abs().to_string().chars() {
        s.push(DIGITS[c as usize - '0' as usize]);
    }
    s
}

/// `10ᵏ` with a superscript exponent.
pub fn decade_label(k: i32) -> String {
    format!("10{}", superscript(k))
}

/// The label of tick `v` on an axis of tick spacing `step`: as many
/// decimals as the step needs (0.002, 0.004; 5, 10); `m×10ᵏ` for very large
/// or small values. Negative values take a real minus sign.
pub fn tick_label(v: f64, step: f64) -> String {
    if v.abs() < 1e-9 * step.abs() {
        return "0".into();
    }
    let k = step.abs().log10().floor() as i32;
    let big = v.abs() >= 1e5;
    let s = if k < -4 || big {
        let e = v.abs().log10().floor() as i32;
        let m = v / 10f64.powi(e);
        let digits = (e - k).clamp(0, 6) as usize;
        let ms = format!("{m:.digits$}");
        let ms = if ms.contains('.') {
            ms.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            ms
        };
        if ms == "1" || ms == "-1" {
            format!("{}{}", if m < 0.0 { "-" } else { "" }, decade_label(e))
        } else {
            format!("{ms}×{}", decade_label(e))
        }
    } else {
        let decimals = (-k).max(0) as usize;
        format!("{v:.decimals$}")
    };
    s.replace('-', "−")
}

/// `v` to 3 significant digits without trailing zeros (0.0025, 4.19,
/// 1.5×10⁻⁶), for titles and notes.
pub fn short_number(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let e = v.abs().log10().floor() as i32;
    if (-4..5).contains(&e) {
        let decimals = (2 - e).max(0) as usize;
        let s = format!("{v:.decimals$}");
        let s = if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        };
        s.replace('-', "−")
    } else {
        tick_label(v, 10f64.powi(e - 2))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The mantissa of a step is 1, 2 or 5.
    fn mantissa(step: f64) -> f64 {
        let m = step / 10f64.powf(step.log10().floor());
        (m * 1e6).round() / 1e6
    }

    #[test]
    fn steps_are_1_2_5_times_a_power_of_ten() {
        for span in [1e-7, 3.3e-5, 0.0101, 0.4, 1.0, 4.518, 7.0, 99.0, 1234.5, 6.02e7] {
            for target in [3, 5, 7] {
                let s = nice_step(span, target);
                assert!([1.0, 2.0, 5.0].contains(&mantissa(s)), "span {span}: step {s}");
                let n = span / s;
                assert!(
                    n >= 0.4 * target as f64 && n <= 2.6 * target as f64,
                    "span {span}, target {target}: step {s} gives {n} intervals"
                );
            }
        }
    }

    #[test]
    fn linear_ticks_cover_the_range_with_equal_steps() {
        for (lo, hi) in [
            (0.0, 0.0101),
            (0.0, 4.518),
            (-3.2, 17.0),
            (30.0, 70.0),
            (1e-6, 9e-6),
        ] {
            let t = linear_ticks(lo, hi, 6);
            assert!(t.major.len() >= 3, "{lo}..{hi}: {:?}", t.major);
            let step = t.major[1] - t.major[0];
            assert!(
                [1.0, 2.0, 5.0].contains(&mantissa(step)),
                "{lo}..{hi}: step {step}"
            );
            for w in t.major.windows(2) {
                assert!(((w[1] - w[0]) / step - 1.0).abs() < 1e-9);
            }
            assert!(t.major[0] >= lo - 1e-12 && t.major[0] - lo < step + 1e-12);
            let last = *t.major.last().unwrap();
            assert!(last <= hi + 1e-12 && hi - last < step + 1e-12);
            // Labels are distinct and no longer than they need to be.
            let mut l = t.labels.clone();
            l.dedup();
            assert_eq!(l.len(), t.labels.len(), "{:?}", t.labels);
            assert!(t.labels.iter().all(|s| s.chars().count() <= 7), "{:?}", t.labels);
        }
    }

    #[test]
    fn tick_labels_read_as_round_numbers() {
        let t = linear_ticks(0.0, 0.0101, 5);
        assert_eq!(t.labels, ["0", "0.002", "0.004", "0.006", "0.008", "0.010"]);
        let t = linear_ticks(0.0, 4.518, 5);
        assert_eq!(t.labels, ["0", "1", "2", "3", "4"]);
        assert_eq!(tick_label(-0.5, 0.5), "−0.5");
        assert_eq!(tick_label(2e-5, 1e-5), "2×10⁻⁵");
        assert_eq!(tick_label(1e6, 2e5), "10⁶");
        assert_eq!(tick_label(2.5e-16, 0.1), "0");
        assert_eq!(short_number(0.0025), "0.0025");
        assert_eq!(short_number(0.0031349), "0.00313");
        assert_eq!(short_number(4.1923), "4.19");
        assert_eq!(short_number(-12.0), "−12");
        assert_eq!(short_number(1.5e-6), "1.5×10⁻⁶");
    }

    #[test]
    fn log_ticks_are_decades() {
        let t = log_ticks(-3.2, 0.4);
        assert_eq!(t.major, [-3.0, -2.0, -1.0, 0.0]);
        assert_eq!(t.labels, ["10⁻³", "10⁻²", "10⁻¹", "10⁰"]);
        // Minor ticks at 2..9 x 10^k inside the range, none on a decade.
        assert!(t
            .minor
            .iter()
            .all(|&v| (-3.2..=0.4).contains(&v) && v.fract().abs() > 1e-6));
        assert!(t.minor.iter().any(|&v| (v - 2f64.log10()).abs() < 1e-12));
        assert_eq!(t.minor.len(), 3 + 8 * 3 + 1, "{:?}", t.minor);
        // Many decades: every second one, no minor ticks.
        let t = log_ticks(-12.0, 4.0);
        assert_eq!(t.major.len(), 9);
        assert!(t.major.windows(2).all(|w| w[1] - w[0] == 2.0));
        assert!(t.minor.is_empty());
    }
}
