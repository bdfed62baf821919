//! Campbell diagram with branches tracked by MAC, critical speeds as the
//! roots of `w_branch(Omega) - Omega`, and the instability onset as the root
//! of the growth rate; every eigenvalue the full model's.

use super::modal::{
    mac_with_norms, mode_near, modes_from_level, norm_sqr, verified_from, EigenAccuracy,
    ModalResult, Mode, Whirl, UNSTABLE_GROWTH,
};
use super::shape::ModeShape;
use super::LinearSystem;
use crate::error::AnalysisError;
use crate::units::{rad_s_to_rpm, rpm_to_rad_s};
use argmin::core::{CostFunction, Executor, State};
use argmin::solver::brent::BrentRoot;
use rayon::prelude::*;
use serde::Serialize;

/// One tracked branch: the same mode followed across speeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Branch {
    /// 1-based number, by frequency at the lowest speed.
    pub mode: usize,
    /// Damped frequency at each speed (rad/s).
    pub frequency_rad_s: Vec<f64>,
    /// Damping ratio at each speed.
    pub damping_ratio: Vec<f64>,
    /// Whirl at each speed.
    pub whirl: Vec<Whirl>,
    /// Mode shape at each speed (kept for the critical-speed search).
    #[serde(skip)]
    pub shapes: Vec<Vec<faer::c64>>,
}

/// A Campbell diagram.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Campbell {
    /// Speeds (rad/s).
    pub speeds_rad_s: Vec<f64>,
    /// Tracked branches.
    pub branches: Vec<Branch>,
    /// Largest real part over all speeds (1/s).
    pub max_real_part: f64,
    /// Largest relative growth `Re / |lambda|` over all speeds.
    pub max_growth: f64,
    /// The speed at which the first eigenvalue starts to grow (rad/s), if
    /// any: the root of the largest growth rate `Re / |lambda|` between the
    /// last stable and the first unstable grid speed (the first speed itself
    /// when the rotor is unstable there).
    pub onset_rad_s: Option<f64>,
    /// How the eigenvalues were found and how accurate they are, over all
    /// speeds; `verified` means a wider basis confirmed the basis level at
    /// the first and the last speed.
    pub accuracy: EigenAccuracy,
}

/// A crossing of a branch with the 1x line.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CriticalSpeed {
    /// Speed (rad/s).
    pub speed_rad_s: f64,
    /// Whirl of the mode at the crossing.
    pub whirl: Whirl,
    /// Branch number.
    pub mode: usize,
    /// Damping ratio at the crossing.
    pub damping_ratio: f64,
    /// The mode's shape at the crossing: the branch's own mode, followed
    /// by MAC from the Campbell grid to the root.
    #[serde(skip)]
    pub shape: ModeShape,
}

impl CriticalSpeed {
    /// Speed (rpm).
    pub fn speed_rpm(&self) -> f64 {
        rad_s_to_rpm(self.speed_rad_s)
    }
}

/// Settings of a Campbell run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CampbellSettings {
    /// Number of branches tracked.
    pub branches: usize,
}

impl Default for CampbellSettings {
    fn default() -> Self {
        CampbellSettings { branches: 12 }
    }
}

/// The MAC of every mode at one speed (`previous`) with every mode at the
/// next (`current`), row by previous mode: what the tracking compares, each
/// value [`mac_with_norms`] of the two shapes (the same bits as comparing
/// the branches' copies of them), two current modes a pass over the
/// previous shape.
fn mac_table(previous: &[Mode], current: &[Mode]) -> Vec<f64> {
    let norms: Vec<f64> = current.iter().map(|m| norm_sqr(&m.shape)).collect();
    let mut out = Vec::with_capacity(previous.len() * current.len());
    for p in previous {
        let pn = norm_sqr(&p.shape);
        let mut k = 0;
        while k + 1 < current.len() {
            let (a, b) = mac_pair(
                &p.shape,
                pn,
                (&current[k].shape, norms[k]),
                (&current[k + 1].shape, norms[k + 1]),
            );
            out.push(a);
            out.push(b);
            k += 2;
        }
        if k < current.len() {
            out.push(mac_with_norms(&p.shape, pn, &current[k].shape, norms[k]));
        }
    }
    out
}

