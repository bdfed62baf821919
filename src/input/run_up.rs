//! How the machine is operated (`[run_up]`) and what the design is judged
//! on (`[design]`): validated into SI.

use super::schema::{RawObjective, RawRunUp};
use super::{fault, finite, positive, Check};
use crate::model::UnbalanceCase;
use crate::units::rpm_to_rad_s;

/// What the optimised design is judged on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// The linear steady-state (harmonic) peak over the band.
    #[default]
    Steady,
    /// The largest disk excursion over the run-up profile, from the
    /// nonlinear transient.
    RunUp,
}

impl From<RawObjective> for Objective {
    fn from(o: RawObjective) -> Self {
        match o {
            RawObjective::Steady => Objective::Steady,
            RawObjective::RunUp => Objective::RunUp,
        }
    }
}

/// Shaft speed against time, as the problem file gives it (SI).
#[derive(Debug, Clone, PartialEq)]
pub enum Operation {
    /// From one speed to another at a constant rate (rad/s, rad/s^2 > 0).
    Ramp {
        /// Start speed (rad/s).
        from_rad_s: f64,
        /// End speed (rad/s); below `from_rad_s` for a run-down.
        to_rad_s: f64,
        /// Rate of change of the speed, its size (rad/s^2).
        rate_rad_s2: f64,
    },
    /// A piecewise-linear table of (time s, speed rad/s), times increasing.
    Table(Vec<(f64, f64)>),
}

impl Operation {
    /// Duration of the profile (s).
    pub fn duration_s(&self) -> f64 {
        match self {
            Operation::Ramp {
                from_rad_s,
                to_rad_s,
                rate_rad_s2,
            } => (to_rad_s - from_rad_s).abs() / rate_rad_s2,
            Operation::Table(v) => v[v.len() - 1].0,
        }
    }

    /// Lowest and highest speed of the profile (rad/s).
    pub fn speed_range_rad_s(&self) -> (f64, f64) {
        match self {
            Operation::Ramp {
                from_rad_s,
                to_rad_s,
                ..
            } => (from_rad_s.min(*to_rad_s), from_rad_s.max(*to_rad_s)),
            Operation::Table(v) => v.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), p| {
                (lo.min(p.1), hi.max(p.1))
            }),
        }
    }

    /// The same profile at another rate (a ramp only; a table is scaled in time).
    pub fn at_rate(&self, rate_rad_s2: f64) -> Operation {
        match self {
            Operation::Ramp {
                from_rad_s,
                to_rad_s,
                ..
            } => Operation::Ramp {
                from_rad_s: *from_rad_s,
                to_rad_s: *to_rad_s,
                rate_rad_s2,
            },
            Operation::Table(v) => {
                let (lo, hi) = self.speed_range_rad_s();
                let f = (hi - lo) / self.duration_s() / rate_rad_s2;
                Operation::Table(v.iter().map(|&(t, w)| (t * f, w)).collect())
            }
        }
    }

    /// The mean rate of change of the speed, its size (rad/s^2).
    pub fn mean_rate_rad_s2(&self) -> f64 {
        match self {
            Operation::Ramp { rate_rad_s2, .. } => *rate_rad_s2,
            Operation::Table(v) => {
                let (lo, hi) = self.speed_range_rad_s();
                let _ = v;
                (hi - lo) / self.duration_s()
            }
        }
    }
}

/// The run-up of a problem (`[run_up]`), SI.
#[derive(Debug, Clone, PartialEq)]
pub struct RunUpSpec {
    /// The speed profile.
    pub operation: Operation,
    /// The unbalance cases run through it (indices into the problem's cases).
    pub cases: Vec<usize>,
    /// Cage start angles over which the full model's peak is taken (the
    /// nonlinear response scatters with them).
    pub cage_phases: usize,
    /// Rates of the rate study (rad/s^2).
    pub rates_rad_s2: Vec<f64>,
    /// Cut-off of the reduced model the optimiser evaluates designs on (Hz).
    pub reduction_cutoff_hz: f64,
    /// Electrical energy budget per run-up, all dampers, both axes (J).
    pub energy_budget_j: Option<f64>,
    /// Narrowest semi-active window the optimiser may choose (rad/s).
    pub window_min_rad_s: f64,
    /// Time step of the transient (s).
    pub dt_s: f64,
    /// Time step of the reduced model the optimiser evaluates designs on (s).
    pub reduced_dt_s: f64,
}

