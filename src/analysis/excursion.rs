//! The largest excursions of a transient run: how far each disk and each
//! damper's support moves from where it started (the static equilibrium,
//! for a run that starts there), and when.
//!
//! Tracked at every step, then refined between the steps around the
//! largest one by the cubic Hermite interpolant of the displacement (the
//! integrator gives displacement and velocity at both ends of a step), so
//! the peak moves continuously with the design instead of jumping from one
//! output sample to the next, as the response peaks over speed are refined
//! off the speed grid.

use super::transient::SpeedProfile;
use serde::{Deserialize, Serialize};

/// A linear combination of coordinates, `sum c_k z_k`: one physical DOF in
/// the integrator's coordinates.
pub type Row = Vec<(usize, f64)>;

/// The value of a row at `z`.
pub fn row_value(row: &Row, z: &[f64]) -> f64 {
    row.iter().map(|&(k, c)| c * z[k]).sum()
}

/// Whether `x.hypot(y) < r` for certain, from `x^2 + y^2` alone (no
/// `hypot`): below `r` by a margin (1e-12 relative) far beyond the
/// roundings of either; `false` where unsure (then ask `hypot`), and for
/// `r` so small that the squares could underflow.
pub fn certainly_within(x: f64, y: f64, r: f64) -> bool {
    let inner = r * (1.0 - 1e-12);
    r > 1e-100 && x * x + y * y < inner * inner
}

/// One largest excursion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Excursion {
    /// Distance from the start position (m).
    pub distance_m: f64,
    /// When (s).
    pub time_s: f64,
    /// Shaft speed then (rad/s).
    pub speed_rad_s: f64,
}

/// The largest excursions of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunPeaks {
    /// Per disk, in model order.
    pub disks: Vec<Excursion>,
    /// Per damper, of its support mass.
    pub supports: Vec<Excursion>,
    /// Whether the run stopped at a physical limit before its end (the
    /// peaks then cover it up to the stop).
    pub stopped: bool,
}

impl RunPeaks {
    /// The largest disk excursion (m).
    pub fn disk_max_m(&self) -> f64 {
        self.disks.iter().map(|e| e.distance_m).fold(0.0, f64::max)
    }
}

/// Position and velocity of a point at one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Sample {
    t: f64,
    p: [f64; 2],
    v: [f64; 2],
}

/// One tracked point.
#[derive(Debug, Clone)]
struct Point {
    rows: [Row; 2],
    origin: [f64; 2],
    prev: Sample,
    /// The largest sample with its neighbours (the later one once taken).
    best: Option<(Sample, Sample, Option<Sample>)>,
    best_distance: f64,
}

impl Point {
    fn sample(&self, t: f64, z: &[f64], v: &[f64]) -> Sample {
        Sample {
            t,
            p: self.position(z),
            v: self.velocity(v),
        }
    }

    fn position(&self, z: &[f64]) -> [f64; 2] {
        [
            row_value(&self.rows[0], z) - self.origin[0],
            row_value(&self.rows[1], z) - self.origin[1],
        ]
    }

    fn velocity(&self, v: &[f64]) -> [f64; 2] {
        [row_value(&self.rows[0], v), row_value(&self.rows[1], v)]
    }

    /// The step at `t` with positions `z`, velocities `v`, the previous
    /// step's velocities `v_prev`: its velocity (and the previous one's)
    /// computed only where kept, as the largest sample's neighbours; the
    /// kept samples are those [`Point::sample`] gives.
    fn track(&mut self, t: f64, z: &[f64], v: &[f64], v_prev: &[f64]) {
        let p = self.position(z);
        // `prev` holds its velocity only once it is kept
        let sample = |pt: &Point| Sample {
            t,
            p,
            v: pt.velocity(v),
        };
        if certainly_within(p[0], p[1], self.best_distance) {
            // what the test below finds, without the hypot
            if let Some((_, _, None)) = &self.best {
                let s = sample(self);
                if let Some((_, _, next)) = &mut self.best {
                    *next = Some(s);
                }
            }
            self.prev = Sample { t, p, v: [0.0; 2] };
            return;
        }
        let d = p[0].hypot(p[1]);
        if d > self.best_distance {
            let before = Sample {
                v: self.velocity(v_prev),
                ..self.prev
            };
            self.best_distance = d;
            self.best = Some((before, sample(self), None));
        } else if let Some((_, _, None)) = &self.best {
            let s = sample(self);
            if let Some((_, _, next)) = &mut self.best {
                *next = Some(s);
            }
        }
        self.prev = Sample { t, p, v: [0.0; 2] };
    }