/// [`mac_with_norms`] of `a` with two shapes, each sum in its order: two
/// independent chains of additions in one pass.
fn mac_pair(
    a: &[faer::c64],
    aa: f64,
    (b, bb): (&[faer::c64], f64),
    (c, cc): (&[faer::c64], f64),
) -> (f64, f64) {
    debug_assert!(a.len() == b.len() && a.len() == c.len());
    let zero = faer::c64::new(0.0, 0.0);
    let (ab, ac) = a
        .iter()
        .zip(b.iter().zip(c))
        .fold((zero, zero), |(s, t), (x, (y, z))| {
            (s + x.conj() * y, t + x.conj() * z)
        });
    let mac = |p: faer::c64, pp: f64| {
        if aa == 0.0 || pp == 0.0 {
            0.0
        } else {
            p.norm_sqr() / (aa * pp)
        }
    };
    (mac(ab, bb), mac(ac, cc))
}

/// Greedy MAC assignment: for each branch (its mode `previous[b]` at the
/// last speed, of frequency `prev_freq[b]`) the best unused current mode,
/// the MACs from [`mac_table`] (`macs`, row by mode at the last speed).
fn assign(previous: &[usize], prev_freq: &[f64], current: &[Mode], macs: &[f64]) -> Vec<usize> {
    let mut pairs = Vec::with_capacity(previous.len() * current.len());
    for (b, &p) in previous.iter().enumerate() {
        for (k, m) in current.iter().enumerate() {
            let closeness =
                1.0 / (1.0 + ((m.frequency_rad_s - prev_freq[b]) / prev_freq[b].max(1.0)).abs());
            let mac = macs[p * current.len() + k];
            pairs.push((mac + 1e-3 * closeness, b, k));
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut out = vec![usize::MAX; previous.len()];
    let mut used = vec![false; current.len()];
    for (_, b, k) in pairs {
        if out[b] == usize::MAX && !used[k] {
            out[b] = k;
            used[k] = true;
        }
    }
    out
}

/// The basis level a Campbell diagram uses: the narrowest that a wider one
/// confirms at the first and at the last speed (both checked in parallel),
/// whether both were confirmed, and the two speeds' results.
fn checked_level(
    sys: &LinearSystem,
    speeds: &[f64],
) -> Result<(usize, bool, [ModalResult; 2]), AnalysisError> {
    let (first, last) = (speeds[0], speeds[speeds.len() - 1]);
    let (a, b) = rayon::join(
        || verified_from(sys, 0, first),
        || verified_from(sys, 0, last),
    );
    let (a, b) = (a?, b?);
    let level = a.accuracy.basis_level.max(b.accuracy.basis_level);
    let verified = a.accuracy.verified && b.accuracy.verified;
    Ok((level, verified, [a, b]))
}

/// Campbell diagram over `speeds_rad_s` (computed in parallel, tracked in order).
pub fn campbell(
    sys: &LinearSystem,
    speeds_rad_s: &[f64],
    settings: CampbellSettings,
) -> Result<Campbell, AnalysisError> {
    if speeds_rad_s.is_empty() {
        return Err(AnalysisError::EigenFailed { speed_rpm: 0.0 });
    }
    let (level, verified, ends) = checked_level(sys, speeds_rad_s)?;
    let last = speeds_rad_s.len() - 1;
    // one speed a task: the speeds' eigen-refinements differ in cost, and
    // rayon's adaptive splits would run a quarter of the speeds (with two
    // threads) as one sequence no idle thread can take a speed from
    let results: Vec<ModalResult> = speeds_rad_s
        .par_iter()
        .enumerate()
        .with_max_len(1)
        .map(|(s, &w)| {
            // the check's result at the first or last speed is the one this
            // level gives there (each level's solve is deterministic), when
            // it came from this level
            let end = [(0, &ends[0]), (last, &ends[1])]
                .into_iter()
                .find(|(at, r)| *at == s && r.accuracy.basis_level == level);
            match end {
                Some((_, r)) => Ok(at_level(sys, r.clone())),
                None => modes_from_level(sys, level, w),
            }
        })
        .collect::<Result<_, _>>()?;
    // every speed's MACs with the one before, in parallel: the tracking
    // that follows is sequential
    let macs: Vec<Vec<f64>> = (1..results.len())
        .into_par_iter()
        .with_max_len(1)
        .map(|s| mac_table(&results[s - 1].modes, &results[s].modes))
        .collect();
    let mut c = track(speeds_rad_s, &results, &macs, settings)?;
    c.accuracy.verified = verified;
    c.onset_rad_s = onset(sys, level, speeds_rad_s, &results)?;
    Ok(c)
}

/// A verified result as [`modes_from_level`] gives it: `verified` only
/// when the level is the complete basis.
fn at_level(sys: &LinearSystem, mut r: ModalResult) -> ModalResult {
    r.accuracy.verified =
        sys.bases.complete && r.accuracy.basis_level + 1 == sys.bases.levels.len();
    r
}

/// The analysis error inside an argmin error (what the cost function
/// returned), or a generic failure at `omega`.
fn solver_error(e: argmin::core::Error, omega: f64) -> AnalysisError {
    e.downcast::<AnalysisError>()
        .unwrap_or(AnalysisError::EigenFailed {
            speed_rpm: rad_s_to_rpm(omega),
        })
}

/// The largest growth rate at `omega`, less the instability threshold.
struct Growth<'a> {
    sys: &'a LinearSystem,
    level: usize,
}

impl CostFunction for Growth<'_> {
    type Param = f64;
    type Output = f64;
    fn cost(&self, omega: &f64) -> Result<f64, argmin::core::Error> {
        Ok(modes_from_level(self.sys, self.level, *omega)?.max_growth - UNSTABLE_GROWTH)
    }
}