/// Longest run-up profile (s): the transient's own limit.
pub const MAX_RUN_UP_S: f64 = 60.0;

fn operation(r: &RawRunUp) -> Check<Operation> {
    match (&r.speed_table, r.from_rpm, r.to_rpm, r.rate_rpm_per_s) {
        (Some(_), Some(_), _, _) | (Some(_), _, Some(_), _) | (Some(_), _, _, Some(_)) => {
            Err(fault(
                "run_up.speed_table",
                "give either speed_table or from_rpm, to_rpm and rate_rpm_per_s, not both",
            ))
        }
        (Some(table), None, None, None) => {
            if table.len() < 2 {
                return Err(fault(
                    "run_up.speed_table",
                    "needs at least two [t_s, rpm] points",
                ));
            }
            let mut out: Vec<(f64, f64)> = Vec::new();
            for (i, p) in table.iter().enumerate() {
                let key = format!("run_up.speed_table[{i}]");
                if p.len() != 2 {
                    return Err(fault(
                        key,
                        format!("has {} values: give [t_s, rpm]", p.len()),
                    ));
                }
                let (t, rpm) = (finite(&key, p[0])?, finite(&key, p[1])?);
                if rpm < 0.0 {
                    return Err(fault(
                        key,
                        format!("= [{t}, {rpm}]: the speed must not be negative"),
                    ));
                }
                match out.last() {
                    None if t != 0.0 => {
                        return Err(fault(
                            key,
                            format!("= [{t}, {rpm}]: the table starts at t = 0"),
                        ))
                    }
                    Some(&(t0, _)) if t <= t0 => {
                        return Err(fault(key, format!("= [{t}, {rpm}]: times must increase")))
                    }
                    _ => {}
                }
                out.push((t, rpm_to_rad_s(rpm)));
            }
            Ok(Operation::Table(out))
        }
        (None, Some(a), Some(b), Some(rate)) => {
            let a = finite("run_up.from_rpm", a)?;
            let b = finite("run_up.to_rpm", b)?;
            if a < 0.0 || b < 0.0 {
                return Err(fault("run_up.from_rpm", "speeds must not be negative"));
            }
            if a == b {
                return Err(fault(
                    "run_up.to_rpm",
                    format!("= {b}: equals from_rpm; a run-up needs two speeds (a constant speed is `samd-opt transient --speed-rpm`)"),
                ));
            }
            let rate = positive("run_up.rate_rpm_per_s", rate)?;
            Ok(Operation::Ramp {
                from_rad_s: rpm_to_rad_s(a),
                to_rad_s: rpm_to_rad_s(b),
                rate_rad_s2: rpm_to_rad_s(rate),
            })
        }
        (None, ..) => Err(fault(
            "run_up",
            "give from_rpm, to_rpm and rate_rpm_per_s, or speed_table = [[t_s, rpm], ...]",
        )),
    }
}