    /// The largest distance on the cubic Hermite interpolant of the two
    /// steps around the largest sample: (distance, time).
    fn refined(&self) -> (f64, f64) {
        let Some((before, at, after)) = self.best else {
            return (0.0, self.prev.t);
        };
        let mut best = (self.best_distance, at.t);
        for (a, b) in std::iter::once((before, at)).chain(after.map(|n| (at, n))) {
            if b.t > a.t {
                let (d, t) = max_on_step(a, b);
                if d > best.0 {
                    best = (d, t);
                }
            }
        }
        best
    }
}

/// The largest distance from the origin on the cubic Hermite interpolant
/// between two samples: a coarse scan, then golden-section search on the
/// best bracket (the interpolant is smooth and the step short, so the
/// distance has one maximum near the scanned one).
fn max_on_step(a: Sample, b: Sample) -> (f64, f64) {
    let h = b.t - a.t;
    let at = |s: f64| -> f64 {
        let (s2, s3) = (s * s, s * s * s);
        let (h00, h10, h01, h11) = (
            2.0 * s3 - 3.0 * s2 + 1.0,
            s3 - 2.0 * s2 + s,
            -2.0 * s3 + 3.0 * s2,
            s3 - s2,
        );
        let x = h00 * a.p[0] + h10 * h * a.v[0] + h01 * b.p[0] + h11 * h * b.v[0];
        let y = h00 * a.p[1] + h10 * h * a.v[1] + h01 * b.p[1] + h11 * h * b.v[1];
        x.hypot(y)
    };
    const SCAN: usize = 8;
    let mut k = 0;
    for i in 1..=SCAN {
        if at(i as f64 / SCAN as f64) > at(k as f64 / SCAN as f64) {
            k = i;
        }
    }
    let (mut lo, mut hi) = (
        (k.saturating_sub(1)) as f64 / SCAN as f64,
        ((k + 1).min(SCAN)) as f64 / SCAN as f64,
    );
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut f1, mut f2) = (at(x1), at(x2));
    for _ in 0..40 {
        if f1 < f2 {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = at(x2);
        } else {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = at(x1);
        }
    }
    let s = 0.5 * (lo + hi);
    (at(s), a.t + s * h)
}

/// Tracks the disks and the damper supports of a run.
#[derive(Debug, Clone)]
pub struct Tracker {
    disks: Vec<Point>,
    supports: Vec<Point>,
    profile: SpeedProfile,
    /// The last tracked step's velocities (the points' samples keep
    /// their positions only, until one is kept).
    v_prev: Vec<f64>,
}

impl Tracker {
    /// Track `disks` and `supports` (x and y rows each) from the start state `z`, `v`.
    pub fn new(
        disks: &[[Row; 2]],
        supports: &[[Row; 2]],
        z: &[f64],
        v: &[f64],
        profile: &SpeedProfile,
    ) -> Self {
        let point = |rows: &[Row; 2]| {
            let origin = [row_value(&rows[0], z), row_value(&rows[1], z)];
            Point {
                rows: rows.clone(),
                origin,
                prev: Sample::default(),
                best: None,
                best_distance: 0.0,
            }
        };
        let mut t = Tracker {
            disks: disks.iter().map(point).collect(),
            supports: supports.iter().map(point).collect(),
            profile: profile.clone(),
            v_prev: v.to_vec(),
        };
        for p in t.disks.iter_mut().chain(t.supports.iter_mut()) {
            p.prev = p.sample(0.0, z, v);
        }
        t
    }

    /// The state `z`, `v` at time `t`.
    pub fn track(&mut self, z: &[f64], v: &[f64], t: f64) {
        for p in self.disks.iter_mut().chain(self.supports.iter_mut()) {
            p.track(t, z, v, &self.v_prev);
        }
        self.v_prev.copy_from_slice(v);
    }

    /// Each tracked point's distance from its start at the last step
    /// tracked, and its largest on the step grid so far: `(now, largest)`,
    /// the disks then the supports.
    pub fn distances(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.disks
            .iter()
            .chain(&self.supports)
            .map(|p| (p.prev.p[0].hypot(p.prev.p[1]), p.best_distance))
    }