/// The instability onset: the root of the growth rate between the last
/// stable and the first unstable grid speed, by Brent's method to 1e-9 of
/// the speed range (or the first speed, when unstable there).
fn onset(
    sys: &LinearSystem,
    level: usize,
    speeds: &[f64],
    results: &[ModalResult],
) -> Result<Option<f64>, AnalysisError> {
    let Some(s) = results.iter().position(|r| r.max_growth > UNSTABLE_GROWTH) else {
        return Ok(None);
    };
    if s == 0 {
        return Ok(Some(speeds[0]));
    }
    let (w0, w1) = (speeds[s - 1], speeds[s]);
    let fail = |e| solver_error(e, w0);
    let tol = 1e-9 * (speeds[speeds.len() - 1] - speeds[0]).abs().max(1.0);
    let res = Executor::new(Growth { sys, level }, BrentRoot::new(w0, w1, tol))
        .configure(|st| st.param(0.5 * (w0 + w1)).max_iters(100))
        .run()
        .map_err(fail)?;
    Ok(Some(*res.state().get_best_param().unwrap_or(&w1)))
}

/// The branches' modes at the first speed: ascending frequency, and in a
/// double eigenvalue (a symmetric rotor at rest, equal to 1e-9 relative)
/// the backward whirl first, the one that falls with speed; which of the
/// two round-off makes lower would otherwise number the branches.
fn first_order(modes: &[Mode], nb: usize) -> Vec<usize> {
    let rank = |w: Whirl| match w {
        Whirl::Backward => 0,
        Whirl::Mixed => 1,
        Whirl::Forward => 2,
    };
    let mut order: Vec<usize> = (0..modes.len()).collect();
    let mut start = 0;
    while start < modes.len() {
        let mut end = start + 1;
        while end < modes.len() && {
            let (a, b) = (modes[end - 1].eigenvalue, modes[end].eigenvalue);
            (a - b).norm() <= 1e-9 * a.norm().max(b.norm())
        } {
            end += 1;
        }
        order[start..end].sort_by_key(|&k| (rank(modes[k].whirl), k));
        start = end;
    }
    order.truncate(nb);
    order
}

