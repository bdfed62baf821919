//! Unit conversions at the edges. Everything inside the crate is SI (rad/s,
//! m, N); rpm, Hz, mm and um appear only in what is read from or written for
//! people, in names that say so (`speed_rpm`, `gap_mm`). Each conversion is
//! one multiplication or division, always the same one, so a value that goes
//! out and comes back is the same number wherever it is converted. What goes
//! out to people is [`tidy`]: a file's 4000 rpm comes back as 4000, not as
//! 3999.9999999999995, the last bit of the two roundings it went through.

use std::f64::consts::PI;

/// rpm to rad/s.
pub fn rpm_to_rad_s(rpm: f64) -> f64 {
    rpm * PI / 30.0
}

/// rad/s to rpm.
pub fn rad_s_to_rpm(rad_s: f64) -> f64 {
    tidy(rad_s * 30.0 / PI)
}

/// rad/s to Hz.
pub fn rad_s_to_hz(rad_s: f64) -> f64 {
    tidy(rad_s / (2.0 * PI))
}

/// Hz to rad/s.
pub fn hz_to_rad_s(hz: f64) -> f64 {
    2.0 * PI * hz
}

/// mm to m.
pub fn mm_to_m(mm: f64) -> f64 {
    mm * 1e-3
}

/// m to mm.
pub fn m_to_mm(m: f64) -> f64 {
    tidy(m * 1e3)
}

/// um to m.
pub fn um_to_m(um: f64) -> f64 {
    um * 1e-6
}

/// m to um.
pub fn m_to_um(m: f64) -> f64 {
    tidy(m * 1e6)
}

/// mm^2 to m^2.
pub fn mm2_to_m2(mm2: f64) -> f64 {
    mm2 * 1e-6
}

/// A/mm^2 to A/m^2.
pub fn a_per_mm2_to_a_per_m2(a_per_mm2: f64) -> f64 {
    a_per_mm2 * 1e6
}

/// A/m^2 to A/mm^2.
pub fn a_per_m2_to_a_per_mm2(a_per_m2: f64) -> f64 {
    tidy(a_per_m2 * 1e-6)
}

/// GPa to Pa.
pub fn gpa_to_pa(gpa: f64) -> f64 {
    gpa * 1e9
}

/// Pa to GPa.
pub fn pa_to_gpa(pa: f64) -> f64 {
    tidy(pa * 1e-9)
}

/// mH to H.
pub fn mh_to_h(mh: f64) -> f64 {
    mh * 1e-3
}

/// H to mH.
pub fn h_to_mh(h: f64) -> f64 {
    tidy(h * 1e3)
}

/// `x`, or the number of 12 significant digits within 4 ulps of it: the
/// round-off of a conversion taken off what is written for people, and
/// nothing more (a computed value is 4 ulps from such a number about once in
/// 2500).
pub fn tidy(x: f64) -> f64 {
    if !x.is_finite() || x == 0.0 {
        return x;
    }
    let e = x.abs().log10().floor() as i32;
    if e.abs() > 280 {
        return x;
    }
    let scale = 10f64.powi(11 - e);
    let s = (x * scale).round() / scale;
    if (s - x).abs() <= 4.0 * f64::EPSILON * x.abs() {
        s
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Truth: 60 rpm is one revolution per second, 2 pi rad/s, 1 Hz.
    #[test]
    fn one_revolution_per_second() {
        assert!((rpm_to_rad_s(60.0) - 2.0 * PI).abs() < 1e-15);
        assert!((rad_s_to_rpm(2.0 * PI) - 60.0).abs() < 1e-12);
        assert!((rad_s_to_hz(2.0 * PI) - 1.0).abs() < 1e-15);
        assert!((hz_to_rad_s(1.0) - 2.0 * PI).abs() < 1e-15);
        assert_eq!(m_to_mm(mm_to_m(0.5)), 0.5);
        assert_eq!(m_to_um(um_to_m(10.0)), 10.0);
    }

    // Truth: a round number read from a file and written back is the same
    // number (the decimal the user typed), whatever the conversions' last
    // bits; a value that is not 4 ulps from a 12-digit decimal is untouched.
    #[test]
    fn round_trips_give_back_what_was_read() {
        for rpm in [2000.0, 2500.0, 4000.0, 4500.0, 1234.5, 0.25, 60000.0] {
            assert_eq!(rad_s_to_rpm(rpm_to_rad_s(rpm)), rpm);
        }
        for um in [1100.0, 20.0, 0.3, 300.0, 1e-3] {
            assert_eq!(m_to_um(um_to_m(um)), um);
        }
        for mm in [0.3, 2.0, 1.7, 25.4] {
            assert_eq!(m_to_mm(mm_to_m(mm)), mm);
        }
        assert_eq!(rad_s_to_hz(hz_to_rad_s(47.0)), 47.0);
        let computed = 2820.3485476130045_f64;
        assert_eq!(tidy(computed), computed);
        assert_eq!(tidy(-0.0010999999999999998), -0.0011);
        assert_eq!(tidy(f64::MIN_POSITIVE), f64::MIN_POSITIVE);
        assert!(tidy(f64::NAN).is_nan());
    }
}
