//! Numbers in messages, written the way a person reads them: metres with three decimals in
//! the range people work in, and the short scientific form beyond it, at most four
//! significant digits (`1e308`, not 309 digits; `2.5e-7`, not `0.000`).

use glam::DVec3;

/// `x` for a message: `0.125`, `-3.000`, `1e308`, `2.5e-7`, `NaN`, `inf`.
pub fn number(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    if a == 0.0 || (1e-3..1e6).contains(&a) {
        return format!("{x:.3}");
    }
    // the shortest form when it is short, else four significant digits
    let short = format!("{x:e}");
    if short
        .split('e')
        .next()
        .is_some_and(|m| m.trim_start_matches('-').len() <= 5)
    {
        return short;
    }
    let rounded = format!("{x:.3e}");
    match rounded.split_once('e') {
        Some((m, e)) => format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.')),
        None => rounded,
    }
}

/// `[x, y, z]` with each coordinate as [`number`] writes it.
pub fn vec3(v: DVec3) -> String {
    format!("[{}, {}, {}]", number(v.x), number(v.y), number(v.z))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_like_a_person_writes_them() {
        assert_eq!(number(0.125), "0.125");
        assert_eq!(number(-3.0), "-3.000");
        assert_eq!(number(0.0), "0.000");
        assert_eq!(number(1e308), "1e308");
        assert_eq!(number(-1.5e9), "-1.5e9");
        assert_eq!(number(2.5e-7), "2.5e-7");
        assert_eq!(number(f64::NAN), "NaN");
        assert_eq!(number(f64::INFINITY), "inf");
        assert_eq!(
            vec3(DVec3::new(1e308, 0.25, -1.0)),
            "[1e308, 0.250, -1.000]"
        );
        assert_eq!(number(f64::MAX), "1.798e308");
        assert_eq!(number(1.23456e-9), "1.235e-9");
    }
}
