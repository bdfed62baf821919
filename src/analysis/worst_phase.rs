//! The worst relative phases of the disks' unbalances.
//!
//! With disk `d` alone giving a point the amplitudes `(X_d, Y_d)`, the
//! orbit's forward and backward parts are `f_d = (X_d + i Y_d) / 2` and
//! `b_d = (X_d - i Y_d) / 2`; at phases `phi_d` the orbit has
//! `f = sum e^{i phi_d} f_d`, `b = sum e^{i phi_d} b_d` and major semi-axis
//! `|f| + |b|`. Since `|w| = max_t Re(e^{-i t} w)`,
//! `max_phi (|f| + |b|) = max_{a, c} sum_d max_phi_d Re(e^{i phi_d} (e^{-i a} f_d + e^{-i c} b_d))
//! = max_D g(D)`, `g(D) = sum_d |f_d + e^{i D} b_d|`: one angle, whatever
//! the number of disks. For an isotropic rotor (`b_d = 0`) it is
//! `sum_d |f_d|`.
//!
//! Each term `|f_d + e^{iD} b_d|` is Lipschitz in `D` with constant
//! `min(|f_d|, |b_d|)` (its derivative is at most `|b_d|` in modulus, and it
//! equals `|e^{-iD} f_d + b_d|`), kinks included. A Piyavskii-Shubert
//! search with that constant brackets the global maximum to a relative
//! [`CERTIFIED`]; golden-section searches in every interval still able to
//! hold it then polish it to round-off.

use faer::c64;

/// The global search stops when no interval can hold a value above the
/// best sample by more than this fraction of it: the guaranteed accuracy
/// before the polish.
pub const CERTIFIED: f64 = 1e-3;

/// The worst phases at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorstPhase {
    /// The largest major semi-axis over all phases (m).
    pub major_m: f64,
    /// The maximising angle `D` (rad).
    pub delta_rad: f64,
}

fn parts(x: c64, y: c64) -> (c64, c64) {
    let i = c64::new(0.0, 1.0);
    ((x + i * y) * 0.5, (x - i * y) * 0.5)
}

/// `r_d(D) = f_d + e^{iD} b_d` for disk `d` alone at `(x, y)`.
fn term(x: c64, y: c64, delta: f64) -> c64 {
    let (f, b) = parts(x, y);
    f + c64::from_polar(1.0, delta) * b
}

fn g(fb: &[(c64, c64)], delta: f64) -> f64 {
    let e = c64::from_polar(1.0, delta);
    fb.iter().map(|&(f, b)| (f + e * b).norm()).sum()
}

/// The maximum of `g` on `[a, b]` by golden section (a local search: exact
/// where `g` is unimodal on the interval).
fn golden(fb: &[(c64, c64)], mut a: f64, mut b: f64) -> (f64, f64) {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (b - r * (b - a), a + r * (b - a));
    let (mut gc, mut gd) = (g(fb, c), g(fb, d));
    while b - a > 1e-12 * (1.0 + a.abs().max(b.abs())) {
        if gc >= gd {
            (b, d, gd) = (d, c, gc);
            c = b - r * (b - a);
            gc = g(fb, c);
        } else {
            (a, c, gc) = (c, d, gd);
            d = a + r * (b - a);
            gd = g(fb, d);
        }
    }
    if gc >= gd {
        (c, gc)
    } else {
        (d, gd)
    }
}

