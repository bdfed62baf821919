//! Post-processing of time histories: steady-state orbit figures and
//! amplitude spectra (FFT).

use rustfft::{num_complex::Complex, FftPlanner};
use serde::Serialize;

/// One spectral line.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Line {
    /// Frequency (Hz).
    pub freq_hz: f64,
    /// 0-peak amplitude (in the signal's unit).
    pub amp: f64,
}

/// Single-sided amplitude spectrum of `x` sampled at `dt`, mean removed,
/// Hann window (amplitudes corrected for it).
pub fn amplitude_spectrum(x: &[f64], dt: f64) -> Vec<Line> {
    let n = x.len();
    if n < 4 {
        return Vec::new();
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let w: Vec<f64> = (0..n)
        .map(|k| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * k as f64 / (n - 1) as f64).cos())
        .collect();
    let gain: f64 = w.iter().sum();
    let mut buf: Vec<Complex<f64>> = x
        .iter()
        .zip(&w)
        .map(|(v, wk)| Complex::new((v - mean) * wk, 0.0))
        .collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    (0..n / 2)
        .map(|k| Line {
            freq_hz: k as f64 / (n as f64 * dt),
            amp: 2.0 * buf[k].norm() / gain,
        })
        .collect()
}

/// The `count` largest local maxima of a spectrum, by amplitude.
pub fn peaks(spec: &[Line], count: usize) -> Vec<Line> {
    let mut p: Vec<Line> = (1..spec.len().saturating_sub(1))
        .filter(|&k| spec[k].amp >= spec[k - 1].amp && spec[k].amp > spec[k + 1].amp)
        .map(|k| spec[k])
        .collect();
    p.sort_by(|a, b| {
        b.amp
            .total_cmp(&a.amp)
            .then(a.freq_hz.total_cmp(&b.freq_hz))
    });
    p.truncate(count);
    p
}

/// Steady-state figures of an orbit `(x, y)` sampled at times `t` over a
/// window, at constant speed `omega` (rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OrbitFigures {
    /// Mean x (m).
    pub mean_x_m: f64,
    /// Mean y (m), the static sag included.
    pub mean_y_m: f64,
    /// Major semi-axis of the least-squares once-per-revolution orbit (m).
    pub one_x_major_m: f64,
    /// Largest distance from the mean (m).
    pub r_max_m: f64,
}

/// Least-squares fit of `x = c + a cos(wt) + b sin(wt)` per axis.
pub fn orbit_figures(t: &[f64], x: &[f64], y: &[f64], omega: f64) -> OrbitFigures {
    let fit = |s: &[f64]| -> (f64, faer::c64) {
        // normal equations of the 3-parameter fit
        let mut ata = [[0.0; 3]; 3];
        let mut atb = [0.0; 3];
        for (ti, si) in t.iter().zip(s) {
            let row = [1.0, (omega * ti).cos(), (omega * ti).sin()];
            for r in 0..3 {
                atb[r] += row[r] * si;
                for c in 0..3 {
                    ata[r][c] += row[r] * row[c];
                }
            }
        }
        let m = nalgebra::Matrix3::from_fn(|r, c| ata[r][c]);
        let sol = m
            .lu()
            .solve(&nalgebra::Vector3::new(atb[0], atb[1], atb[2]))
            .unwrap_or_default();
        // a cos + b sin = Re((a - i b) e^{i w t})
        (sol[0], faer::c64::new(sol[1], -sol[2]))
    };
    let (mx, ax) = fit(x);
    let (my, ay) = fit(y);
    // the fitted constants, not plain means: a window of a non-integer
    // number of revolutions biases the plain mean
    let (mean_x, mean_y) = (mx, my);
    let r_max = x
        .iter()
        .zip(y)
        .map(|(a, b)| ((a - mean_x).powi(2) + (b - mean_y).powi(2)).sqrt())
        .fold(0.0, f64::max);
    OrbitFigures {
        mean_x_m: mean_x,
        mean_y_m: mean_y,
        one_x_major_m: super::orbit_major(ax, ay),
        r_max_m: r_max,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Truth: a sampled sine of known frequency and amplitude, and a known
    // ellipse for the once-per-revolution fit.
    #[test]
    fn spectrum_and_fit_of_known_signals() {
        let dt = 1e-4;
        let t: Vec<f64> = (0..8000).map(|k| k as f64 * dt).collect();
        let x: Vec<f64> = t
            .iter()
            .map(|t| 2.0 + 3.0 * (2.0 * std::f64::consts::PI * 125.0 * t).sin())
            .collect();
        let s = amplitude_spectrum(&x, dt);
        let p = peaks(&s, 1)[0];
        assert!(
            (p.freq_hz - 125.0).abs() < 1.5 && (p.amp - 3.0).abs() < 0.05,
            "{p:?}"
        );
        let w = 300.0;
        let xs: Vec<f64> = t.iter().map(|t| 1.0 + 3.0 * (w * t).cos()).collect();
        let ys: Vec<f64> = t.iter().map(|t| -2.0 + 1.0 * (w * t).sin()).collect();
        let f = orbit_figures(&t, &xs, &ys, w);
        assert!((f.one_x_major_m - 3.0).abs() < 1e-9 && (f.r_max_m - 3.0).abs() < 1e-3);
        assert!((f.mean_y_m + 2.0).abs() < 1e-9 && (f.mean_x_m - 1.0).abs() < 1e-9);
    }
}
