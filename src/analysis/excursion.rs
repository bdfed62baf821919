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

    /// The step at `t` with position `p` (of [`Point::position`]),
    /// velocities `v`, the previous step's velocities `v_prev`: its
    /// velocity (and the previous one's) computed only where kept, as the
    /// largest sample's neighbours; the kept samples are those
    /// [`Point::sample`] gives.
    #[inline(always)]
    fn track(&mut self, t: f64, p: [f64; 2], v: &[f64], v_prev: &[f64]) {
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

/// The points' rows as dense columns, eight rows a block (the last block
/// padded with rows of zeros): block after block, in a block coordinate
/// after coordinate, the eight rows' coefficients of it (zeros where a
/// row has no term), for rows of many terms over few coordinates (a
/// reduced model's disks), where one broadcast of a coordinate serves
/// eight rows.
#[derive(Debug, Clone)]
struct DenseRows {
    n: usize,
    rows: usize,
    coefs: Vec<f64>,
    /// The rows' values, eight a block.
    sums: Vec<f64>,
}

impl DenseRows {
    /// The rows over coordinates `0..n`, or `None` where the sparse sums
    /// are cheaper (few terms a row) or a row's terms are not in
    /// ascending coordinates (its sums then not in the dense order).
    fn of(rows: &[&Row]) -> Option<Self> {
        let n = rows.iter().flat_map(|r| r.iter().map(|t| t.0 + 1)).max()?;
        let terms: usize = rows.iter().map(|r| r.len()).sum();
        let blocks = rows.len().div_ceil(8);
        let ascending = rows.iter().all(|r| r.windows(2).all(|w| w[0].0 < w[1].0));
        // a block's coordinate about eight instructions, a sparse term nine
        if !ascending || blocks * 8 * n > 9 * terms {
            return None;
        }
        let mut coefs = vec![0.0; blocks * 8 * n];
        for (r, row) in rows.iter().enumerate() {
            for &(k, c) in row.iter() {
                coefs[(r / 8 * n + k) * 8 + r % 8] = c;
            }
        }
        Some(DenseRows {
            n,
            rows: rows.len(),
            coefs,
            sums: vec![0.0; blocks * 8],
        })
    }

    /// Each row's [`row_value`] at `z`, in `sums`, or `false` (then take
    /// the sparse sums). The dense sum adds `0 z_k` where a row has no
    /// term: with `z_k` finite that is a zero, and adding a zero to a
    /// partial sum changes it only if the sum is itself a zero (its
    /// sign); so, by induction over the terms in order, each dense sum is
    /// the sparse one or both are zeros. A `z_k` that is not finite makes
    /// every dense sum not finite (each has a product with it, a NaN or
    /// an infinity). Hence `false` where a row's sum is a zero or not
    /// finite, else the same bits.
    #[inline(always)]
    fn values(&mut self, z: &[f64]) -> bool {
        let z = &z[..self.n];
        for (block, sums) in self
            .coefs
            .chunks_exact(8 * self.n)
            .zip(self.sums.chunks_exact_mut(8))
        {
            // `row_value`'s sum starts at -0.0 (`f64`'s `Sum`)
            let mut acc = [-0.0f64; 8];
            for (c, &zk) in block.chunks_exact(8).zip(z) {
                for l in 0..8 {
                    acc[l] += c[l] * zk;
                }
            }
            sums.copy_from_slice(&acc);
        }
        // a zero or an exponent of all ones, counted (no short circuit)
        let odd = |s: &f64| (*s == 0.0 || !s.to_bits() & (0x7ff << 52) == 0) as usize;
        self.sums[..self.rows].iter().map(odd).sum::<usize>() == 0
    }
}

/// A step's tracking run through [`pulp::Arch::dispatch`], so that the
/// dense rows' sums use the CPU's widest vectors: the same operations in
/// the same order, so the same bits.
struct Track<'a> {
    tracker: &'a mut Tracker,
    z: &'a [f64],
    v: &'a [f64],
    t: f64,
}