    /// The peaks, refined between the steps.
    pub fn refined(&self) -> RunPeaks {
        let ex = |p: &Point| {
            let (d, t) = p.refined();
            Excursion {
                distance_m: d,
                time_s: t,
                speed_rad_s: self.profile.speed(t).0,
            }
        };
        RunPeaks {
            disks: self.disks.iter().map(ex).collect(),
            supports: self.supports.iter().map(ex).collect(),
            stopped: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Truth: a circle of radius 2 traced at 1 rad/s, sampled coarsely: the
    // refined peak of a point whose distance peaks between samples is the
    // exact maximum of the sampled curve's Hermite interpolant, and for
    // r(t) = 1 + cos(t - 0.3) sampled every 0.2 s it lands at t = 0.3
    // within the Hermite interpolation error (h^4).
    #[test]
    fn the_peak_between_two_steps() {
        let profile = SpeedProfile::Constant(1.0);
        let rows: [Row; 2] = [vec![(0, 1.0)], vec![(1, 1.0)]];
        let pos = |t: f64| {
            let r = 1.0 + (t - 0.3).cos();
            [r, 0.0]
        };
        let vel = |t: f64| [-(t - 0.3).sin(), 0.0];
        let mut tr = Tracker::new(
            std::slice::from_ref(&rows),
            &[],
            &[0.0, 0.0],
            &[0.0, 0.0],
            &profile,
        );
        for k in 1..20 {
            let t = 0.2 * k as f64 - 0.1;
            let (p, v) = (pos(t), vel(t));
            tr.track(&p, &v, t);
        }
        let peak = tr.refined().disks[0];
        assert!((peak.time_s - 0.3).abs() < 2e-3, "{peak:?}");
        assert!((peak.distance_m - 2.0).abs() < 1e-5, "{peak:?}");
    }

    // Truth: the refined peak is the largest sample's distance or the
    // maximum of the Hermite interpolants on its two steps, with the
    // positions and velocities the run gave at those three steps. A
    // spiral that grows with a wobble sets a new largest sample many
    // times (each then needs the step before's velocity), and two points
    // with different rows track the same state.
    #[test]
    fn the_peak_uses_the_velocities_of_its_own_steps() {
        let profile = SpeedProfile::Constant(1.0);
        let disk: [Row; 2] = [vec![(0, 1.0), (2, 0.5)], vec![(1, 1.0)]];
        let support: [Row; 2] = [vec![(2, 1.0)], vec![(0, -0.25), (1, 0.75)]];
        let z = |t: f64| {
            let r = t * (1.0 + 0.3 * (5.0 * t).sin());
            [r * t.cos(), r * t.sin(), 0.2 * (3.0 * t).cos()]
        };
        let dz = |t: f64| {
            let h = 1e-6;
            let (a, b) = (z(t + h), z(t - h));
            [0, 1, 2].map(|i| (a[i] - b[i]) / (2.0 * h))
        };
        let (z0, v0) = (z(0.0), dz(0.0));
        let mut tr = Tracker::new(
            std::slice::from_ref(&disk),
            std::slice::from_ref(&support),
            &z0,
            &v0,
            &profile,
        );
        let mut samples = vec![(0.0, z0, v0)];
        for k in 1..200 {
            let t = 0.05 * k as f64;
            let (zk, vk) = (z(t), dz(t));
            tr.track(&zk, &vk, t);
            samples.push((t, zk, vk));
        }
        let peaks = tr.refined();
        for (rows, got) in [(&disk, peaks.disks[0]), (&support, peaks.supports[0])] {
            let origin = [row_value(&rows[0], &z0), row_value(&rows[1], &z0)];
            let at = |i: usize| {
                let (t, zi, vi) = &samples[i];
                Sample {
                    t: *t,
                    p: [
                        row_value(&rows[0], zi) - origin[0],
                        row_value(&rows[1], zi) - origin[1],
                    ],
                    v: [row_value(&rows[0], vi), row_value(&rows[1], vi)],
                }
            };
            let dist = |i: usize| {
                let s = at(i);
                s.p[0].hypot(s.p[1])
            };
            // the first of the largest samples, as the tracker keeps it
            let best = (1..samples.len()).fold(1, |b, i| if dist(i) > dist(b) { i } else { b });
            let mut expect = (dist(best), at(best).t);
            for (a, b) in [(best - 1, best), (best, best + 1)] {
                if b < samples.len() {
                    let (d, t) = max_on_step(at(a), at(b));
                    if d > expect.0 {
                        expect = (d, t);
                    }
                }
            }
            assert_eq!(
                got.distance_m.to_bits(),
                expect.0.to_bits(),
                "{got:?} {expect:?}"
            );
            assert_eq!(got.time_s.to_bits(), expect.1.to_bits());
        }
    }
}