fn track(
    speeds: &[f64],
    results: &[ModalResult],
    macs: &[Vec<f64>],
    settings: CampbellSettings,
) -> Result<Campbell, AnalysisError> {
    let nb = settings
        .branches
        .min(results.first().map_or(0, |r| r.modes.len()));
    let mut branches: Vec<Branch> = (0..nb)
        .map(|b| Branch {
            mode: b + 1,
            frequency_rad_s: Vec::new(),
            damping_ratio: Vec::new(),
            whirl: Vec::new(),
            shapes: Vec::new(),
        })
        .collect();
    // each branch's mode at the last speed, and its frequency
    let mut previous: Vec<usize> = Vec::new();
    let mut freqs: Vec<f64> = Vec::new();
    for (s, r) in results.iter().enumerate() {
        let picks: Vec<usize> = if s == 0 {
            first_order(&r.modes, nb)
        } else {
            assign(&previous, &freqs, &r.modes, &macs[s - 1])
        };
        previous.clear();
        freqs.clear();
        for (b, &k) in picks.iter().enumerate() {
            let m = r.modes.get(k).ok_or(AnalysisError::EigenFailed {
                speed_rpm: rad_s_to_rpm(speeds[s]),
            })?;
            branches[b].frequency_rad_s.push(m.frequency_rad_s);
            branches[b].damping_ratio.push(m.damping_ratio);
            branches[b].whirl.push(m.whirl);
            branches[b].shapes.push(m.shape.clone());
            previous.push(k);
            freqs.push(m.frequency_rad_s);
        }
    }
    // at zero speed forward and backward coincide: label the first point like the second
    for b in &mut branches {
        if b.whirl.len() > 1 && speeds[0] == 0.0 {
            b.whirl[0] = b.whirl[1];
        }
    }
    let max_real_part = results
        .iter()
        .map(|r| r.max_real_part)
        .fold(f64::NEG_INFINITY, f64::max);
    let max_growth = results
        .iter()
        .map(|r| r.max_growth)
        .fold(f64::NEG_INFINITY, f64::max);
    let mut accuracy = results[0].accuracy.clone();
    for r in &results[1..] {
        accuracy.merge(&r.accuracy);
    }
    Ok(Campbell {
        speeds_rad_s: speeds.to_vec(),
        branches,
        max_real_part,
        max_growth,
        onset_rad_s: None,
        accuracy,
    })
}

struct Crossing<'a> {
    sys: &'a LinearSystem,
    level: usize,
    reference: Vec<faer::c64>,
    reference_freq: f64,
    /// Every mode found, by the speed's bits: the root Brent returns is a
    /// speed it evaluated, whose mode is then taken from here, not solved
    /// again (each solve is deterministic: the same mode to the bit).
    found: &'a std::sync::Mutex<Vec<(u64, Mode)>>,
}

impl Crossing<'_> {
    fn mode_at(&self, omega: f64) -> Result<Mode, AnalysisError> {
        let known = |f: &Vec<(u64, Mode)>| {
            f.iter()
                .find(|(w, _)| *w == omega.to_bits())
                .map(|(_, m)| m.clone())
        };
        if let Some(m) = known(&self.found.lock().expect("not poisoned")) {
            return Ok(m);
        }
        let m = mode_near(
            self.sys,
            self.level,
            omega,
            &self.reference,
            self.reference_freq,
        )
        .map(|(m, _)| m)?;
        let mut f = self.found.lock().expect("not poisoned");
        f.push((omega.to_bits(), m.clone()));
        Ok(m)
    }
}

impl CostFunction for Crossing<'_> {
    type Param = f64;
    type Output = f64;
    fn cost(&self, omega: &f64) -> Result<f64, argmin::core::Error> {
        Ok(self.mode_at(*omega)?.frequency_rad_s - omega)
    }
}

