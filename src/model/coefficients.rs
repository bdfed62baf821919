//! Speed-dependent linear coefficients (fluid-film bearings, seals), as
//! tables over speed interpolated the way ROSS interpolates them: one
//! value is constant, two are joined linearly, three by a quadratic, four
//! or more by the interpolating not-a-knot cubic spline. ROSS 2.3 fits
//! four or more with FITPACK's smoothing spline (scipy's
//! `UnivariateSpline`, smoothing factor = number of points, in the
//! coefficient's SI unit): for large coefficients (stiffness in N/m) that is
//! the interpolating spline to 1e-8..4e-5, for small ones (damping of a
//! few hundred N s/m) it no longer passes through the points; samd-opt
//! keeps the table's values. Outside the table the end pieces are
//! extrapolated, as ROSS does.

/// One coefficient against speed.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    xs: Vec<f64>,
    ys: Vec<f64>,
    /// Second derivatives at the knots (cubic spline), or the quadratic's
    /// coefficients `[c0, c1, c2]` (three points).
    m: Vec<f64>,
}

impl Curve {
    /// The curve through `(xs, ys)`; `xs` strictly increasing, same length
    /// as `ys`, at least one point (the caller validates).
    pub fn new(xs: &[f64], ys: &[f64]) -> Self {
        let n = xs.len();
        let m = match n {
            0..=2 => Vec::new(),
            3 => {
                // Newton form of the parabola, expanded
                let (x0, x1, x2) = (xs[0], xs[1], xs[2]);
                let d01 = (ys[1] - ys[0]) / (x1 - x0);
                let d12 = (ys[2] - ys[1]) / (x2 - x1);
                let c2 = (d12 - d01) / (x2 - x0);
                let c1 = d01 - c2 * (x0 + x1);
                let c0 = ys[0] - c1 * x0 - c2 * x0 * x0;
                vec![c0, c1, c2]
            }
            _ => not_a_knot(xs, ys),
        };
        Curve {
            xs: xs.to_vec(),
            ys: ys.to_vec(),
            m,
        }
    }

    /// The value at `x`.
    pub fn at(&self, x: f64) -> f64 {
        let (xs, ys) = (&self.xs, &self.ys);
        match xs.len() {
            0 => 0.0,
            1 => ys[0],
            2 => ys[0] + (ys[1] - ys[0]) * (x - xs[0]) / (xs[1] - xs[0]),
            3 => self.m[0] + x * (self.m[1] + x * self.m[2]),
            n => {
                // the piece holding x; the end pieces beyond the table
                let i = xs[1..n - 1].partition_point(|&k| k <= x);
                let h = xs[i + 1] - xs[i];
                let (a, b) = (xs[i + 1] - x, x - xs[i]);
                let (mi, mj) = (self.m[i], self.m[i + 1]);
                mi * a.powi(3) / (6.0 * h)
                    + mj * b.powi(3) / (6.0 * h)
                    + (ys[i] / h - mi * h / 6.0) * a
                    + (ys[i + 1] / h - mj * h / 6.0) * b
            }
        }
    }

    /// The values at the knots.
    pub fn ys(&self) -> &[f64] {
        &self.ys
    }
}

/// Second derivatives of the not-a-knot cubic spline through 4+ points.
fn not_a_knot(xs: &[f64], ys: &[f64]) -> Vec<f64> {
    let n = xs.len();
    let h: Vec<f64> = xs.windows(2).map(|w| w[1] - w[0]).collect();
    let mut a = nalgebra::DMatrix::<f64>::zeros(n, n);
    let mut r = nalgebra::DVector::<f64>::zeros(n);
    // the third derivative is continuous across the second and the
    // second-last knots
    a[(0, 0)] = h[1];
    a[(0, 1)] = -(h[0] + h[1]);
    a[(0, 2)] = h[0];
    a[(n - 1, n - 3)] = h[n - 2];
    a[(n - 1, n - 2)] = -(h[n - 3] + h[n - 2]);
    a[(n - 1, n - 1)] = h[n - 3];
    for i in 1..n - 1 {
        a[(i, i - 1)] = h[i - 1];
        a[(i, i)] = 2.0 * (h[i - 1] + h[i]);
        a[(i, i + 1)] = h[i];
        r[i] = 6.0 * ((ys[i + 1] - ys[i]) / h[i] - (ys[i] - ys[i - 1]) / h[i - 1]);
    }
    a.lu()
        .solve(&r)
        .map_or_else(|| vec![0.0; n], |v| v.iter().copied().collect())
}