/// The worst phases for the single-disk amplitudes `xy[d] = (X_d, Y_d)` of
/// one point: the global maximum of `g` (module docs).
pub fn worst_phase(xy: &[(c64, c64)]) -> WorstPhase {
    let fb: Vec<(c64, c64)> = xy.iter().map(|&(x, y)| parts(x, y)).collect();
    let lip: f64 = fb.iter().map(|(f, b)| f.norm().min(b.norm())).sum();
    let scale: f64 = fb.iter().map(|(f, b)| f.norm() + b.norm()).sum();
    if !(lip > 1e-14 * scale) {
        // every term constant (circular or straight orbits): g(0) is the max
        return WorstPhase {
            major_m: g(&fb, 0.0),
            delta_rad: 0.0,
        };
    }
    let tau = 2.0 * std::f64::consts::PI;
    let n0 = 8;
    let mut pts: Vec<(f64, f64)> = (0..=n0)
        .map(|k| {
            let t = tau * k as f64 / n0 as f64;
            (t, g(&fb, t))
        })
        .collect();
    let bound = |(a, ga): (f64, f64), (b, gb): (f64, f64)| 0.5 * (ga + gb + lip * (b - a));
    let mut best = pts.iter().map(|p| p.1).fold(0.0, f64::max);
    // samples kept in order; split the interval of the largest bound at the
    // crossing of its two Lipschitz cones until none can beat the best
    for _ in 0..2000 {
        let (k, u) = (0..pts.len() - 1)
            .map(|k| (k, bound(pts[k], pts[k + 1])))
            .fold((0, f64::NEG_INFINITY), |m, x| if x.1 > m.1 { x } else { m });
        if u - best <= CERTIFIED * best {
            break;
        }
        let ((a, ga), (b, gb)) = (pts[k], pts[k + 1]);
        let t = (0.5 * (a + b) + 0.5 * (gb - ga) / lip).clamp(a, b);
        let gt = g(&fb, t);
        best = best.max(gt);
        pts.insert(k + 1, (t, gt));
    }
    // polish in every run of intervals that may still hold the maximum
    let mut out = WorstPhase {
        major_m: 0.0,
        delta_rad: 0.0,
    };
    for &(t, v) in &pts {
        if v > out.major_m {
            out = WorstPhase {
                major_m: v,
                delta_rad: t,
            };
        }
    }
    let live: Vec<bool> = (0..pts.len() - 1)
        .map(|k| bound(pts[k], pts[k + 1]) >= best)
        .collect();
    let mut k = 0;
    while k < live.len() {
        if !live[k] {
            k += 1;
            continue;
        }
        let start = k;
        while k < live.len() && live[k] {
            k += 1;
        }
        let (t, v) = golden(&fb, pts[start].0, pts[k].0);
        if v > out.major_m {
            out = WorstPhase {
                major_m: v,
                delta_rad: t,
            };
        }
    }
    out
}

impl WorstPhase {
    /// The phases (rad) that realise the worst orbit: `phi_d = -arg r_d(D)`
    /// (every term adds in phase), less disk 0's, so that disk 0 is at 0 as
    /// in the fixed-phase cases (a common phase changes no orbit's size).
    pub fn phases_rad(&self, xy: &[(c64, c64)]) -> Vec<f64> {
        let first = xy
            .first()
            .map_or(0.0, |&(x, y)| term(x, y, self.delta_rad).arg());
        xy.iter()
            .map(|&(x, y)| first - term(x, y, self.delta_rad).arg())
            .collect()
    }

    /// The worst orbit's amplitudes `(X, Y)` at the point: the single-disk
    /// ones summed at [`WorstPhase::phases_rad`].
    pub fn orbit(&self, xy: &[(c64, c64)]) -> (c64, c64) {
        self.phases_rad(xy).iter().zip(xy).fold(
            (c64::new(0.0, 0.0), c64::new(0.0, 0.0)),
            |(sx, sy), (&p, &(x, y))| {
                let e = c64::from_polar(1.0, p);
                (sx + e * x, sy + e * y)
            },
        )
    }

    /// The derivatives of the worst major semi-axis with respect to each
    /// disk's amplitudes at the maximising angle (envelope theorem):
    /// `d major = sum_d Re(gx_d dX_d + gy_d dY_d)`.
    pub fn gradients(&self, xy: &[(c64, c64)]) -> Vec<(c64, c64)> {
        let e = c64::from_polar(1.0, self.delta_rad);
        let one = c64::new(1.0, 0.0);
        let i = c64::new(0.0, 1.0);
        xy.iter()
            .map(|&(x, y)| {
                let r = term(x, y, self.delta_rad);
                let n = r.norm();
                if n > 0.0 {
                    let u = r.conj() / n;
                    (u * (one + e) * 0.5, u * i * (one - e) * 0.5)
                } else {
                    (c64::new(0.0, 0.0), c64::new(0.0, 0.0))
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::orbit_major;

    // Truth: one disk alone has no relative phase: its orbit's major
    // semi-axis |f| + |b| is the worst.
    #[test]
    fn one_disk_is_its_own_orbit() {
        let xy = [(c64::new(3.0, 0.5), c64::new(-0.2, -1.0))];
        let w = worst_phase(&xy);
        assert!((w.major_m - orbit_major(xy[0].0, xy[0].1)).abs() < 1e-12 * w.major_m);
    }

    // Truth: the realised orbit (the single-disk ones summed at the
    // returned phases) has the returned major semi-axis.
    #[test]
    fn realised_orbit_has_the_worst_major() {
        let xy = [
            (c64::new(1.0, 0.2), c64::new(0.1, -0.4)),
            (c64::new(-0.3, 0.7), c64::new(0.9, 0.0)),
            (c64::new(0.2, -0.1), c64::new(0.05, 0.3)),
        ];
        let w = worst_phase(&xy);
        let (x, y) = w.orbit(&xy);
        assert!((orbit_major(x, y) - w.major_m).abs() < 1e-12 * w.major_m);
    }
}