impl pulp::WithSimd for Track<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        self.tracker.track_here(self.z, self.v, self.t)
    }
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
    /// The points' position rows (disks then supports, x and y), dense,
    /// where that is cheaper.
    dense: Option<DenseRows>,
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
        let rows: Vec<&Row> = disks.iter().chain(supports).flatten().collect();
        let mut t = Tracker {
            disks: disks.iter().map(point).collect(),
            supports: supports.iter().map(point).collect(),
            profile: profile.clone(),
            v_prev: v.to_vec(),
            dense: DenseRows::of(&rows),
        };
        for p in t.disks.iter_mut().chain(t.supports.iter_mut()) {
            p.prev = p.sample(0.0, z, v);
        }
        t
    }

    /// The state `z`, `v` at time `t`: the dense rows' sums in a
    /// vectorised context, the sparse ones (a full model's rows of one
    /// term) without its dispatch.
    pub fn track(&mut self, z: &[f64], v: &[f64], t: f64) {
        if self.dense.is_none() {
            return self.track_here(z, v, t);
        }
        pulp::Arch::new().dispatch(Track {
            tracker: self,
            z,
            v,
            t,
        })
    }

    /// [`Tracker::track`] in [`Track`]'s vectorised context.
    #[inline(always)]
    fn track_here(&mut self, z: &[f64], v: &[f64], t: f64) {
        let dense = self.dense.as_mut().is_some_and(|d| d.values(z));
        let sums = self.dense.as_ref().filter(|_| dense).map(|d| &d.sums);
        let points = self.disks.iter_mut().chain(self.supports.iter_mut());
        for (i, p) in points.enumerate() {
            let at = match sums {
                Some(s) => [s[2 * i] - p.origin[0], s[2 * i + 1] - p.origin[1]],
                None => p.position(z),
            };
            p.track(t, at, v, &self.v_prev);
        }
        self.v_prev.copy_from_slice(v);
    }

    /// Each tracked point's position from its start at the last step
    /// tracked (its distance is the `hypot` of the two, left to a caller
    /// that needs it: a test against a share of the peak mostly decides
    /// without it, [`certainly_within`]), and its largest distance on the
    /// step grid so far: `(now, largest)`, the disks then the supports.
    pub fn positions(&self) -> impl Iterator<Item = ([f64; 2], f64)> + '_ {
        self.disks
            .iter()
            .chain(&self.supports)
            .map(|p| (p.prev.p, p.best_distance))
    }

    /// The largest distances on the step grid so far, when unknown: each
    /// at most its point's refined peak ([`Tracker::refined`]) at the end
    /// of any run this one goes on to, which starts from it and only
    /// takes more.
    pub fn on_grid(&self) -> RunPeaks {
        let ex = |p: &Point| Excursion {
            distance_m: p.best_distance,
            time_s: f64::NAN,
            speed_rad_s: f64::NAN,
        };
        RunPeaks {
            disks: self.disks.iter().map(ex).collect(),
            supports: self.supports.iter().map(ex).collect(),
            stopped: false,
        }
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

    // Truth: `row_value`, each row's terms summed in order (the sparse
    // sums the tracker took before its dense rows): the dense rows give
    // every row's value to the bit or decline (then the tracker takes the
    // sparse sums), and decline where a coordinate is not finite; the
    // tracker with its dense rows and without them keeps the same peaks to
    // the bit over a run of states with zeros of both signs, rows whose
    // sums end in a zero, and one infinite coordinate.
    #[test]
    fn the_dense_rows_are_the_sparse_sums_to_the_bit() {
        let value = |i: usize, k: usize| match (i * 7 + k * 3) % 13 {
            0 => 0.0,
            1 => -0.0,
            j => (j as f64 - 6.4) * 1.3f64.powi((i % 7) as i32) / (k + 1) as f64,
        };
        let n = 11;
        // nine rows (two blocks), many terms each; the last two rows
        // cancel to a zero at z = (1, 1, ...)
        let mut rows: Vec<Row> = (0..7)
            .map(|r| {
                (0..n)
                    .filter(|k| (k + r) % 4 != 0)
                    .map(|k| (k, value(k, r)))
                    .collect()
            })
            .collect();
        rows.push(vec![(0, 1.5), (3, -1.5), (10, 2.0)]);
        rows.push(vec![(1, -0.5), (2, 0.5), (9, 0.0), (10, 1.0)]);
        rows.push(vec![(4, 1.0)]);
        let refs: Vec<&Row> = rows.iter().collect();
        let mut dense = DenseRows::of(&refs).expect("many terms a row");
        let mut declined = 0;
        for case in 0..40 {
            let mut z: Vec<f64> = (0..n).map(|k| value(k + case, case % 5)).collect();
            if case % 10 == 3 {
                z = vec![1.0; n];
            }
            if case == 17 {
                z[5] = f64::INFINITY;
            }
            if !dense.values(&z) {
                declined += 1;
                continue;
            }
            assert_ne!(case, 17, "an infinite coordinate declines");
            for (r, row) in rows.iter().enumerate() {
                let sparse = row_value(row, &z);
                assert_eq!(
                    dense.sums[r].to_bits(),
                    sparse.to_bits(),
                    "case {case}, row {r}"
                );
            }
        }
        assert!(declined >= 4, "the zero sums and the infinity decline");
        // rows of one term each over many coordinates (a full model's
        // DOFs) stay sparse
        let single: Vec<Row> = (0..8).map(|k| vec![(7 * k, 1.0)]).collect();
        assert!(DenseRows::of(&single.iter().collect::<Vec<_>>()).is_none());
        // the tracker itself, dense and sparse, on the same states
        let profile = SpeedProfile::Constant(1.0);
        let points: Vec<[Row; 2]> = (0..4)
            .map(|p| [rows[2 * p].clone(), rows[2 * p + 1].clone()])
            .collect();
        let (disks, supports) = points.split_at(2);
        let z0 = vec![0.0; n];
        let mut a = Tracker::new(disks, supports, &z0, &z0, &profile);
        assert!(a.dense.is_some());
        let mut b = a.clone();
        b.dense = None;
        for step in 1..60 {
            let t = 0.01 * step as f64;
            let z: Vec<f64> = (0..n)
                .map(|k| match step % 9 {
                    4 => 1.0,
                    5 if k == 2 => f64::INFINITY,
                    _ => value(k + step, step % 3) * (1.0 + t),
                })
                .collect();
            let v: Vec<f64> = (0..n).map(|k| value(k + 2 * step, 1)).collect();
            a.track(&z, &v, t);
            b.track(&z, &v, t);
        }
        let (pa, pb) = (a.refined(), b.refined());
        for (x, y) in pa
            .disks
            .iter()
            .chain(&pa.supports)
            .zip(pb.disks.iter().chain(&pb.supports))
        {
            assert_eq!(x.distance_m.to_bits(), y.distance_m.to_bits());
            assert_eq!(x.time_s.to_bits(), y.time_s.to_bits());
        }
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