/// A 2x2 coefficient matrix `[[xx, xy], [yx, yy]]`.
pub type Matrix2 = [[f64; 2]; 2];

/// One row of a coefficient table: speed (rad/s), stiffness (N/m), damping (N s/m).
pub type TableEntry = (f64, Matrix2, Matrix2);

/// Stiffness and damping of a linear link against shaft speed.
#[derive(Debug, Clone, PartialEq)]
pub struct CoefficientTable {
    /// Table speeds (rad/s), ascending.
    pub speeds_rad_s: Vec<f64>,
    k: [[Curve; 2]; 2],
    c: [[Curve; 2]; 2],
}

impl CoefficientTable {
    /// A table from per-speed matrices (stiffness N/m, damping N s/m).
    pub fn new(speeds_rad_s: &[f64], k: &[Matrix2], c: &[Matrix2]) -> Self {
        let curve = |m: &[Matrix2], i: usize, j: usize| {
            Curve::new(speeds_rad_s, &m.iter().map(|v| v[i][j]).collect::<Vec<_>>())
        };
        let both = |m: &[Matrix2]| {
            [
                [curve(m, 0, 0), curve(m, 0, 1)],
                [curve(m, 1, 0), curve(m, 1, 1)],
            ]
        };
        CoefficientTable {
            speeds_rad_s: speeds_rad_s.to_vec(),
            k: both(k),
            c: both(c),
        }
    }

    /// Stiffness and damping at `speed_rad_s`.
    pub fn at(&self, speed_rad_s: f64) -> (Matrix2, Matrix2) {
        let eval = |m: &[[Curve; 2]; 2]| {
            [
                [m[0][0].at(speed_rad_s), m[0][1].at(speed_rad_s)],
                [m[1][0].at(speed_rad_s), m[1][1].at(speed_rad_s)],
            ]
        };
        (eval(&self.k), eval(&self.c))
    }

    /// The table's entries: per speed, stiffness and damping.
    pub fn entries(&self) -> Vec<TableEntry> {
        self.speeds_rad_s
            .iter()
            .enumerate()
            .map(|(s, &w)| {
                let pick = |m: &[[Curve; 2]; 2]| {
                    [
                        [m[0][0].ys()[s], m[0][1].ys()[s]],
                        [m[1][0].ys()[s], m[1][1].ys()[s]],
                    ]
                };
                (w, pick(&self.k), pick(&self.c))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spline_reproduces_cubics_and_interpolates() {
        // truth: a not-a-knot spline reproduces any cubic exactly, in and
        // beyond the table; a parabola through three points is exact for a
        // quadratic; two points are a straight line
        let f = |x: f64| 2.0 - 0.5 * x + 0.3 * x * x - 0.01 * x.powi(3);
        let xs = [0.0, 1.0, 2.5, 4.0, 7.0, 8.0];
        let ys: Vec<f64> = xs.iter().map(|&x| f(x)).collect();
        let c = Curve::new(&xs, &ys);
        for x in [-1.0, 0.0, 0.7, 3.3, 7.9, 9.5] {
            assert!(
                (c.at(x) - f(x)).abs() < 1e-10,
                "{x}: {} vs {}",
                c.at(x),
                f(x)
            );
        }
        let q = |x: f64| 1.0 + 2.0 * x - 3.0 * x * x;
        let c3 = Curve::new(&[1.0, 2.0, 4.0], &[q(1.0), q(2.0), q(4.0)]);
        assert!((c3.at(3.0) - q(3.0)).abs() < 1e-12 && (c3.at(5.0) - q(5.0)).abs() < 1e-10);
        let c2 = Curve::new(&[1.0, 3.0], &[10.0, 20.0]);
        assert_eq!(c2.at(2.0), 15.0);
        assert_eq!(c2.at(5.0), 30.0);
        // a spline through data that is not a cubic still passes its knots
        let ys2 = [1.0, 4.0, -2.0, 0.5, 3.0, 3.0];
        let c = Curve::new(&xs, &ys2);
        for (x, y) in xs.iter().zip(ys2) {
            assert!((c.at(*x) - y).abs() < 1e-12);
        }
    }
}