/// `[run_up]` validated.
pub(super) fn run_up(r: &RawRunUp, cases: &[UnbalanceCase]) -> Check<RunUpSpec> {
    let operation = operation(r)?;
    let key = if r.speed_table.is_some() {
        "run_up.speed_table"
    } else {
        "run_up.rate_rpm_per_s"
    };
    let duration = operation.duration_s();
    if duration > MAX_RUN_UP_S {
        return Err(fault(
            key,
            format!("the profile lasts {duration:.1} s, longer than the transient's limit of {MAX_RUN_UP_S} s: a faster rate or a shorter range"),
        ));
    }
    // a transient runs one distribution of phases: a worst-phase case is
    // an envelope over them, not one run
    let case_idx: Vec<usize> = match &r.cases {
        None => (0..cases.len())
            .filter(|&c| cases[c].is_concrete())
            .collect(),
        Some(names) => {
            if names.is_empty() {
                return Err(fault(
                    "run_up.cases",
                    "is empty: name a case, or leave it out for every case",
                ));
            }
            names
                .iter()
                .enumerate()
                .map(|(i, n)| {
                    let all: Vec<&str> = cases
                        .iter()
                        .filter(|c| c.is_concrete())
                        .map(|c| c.name.as_str())
                        .collect();
                    let bad = |why: &str| {
                        fault(
                            format!("run_up.cases[{i}]"),
                            format!("= \"{n}\": {why}; the run-up can run {}", all.join(", ")),
                        )
                    };
                    match cases.iter().position(|c| &c.name == n) {
                        None => Err(bad("no such case")),
                        Some(c) if !cases[c].is_concrete() => Err(bad(
                            "is a worst_phase case, an envelope over the phases, not one distribution a transient can run",
                        )),
                        Some(c) => Ok(c),
                    }
                })
                .collect::<Check<Vec<usize>>>()?
        }
    };
    if case_idx.is_empty() {
        return Err(fault(
            "run_up.cases",
            "has nothing to run: every unbalance case is worst_phase; add a case with disk_phase_deg",
        ));
    }
    if !(1..=64).contains(&r.cage_phases) {
        return Err(fault(
            "run_up.cage_phases",
            format!("= {}: must be 1..64", r.cage_phases),
        ));
    }
    let nominal = operation.mean_rate_rad_s2();
    let rates = match &r.rates_rpm_per_s {
        None => {
            // slow to fast about the nominal rate, within the transient's limit
            let (lo, hi) = operation.speed_range_rad_s();
            [0.25, 0.5, 1.0, 2.0, 4.0]
                .iter()
                .map(|f| f * nominal)
                .filter(|x| (hi - lo) / x <= MAX_RUN_UP_S)
                .collect()
        }
        Some(v) => v
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                let key = format!("run_up.rates_rpm_per_s[{i}]");
                let x = rpm_to_rad_s(positive(&key, x)?);
                let (lo, hi) = operation.speed_range_rad_s();
                if (hi - lo) / x > MAX_RUN_UP_S {
                    return Err(fault(key, format!("is so slow the profile would last {:.0} s, longer than {MAX_RUN_UP_S} s", (hi - lo) / x)));
                }
                Ok(x)
            })
            .collect::<Check<Vec<f64>>>()?,
    };
    let cutoff = positive("run_up.reduction_cutoff_hz", r.reduction_cutoff_hz)?;
    let step = |key: &str, dt: f64| -> Check<f64> {
        let dt = positive(key, dt)?;
        if dt > 1e-3 {
            return Err(fault(
                key,
                format!("= {dt}: at most 1e-3 s (the bearing contact needs small steps)"),
            ));
        }
        Ok(dt)
    };
    let dt = step("run_up.dt_s", r.dt_s)?;
    let reduced_dt = step("run_up.reduced_dt_s", r.reduced_dt_s.unwrap_or(dt))?;
    Ok(RunUpSpec {
        operation,
        cases: case_idx,
        cage_phases: r.cage_phases as usize,
        rates_rad_s2: rates,
        reduction_cutoff_hz: cutoff,
        energy_budget_j: r
            .energy_budget_j
            .map(|e| positive("run_up.energy_budget_j", e))
            .transpose()?,
        window_min_rad_s: rpm_to_rad_s(positive("run_up.window_min_rpm", r.window_min_rpm)?),
        dt_s: dt,
        reduced_dt_s: reduced_dt,
    })
}
