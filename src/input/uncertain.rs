//! Manufacturing tolerances (`[[uncertain]]`) and the robust design's
//! settings (`[robust]`, `[design] robust`): validated into the model's
//! [`Tolerances`] and [`RobustSpec`].

use super::{fault, finite, positive, Check, DamperSpec, SupportSpec};
use crate::model::tolerance::{Distribution, Parameter, Tolerance, Tolerances};
use crate::model::Disk;
use serde::{Deserialize, Serialize};

/// One `[[uncertain]]` entry as written (keys in docs/problem-format.md).
#[allow(missing_docs)]
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawUncertain {
    pub parameter: String,
    /// Names of the items (supports, bearings, disks or dampers); default every one.
    pub items: Option<Vec<String>>,
    /// `[low, high]` of the change, in percent of the nominal value.
    pub range_pct: Vec<f64>,
    #[serde(default = "uniform")]
    pub distribution: String,
    /// Standard deviation of a normal distribution (percent).
    pub sigma_pct: Option<f64>,
}

fn uniform() -> String {
    "uniform".into()
}

/// `[robust]` as written (keys in docs/problem-format.md).
#[allow(missing_docs)]
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawRobust {
    #[serde(default = "samples")]
    pub samples: i64,
    #[serde(default = "seed")]
    pub seed: i64,
    pub limit_um: Option<f64>,
    #[serde(default = "check_samples")]
    pub check_samples: i64,
    #[serde(default = "tolerance_pct")]
    pub tolerance_pct: f64,
    #[serde(default = "max_rounds")]
    pub max_rounds: i64,
}

fn samples() -> i64 {
    2000
}
fn seed() -> i64 {
    1
}
fn check_samples() -> i64 {
    96
}
fn tolerance_pct() -> f64 {
    1.0
}
fn max_rounds() -> i64 {
    6
}

impl Default for RawRobust {
    fn default() -> Self {
        RawRobust {
            samples: samples(),
            seed: seed(),
            limit_um: None,
            check_samples: check_samples(),
            tolerance_pct: tolerance_pct(),
            max_rounds: max_rounds(),
        }
    }
}

/// The robust design's settings (SI).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobustSpec {
    /// Whether the optimiser minimises the worst case over the tolerances.
    pub robust: bool,
    /// Monte Carlo samples.
    pub samples: usize,
    /// Seed of the Monte Carlo samples and of the worst-case search.
    pub seed: u64,
    /// The band-peak limit of the yield (m), if given.
    pub limit_m: Option<f64>,
    /// Scenarios of each sampled check of the worst-case search.
    pub check_samples: usize,
    /// The check adds a scenario only if it is worse than the set's worst
    /// by more than this fraction.
    pub tolerance: f64,
    /// Most rounds of the scenario set's growth.
    pub max_rounds: usize,
}

/// Problem parts the items are named in.
pub(super) struct Items<'a> {
    pub supports: &'a [SupportSpec],
    /// Every bearing's name, and its index among the model's bearing sites
    /// (`None`: a coefficient table).
    pub bearings: Vec<(String, Option<usize>)>,
    pub disks: &'a [Disk],
    pub dampers: &'a [DamperSpec],
}

fn count(key: &str, v: i64, lo: i64, hi: i64) -> Check<usize> {
    if (lo..=hi).contains(&v) {
        Ok(v as usize)
    } else {
        Err(fault(key, format!("= {v}: must be {lo}..{hi}")))
    }
}

/// The `[robust]` table and `[design] robust`.
pub(super) fn robust_spec(
    raw: Option<&RawRobust>,
    robust: bool,
    tolerances: &Tolerances,
) -> Check<RobustSpec> {
    let r = raw.cloned().unwrap_or_default();
    if robust && tolerances.is_empty() {
        return Err(fault(
            "design.robust",
            "= true: the file states no tolerances: add [[uncertain]] entries",
        ));
    }
    let tol = finite("robust.tolerance_pct", r.tolerance_pct)?;
    if !(0.0..=50.0).contains(&tol) {
        return Err(fault(
            "robust.tolerance_pct",
            format!("= {tol}: must be 0..50"),
        ));
    }
    Ok(RobustSpec {
        robust,
        samples: count("robust.samples", r.samples, 10, 1_000_000)?,
        seed: if r.seed >= 0 {
            r.seed as u64
        } else {
            return Err(fault(
                "robust.seed",
                format!("= {}: must not be negative", r.seed),
            ));
        },
        limit_m: r
            .limit_um
            .map(|v| positive("robust.limit_um", v).map(|v| v * 1e-6))
            .transpose()?,
        check_samples: count("robust.check_samples", r.check_samples, 0, 100_000)?,
        tolerance: tol / 100.0,
        max_rounds: count("robust.max_rounds", r.max_rounds, 1, 100)?,
    })
}

/// Every `[[uncertain]]` entry.
pub(super) fn tolerances(raw: &[RawUncertain], items: &Items) -> Check<Tolerances> {
    raw.iter()
        .enumerate()
        .map(|(i, u)| tolerance(u, i, items))
        .collect::<Check<Vec<_>>>()
        .map(Tolerances)
}