/// Critical speeds: every sign change of `w_b - Omega` on the Campbell grid,
/// refined by Brent's method to `tol_rpm`.
pub fn critical_speeds(
    sys: &LinearSystem,
    c: &Campbell,
    tol_rpm: f64,
) -> Result<Vec<CriticalSpeed>, AnalysisError> {
    let mut brackets = Vec::new();
    for b in &c.branches {
        for s in 0..c.speeds_rad_s.len() - 1 {
            let (w0, w1) = (c.speeds_rad_s[s], c.speeds_rad_s[s + 1]);
            let (f0, f1) = (b.frequency_rad_s[s] - w0, b.frequency_rad_s[s + 1] - w1);
            if f0 == 0.0 || f0 * f1 < 0.0 {
                // the tracked shape: the search follows this mode, not its neighbour
                let reference = b.shapes[s].clone();
                brackets.push((b.mode, w0, w1, reference, b.frequency_rad_s[s]));
            }
        }
    }
    let tol = rpm_to_rad_s(tol_rpm);
    let mut out: Vec<CriticalSpeed> = brackets
        .into_par_iter()
        // a few brackets, each a root search: one a task
        .with_max_len(1)
        .map(|(mode, w0, w1, reference, reference_freq)| {
            let found = std::sync::Mutex::new(Vec::new());
            let problem = Crossing {
                sys,
                level: c.accuracy.basis_level,
                reference: reference.clone(),
                reference_freq,
                found: &found,
            };
            let fail = |e| solver_error(e, w0);
            let root = if (problem.cost(&w0).map_err(fail)?).abs() == 0.0 {
                w0
            } else {
                let res = Executor::new(problem, BrentRoot::new(w0, w1, tol))
                    .configure(|s| s.param(0.5 * (w0 + w1)).max_iters(100))
                    .run()
                    .map_err(fail)?;
                *res.state().get_best_param().unwrap_or(&w0)
            };
            let pick = Crossing {
                sys,
                level: c.accuracy.basis_level,
                reference,
                reference_freq,
                found: &found,
            }
            .mode_at(root)?;
            Ok(CriticalSpeed {
                speed_rad_s: root,
                whirl: pick.whirl,
                mode,
                damping_ratio: pick.damping_ratio,
                shape: ModeShape::new(pick.frequency_rad_s, &pick.shape, &sys.model.dof_map()),
            })
        })
        .collect::<Result<_, AnalysisError>>()?;
    out.sort_by(|a, b| a.speed_rad_s.total_cmp(&b.speed_rad_s));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::c64;

    // Truth: the MAC as its definition writes it, |a^H b|^2 / (|a|^2 |b|^2)
    // summed entry by entry ([`super::super::modal::mac`]): the table the
    // tracking reads holds it to the bit for every pair, an odd number of
    // current modes and a zero shape included.
    #[test]
    fn mac_table_holds_each_pairs_mac_to_the_bit() {
        let mut seed = 5u64;
        let mut rnd = || super::super::band::tests::rnd(&mut seed);
        let mut mode = |zero: bool| Mode {
            eigenvalue: c64::new(-1.0, 100.0),
            frequency_rad_s: 100.0,
            damping_ratio: 0.01,
            whirl: Whirl::Forward,
            shape: (0..37)
                .map(|_| {
                    if zero {
                        c64::new(0.0, 0.0)
                    } else {
                        c64::new(rnd(), rnd())
                    }
                })
                .collect(),
        };
        let previous: Vec<Mode> = (0..4).map(|k| mode(k == 2)).collect();
        let current: Vec<Mode> = (0..5).map(|k| mode(k == 3)).collect();
        let table = mac_table(&previous, &current);
        assert_eq!(table.len(), 20);
        for (p, a) in previous.iter().enumerate() {
            for (k, b) in current.iter().enumerate() {
                let expected = super::super::modal::mac(&a.shape, &b.shape);
                assert_eq!(
                    table[p * 5 + k].to_bits(),
                    expected.to_bits(),
                    "pair {p} {k}"
                );
            }
        }
    }
}