/// `(name, index)` of every item a parameter may apply to (no index: the
/// item's coefficients are a table, which carries its own tolerance).
fn candidates(parameter: Parameter, items: &Items) -> Vec<(String, Option<usize>)> {
    match parameter {
        Parameter::SupportStiffness | Parameter::SupportDamping => items
            .supports
            .iter()
            .enumerate()
            .map(|(j, s)| (s.name.clone(), s.coefficients.is_none().then_some(j)))
            .collect(),
        Parameter::SupportMass => items
            .supports
            .iter()
            .enumerate()
            .map(|(j, s)| (s.name.clone(), Some(j)))
            .collect(),
        Parameter::BearingStiffness => items.bearings.clone(),
        Parameter::Eccentricity => items
            .disks
            .iter()
            .enumerate()
            .map(|(j, d)| (d.name.clone(), Some(j)))
            .collect(),
        Parameter::DamperKm | Parameter::DamperGap | Parameter::DamperResistance => items
            .dampers
            .iter()
            .enumerate()
            .map(|(j, d)| (d.site.name.clone(), Some(j)))
            .collect(),
    }
}

/// The distribution an entry names, with its sigma where it needs one.
fn distribution(u: &RawUncertain, k: &dyn Fn(&str) -> String) -> Check<Distribution> {
    Ok(match (u.distribution.as_str(), u.sigma_pct) {
        ("uniform", None) => Distribution::Uniform,
        ("uniform", Some(_)) => {
            return Err(fault(
                k("sigma_pct"),
                "is for distribution = \"normal\" only",
            ))
        }
        ("normal", Some(s)) => Distribution::Normal {
            sigma: positive(&k("sigma_pct"), s)? / 100.0,
        },
        ("normal", None) => {
            return Err(fault(
                k("distribution"),
                "= \"normal\" needs sigma_pct (the standard deviation, percent)",
            ))
        }
        (d, _) => {
            return Err(fault(
                k("distribution"),
                format!("= \"{d}\": \"uniform\" or \"normal\" (truncated to range_pct)"),
            ))
        }
    })
}

fn tolerance(u: &RawUncertain, i: usize, items: &Items) -> Check<Tolerance> {
    let k = |f: &str| format!("uncertain[{i}].{f}");
    let names: Vec<String> = Parameter::ALL
        .iter()
        .map(|p| p.name().to_string())
        .collect();
    let parameter = Parameter::from_name(&u.parameter).ok_or_else(|| {
        fault(
            k("parameter"),
            format!("= \"{}\": one of {}", u.parameter, names.join(", ")),
        )
    })?;
    let candidates = candidates(parameter, items);
    let chosen: Vec<String> = match &u.items {
        Some(v) if v.is_empty() => {
            return Err(fault(
                k("items"),
                "is empty: name at least one item, or leave the key out for every one",
            ))
        }
        Some(v) => v.clone(),
        None => candidates.iter().map(|c| c.0.clone()).collect(),
    };
    if chosen.is_empty() {
        return Err(fault(
            k("parameter"),
            format!("= \"{}\": the problem has no such item", u.parameter),
        ));
    }
    let mut indices = Vec::new();
    for (j, name) in chosen.iter().enumerate() {
        let Some((_, index)) = candidates.iter().find(|c| &c.0 == name) else {
            let known: Vec<&str> = candidates.iter().map(|c| c.0.as_str()).collect();
            return Err(fault(
                format!("uncertain[{i}].items[{j}]"),
                format!(
                    "= \"{name}\": no {} item of that name (there are: {})",
                    parameter.name(),
                    known.join(", ")
                ),
            ));
        };
        let Some(index) = *index else {
            return Err(fault(
                format!("uncertain[{i}].items[{j}]"),
                format!("= \"{name}\": its coefficients are a table; give the tolerance in the table instead"),
            ));
        };
        if indices.contains(&index) {
            return Err(fault(
                format!("uncertain[{i}].items[{j}]"),
                format!("= \"{name}\": named twice"),
            ));
        }
        indices.push(index);
    }
    if u.range_pct.len() != 2 {
        return Err(fault(
            k("range_pct"),
            format!(
                "has {} values: give [low, high] in percent, e.g. [-10, 10]",
                u.range_pct.len()
            ),
        ));
    }
    let (lo, hi) = (
        finite(&k("range_pct"), u.range_pct[0])?,
        finite(&k("range_pct"), u.range_pct[1])?,
    );
    if lo <= -100.0 || hi < lo || lo > 0.0 || hi < 0.0 {
        return Err(fault(
            k("range_pct"),
            format!(
                "= [{lo}, {hi}]: need -100 < low <= 0 <= high (the nominal value inside the range)"
            ),
        ));
    }
    let distribution = distribution(u, &k)?;
    Ok(Tolerance {
        parameter,
        items: indices,
        item_names: chosen,
        low: 1.0 + lo / 100.0,
        high: 1.0 + hi / 100.0,
        distribution,
    })
}

/// A parameter and item named by two entries.
pub(super) fn no_overlap(t: &Tolerances) -> Check<()> {
    for (i, a) in t.0.iter().enumerate() {
        for b in &t.0[..i] {
            if a.parameter == b.parameter {
                if let Some(n) = a.item_names.iter().find(|n| b.item_names.contains(n)) {
                    return Err(fault(
                        format!("uncertain[{i}].parameter"),
                        format!(
                            "= \"{}\": item \"{n}\" already has a tolerance of this parameter",
                            a.parameter.name()
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}
