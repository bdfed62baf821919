//! Problem files: parse, validate into SI, and map onto the FE mesh.
//!
//! Parsing keeps the source text so that every error names the file, the
//! key path and the line (see [`InputError`]). Input does no physics: the
//! static equilibrium and the bearings' linearisation are an analysis
//! (`analysis::statics`), which the study runs on [`Problem::mesh`].

pub mod ross;
pub mod run_up;
pub(crate) mod schema;
pub(crate) mod spans;
pub mod uncertain;

use crate::damper::{
    paper_k_m, DamperDesign, DamperGeometry, DamperLimits, DamperSite, FittedDamper, PerVar,
};
use crate::error::InputError;
use crate::model::{
    BallBearing, BeamSection, BearingEntry, BearingSite, CaseKind, CoefficientTable, Disk, Link,
    Matrix2, Model, Point, ShaftElement, SupportMass, UnbalanceCase,
};
use crate::units::{mm2_to_m2, mm_to_m, rpm_to_rad_s};
use schema::*;
use std::collections::HashSet;

/// Largest number of points a speed grid may have.
pub const MAX_GRID_POINTS: usize = 200_000;
/// Largest mesh refinement factor.
pub const MAX_REFINE: i64 = 50;
/// Least relative step between neighbouring Pareto budgets: the folds'
/// bisection resolves 0.1 % of a budget, and at this step the log-spaced
/// budgets are strictly ascending in floating point (the fronts rely on it).
pub const MIN_BUDGET_STEP: f64 = 1e-3;

/// A material (SI).
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    /// Name.
    pub name: String,
    /// Young's modulus (Pa).
    pub youngs_modulus_pa: f64,
    /// Shear modulus (Pa).
    pub shear_modulus_pa: f64,
    /// Density (kg/m^3).
    pub density_kg_per_m3: f64,
}

/// A support mass on springs to the casing.
#[derive(Debug, Clone, PartialEq)]
pub struct SupportSpec {
    /// Name.
    pub name: String,
    /// Mass (kg).
    pub mass_kg: f64,
    /// Stiffness to the casing per direction (N/m).
    pub stiffness_n_per_m: f64,
    /// Viscous damping to the casing per direction (N s/m).
    pub damping_ns_per_m: f64,
    /// Full (and possibly speed-dependent) coefficients to the casing,
    /// instead of the two scalars.
    pub coefficients: Option<CoefficientTable>,
}

/// A bearing as specified.
#[derive(Debug, Clone, PartialEq)]
pub struct BearingSpec {
    /// Name.
    pub name: String,
    /// Input node index (0-based).
    pub node: usize,
    /// Support index, or the ground.
    pub support: Option<usize>,
    /// Hertz law, for ball bearings.
    pub ball: Option<BallBearing>,
    /// Linear stiffness given in the file (N/m).
    pub linear_stiffness_n_per_m: Option<f64>,
    /// Linear damping (N s/m).
    pub damping_ns_per_m: f64,
    /// Full (and possibly speed-dependent) coefficients of a linear bearing.
    pub coefficients: Option<CoefficientTable>,
}

/// A damper as specified.
#[derive(Debug, Clone, PartialEq)]
pub struct DamperSpec {
    /// Site (support, geometry, window).
    pub site: DamperSite,
    /// The hand design, if given.
    pub hand: Option<DamperDesign>,
    /// The damping ratio the hand design was made for, if given.
    pub hand_damping_ratio: Option<f64>,
    /// Physical limits, if given.
    pub limits: Option<DamperLimits>,
    /// Bounds of each variable for the optimiser (SI), if given.
    pub bounds: Option<PerVar<(f64, f64)>>,
    /// Band of the pole/zero rules (rad/s): w_z below its start, w_RL above its end.
    pub rule_band_rad_s: (f64, f64),
}

/// What the optimiser is asked to do (SI).
#[derive(Debug, Clone, PartialEq)]
pub struct OptimizerSpec {
    /// Total electrical power budget, all dampers, both axes (W); `None`: the hand design's.
    pub power_budget_w: Option<f64>,
    /// Per-support power budget (W), if any.
    pub support_power_budget_w: Option<f64>,
    /// Whether the paper's pole/zero placement rules are constraints.
    pub pole_zero_rules: bool,
    /// Number of starts.
    pub starts: usize,
    /// SLP iteration limit per start.
    pub max_iterations: usize,
    /// Input nodes (0-based) whose orbits make the objective; `None`: the disks.
    pub response_nodes: Option<Vec<usize>>,
    /// Budgets on the Pareto front.
    pub pareto_budgets: usize,
    /// Range of the Pareto budgets (W).
    pub pareto_power_w: (f64, f64),
}

/// A uniform speed grid (rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedGrid {
    /// First speed (rad/s).
    pub from_rad_s: f64,
    /// Last speed (rad/s).
    pub to_rad_s: f64,
    /// Step (rad/s).
    pub step_rad_s: f64,
}

impl SpeedGrid {
    /// The speeds, both ends included.
    pub fn speeds(&self) -> Vec<f64> {
        let n = ((self.to_rad_s - self.from_rad_s) / self.step_rad_s + 1e-9).floor() as usize;
        let mut v: Vec<f64> = (0..=n)
            .map(|k| self.from_rad_s + k as f64 * self.step_rad_s)
            .collect();
        if *v.last().unwrap_or(&f64::NAN) < self.to_rad_s - 1e-9 * self.step_rad_s {
            v.push(self.to_rad_s);
        }
        v
    }
}

/// Analysis settings (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnalysisSettings {
    /// Gravity (m/s^2), acting in -y.
    pub gravity_m_per_s2: f64,
    /// Campbell grid.
    pub campbell: SpeedGrid,
    /// Unbalance response grid.
    pub response: SpeedGrid,
    /// Branches tracked in the Campbell diagram.
    pub branches: usize,
}

/// A validated problem, SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Problem name (names the results folder).
    pub name: String,
    /// Free text.
    pub description: String,
    /// The file it came from.
    pub file: String,
    /// Shaft node positions as given (m).
    pub node_z_m: Vec<f64>,
    /// Mesh refinement: each element is split into this many.
    pub refine: usize,
    /// Shaft elements as given, element i between input nodes i and i + 1.
    pub elements: Vec<ShaftElement>,
    /// Disks; `node` is the input node index.
    pub disks: Vec<Disk>,
    /// Point masses `(input node, kg)`.
    pub point_masses: Vec<(usize, f64)>,
    /// Supports.
    pub supports: Vec<SupportSpec>,
    /// Bearings.
    pub bearings: Vec<BearingSpec>,
    /// Unbalance cases.
    pub cases: Vec<UnbalanceCase>,
    /// Operating band (rad/s).
    pub band_rad_s: (f64, f64),
    /// Analysis settings.
    pub analysis: AnalysisSettings,
    /// Dampers.
    pub dampers: Vec<DamperSpec>,
    /// Optimiser settings.
    pub optimizer: OptimizerSpec,
    /// How the machine is run up through its band, if the file says.
    pub run_up: Option<run_up::RunUpSpec>,
    /// What the optimised design is judged on.
    pub objective: run_up::Objective,
    /// Published figures to compare with, and assumptions to state.
    pub reference: Option<Reference>,
    /// Manufacturing tolerances (`[[uncertain]]`).
    pub tolerances: crate::model::tolerance::Tolerances,
    /// The robust design's settings.
    pub robust: uncertain::RobustSpec,
    /// What the file was.
    pub source: Source,
}

/// What a problem was read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// A samd-opt problem file.
    ProblemFile,
    /// A rotor saved by ROSS, read as its import would be.
    RossRotor,
}

/// Published figures the results are compared with (`[reference]`).
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// Where the figures come from.
    pub source: String,
    /// Forward critical speeds, ascending (rpm, as published).
    pub forward_critical_speeds_rpm: Vec<f64>,
    /// Modelling assumptions the report states.
    pub assumptions: Vec<String>,
}

/// A problem mapped onto its refined mesh.
#[derive(Debug, Clone)]
pub struct Meshed {
    /// The model (refined mesh); ball bearings not given a stiffness have
    /// none yet (`analysis::statics` linearises them).
    pub model: Model,
    /// Refined node index of each input node.
    pub input_nodes: Vec<usize>,
    /// Each bearing of the problem, in order, as the model holds it.
    pub bearings: Vec<BearingEntry>,
}

struct Fault {
    key: String,
    message: String,
}

fn fault(key: impl Into<String>, message: impl Into<String>) -> Fault {
    Fault {
        key: key.into(),
        message: message.into(),
    }
}

type Check<T> = Result<T, Fault>;

/// The largest magnitude any key accepts, in the key's own unit. No rotor
/// quantity comes near it (stiffnesses are below 1e13 N/m, the largest
/// speeds 1e6 rpm), while values near f64's limit make the products the
/// model forms (stiffness times stiffness in a factorization, a Hertz load)
/// overflow and fail far from their cause.
const MAX_MAGNITUDE: f64 = 1e20;

fn finite(key: &str, v: f64) -> Check<f64> {
    if !v.is_finite() {
        Err(fault(key, format!("= {v}: must be a finite number")))
    } else if v.abs() > MAX_MAGNITUDE {
        Err(fault(
            key,
            format!("= {v:e}: beyond the accepted magnitude of {MAX_MAGNITUDE:e} (check the unit in the key's name)"),
        ))
    } else {
        Ok(v)
    }
}

fn positive(key: &str, v: f64) -> Check<f64> {
    finite(key, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(fault(key, format!("= {v}: must be greater than 0")))
    }
}

fn non_negative(key: &str, v: f64) -> Check<f64> {
    finite(key, v)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(fault(key, format!("= {v}: must not be negative")))
    }
}

fn range(key: &str, v: &[f64], min: f64) -> Check<(f64, f64)> {
    if v.len() != 2 {
        return Err(fault(
            key,
            format!("has {} values: give [from, to]", v.len()),
        ));
    }
    let (a, b) = (finite(key, v[0])?, finite(key, v[1])?);
    if a < min {
        return Err(fault(
            key,
            format!("= [{a}, {b}]: the lower end must be at least {min}"),
        ));
    }
    if b <= a {
        return Err(fault(
            key,
            format!("= [{a}, {b}]: empty or inverted range (need from < to)"),
        ));
    }
    Ok((a, b))
}

fn node_index(key: &str, node: i64, nodes: usize) -> Check<usize> {
    if node < 1 || node as usize > nodes {
        return Err(fault(
            key,
            format!("= {node}: the shaft has nodes 1..{nodes}"),
        ));
    }
    Ok(node as usize - 1)
}

fn grid(key: &str, r: &[f64], step_key: &str, step_rpm: f64) -> Check<SpeedGrid> {
    let (a, b) = range(key, r, 0.0)?;
    let step = positive(step_key, step_rpm)?;
    let count = (b - a) / step;
    if count > MAX_GRID_POINTS as f64 {
        return Err(fault(step_key, format!("= {step}: {count:.0} points over {a}..{b} rpm, more than the limit of {MAX_GRID_POINTS}")));
    }
    Ok(SpeedGrid {
        from_rad_s: rpm_to_rad_s(a),
        to_rad_s: rpm_to_rad_s(b),
        step_rad_s: rpm_to_rad_s(step),
    })
}

fn unique<'a>(what: &str, names: impl Iterator<Item = &'a String>) -> Check<()> {
    let mut seen = HashSet::new();
    for (i, n) in names.enumerate() {
        if n.trim().is_empty() {
            return Err(fault(format!("{what}[{i}].name"), "must not be empty"));
        }
        if !seen.insert(n.clone()) {
            return Err(fault(
                format!("{what}[{i}].name"),
                format!("= \"{n}\": the name is used twice"),
            ));
        }
    }
    Ok(())
}

fn material(raw: &RawMaterial, i: usize) -> Check<Material> {
    let k = |f: &str| format!("materials[{i}].{f}");
    let e = positive(&k("youngs_modulus_gpa"), raw.youngs_modulus_gpa)? * 1e9;
    let rho = positive(&k("density_kg_per_m3"), raw.density_kg_per_m3)?;
    let g = match (raw.shear_modulus_gpa, raw.poisson_ratio) {
        (Some(g), _) => positive(&k("shear_modulus_gpa"), g)? * 1e9,
        (None, Some(nu)) => {
            finite(&k("poisson_ratio"), nu)?;
            if nu <= -1.0 || nu >= 0.5 {
                return Err(fault(
                    k("poisson_ratio"),
                    format!("= {nu}: must lie in (-1, 0.5)"),
                ));
            }
            e / (2.0 * (1.0 + nu))
        }
        (None, None) => {
            return Err(fault(
                format!("materials[{i}]"),
                "give poisson_ratio or shear_modulus_gpa",
            ))
        }
    };
    Ok(Material {
        name: raw.name.clone(),
        youngs_modulus_pa: e,
        shear_modulus_pa: g,
        density_kg_per_m3: rho,
    })
}

fn find<'a>(mats: &'a [Material], key: &str, name: &str) -> Check<&'a Material> {
    mats.iter().find(|m| m.name == name).ok_or_else(|| {
        let names: Vec<&str> = mats.iter().map(|m| m.name.as_str()).collect();
        fault(
            key,
            format!(
                "= \"{name}\": no such material; defined: {}",
                names.join(", ")
            ),
        )
    })
}

fn disk(
    raw: &RawDisk,
    i: usize,
    nodes: usize,
    mats: &[Material],
    shaft_material: &str,
) -> Check<Disk> {
    let k = |f: &str| format!("disks[{i}].{f}");
    let node = node_index(&k("node"), raw.node, nodes)?;
    let e = non_negative(&k("eccentricity_um"), raw.eccentricity_um)? * 1e-6;
    let (mass, ip, id) = match (raw.mass_kg, raw.outer_diameter_mm) {
        (Some(m), None) => {
            let m = positive(&k("mass_kg"), m)?;
            let ip = non_negative(&k("polar_inertia_kg_m2"), raw.polar_inertia_kg_m2.ok_or_else(|| fault(k("polar_inertia_kg_m2"), "is required with mass_kg"))?)?;
            let id = non_negative(&k("diametral_inertia_kg_m2"), raw.diametral_inertia_kg_m2.ok_or_else(|| fault(k("diametral_inertia_kg_m2"), "is required with mass_kg"))?)?;
            (m, ip, id)
        }
        (None, Some(od)) => {
            let od = positive(&k("outer_diameter_mm"), od)? * 1e-3;
            let bore = non_negative(&k("bore_mm"), raw.bore_mm.unwrap_or(0.0))? * 1e-3;
            let t = positive(&k("thickness_mm"), raw.thickness_mm.ok_or_else(|| fault(k("thickness_mm"), "is required with outer_diameter_mm"))?)? * 1e-3;
            if bore >= od {
                return Err(fault(k("bore_mm"), format!("= {}: the bore must be smaller than outer_diameter_mm = {}", bore * 1e3, od * 1e3)));
            }
            let mat = find(mats, &k("material"), raw.material.as_deref().unwrap_or(shaft_material))?;
            let (ro, ri) = (od / 2.0, bore / 2.0);
            let m = mat.density_kg_per_m3 * std::f64::consts::PI * (ro * ro - ri * ri) * t;
            (m, m * (ro * ro + ri * ri) / 2.0, m * (3.0 * (ro * ro + ri * ri) + t * t) / 12.0)
        }
        (Some(_), Some(_)) => return Err(fault(k("mass_kg"), "give either mass_kg with inertias, or outer_diameter_mm with bore_mm and thickness_mm, not both")),
        (None, None) => return Err(fault(format!("disks[{i}]"), "give mass_kg with inertias, or outer_diameter_mm, bore_mm and thickness_mm")),
    };
    Ok(Disk {
        name: raw.name.clone(),
        node,
        mass_kg: mass,
        polar_inertia_kg_m2: ip,
        diametral_inertia_kg_m2: id,
        eccentricity_m: e,
    })
}

/// Most entries of a coefficient table.
pub const MAX_TABLE_SPEEDS: usize = 200;

/// A coefficient table: every coefficient one value, or one per speed.
fn coefficients(raw: &RawCoefficients, key: &str) -> Check<CoefficientTable> {
    let speeds: Vec<f64> = match &raw.speeds_rpm {
        None => vec![0.0],
        Some(v) => {
            let k = format!("{key}.speeds_rpm");
            if v.is_empty() || v.len() > MAX_TABLE_SPEEDS {
                return Err(fault(
                    &k,
                    format!("has {} speeds: give 1..{MAX_TABLE_SPEEDS}", v.len()),
                ));
            }
            for (i, &w) in v.iter().enumerate() {
                non_negative(&format!("{k}[{i}]"), w)?;
                if i > 0 && w <= v[i - 1] {
                    return Err(fault(
                        format!("{k}[{i}]"),
                        format!(
                            "= {w}: speeds must be strictly increasing (previous is {})",
                            v[i - 1]
                        ),
                    ));
                }
            }
            v.iter().map(|&r| rpm_to_rad_s(r)).collect()
        }
    };
    let n = speeds.len();
    let values = |name: &str,
                  v: Option<&RawValues>,
                  default: Option<&Vec<f64>>,
                  diagonal: bool|
     -> Check<Vec<f64>> {
        let k = format!("{key}.{name}");
        let out = match v {
            None => match default {
                Some(d) => d.clone(),
                None => vec![0.0; n],
            },
            Some(RawValues::One(x)) => vec![*x; n],
            Some(RawValues::Many(xs)) if xs.len() == n => xs.clone(),
            Some(RawValues::Many(xs)) => {
                return Err(fault(
                    &k,
                    format!(
                    "has {} values for {n} speeds: give one value, or one per entry of speeds_rpm",
                    xs.len()
                ),
                ))
            }
        };
        for (i, &x) in out.iter().enumerate() {
            finite(&format!("{k}[{i}]"), x)?;
            if diagonal && name.starts_with('c') && x < 0.0 {
                return Err(fault(
                    format!("{k}[{i}]"),
                    format!("= {x}: direct damping must be >= 0"),
                ));
            }
        }
        Ok(out)
    };
    let kxx = values(
        "kxx_n_per_m",
        Some(
            raw.kxx_n_per_m
                .as_ref()
                .ok_or_else(|| fault(format!("{key}.kxx_n_per_m"), "is required"))?,
        ),
        None,
        true,
    )?;
    let kyy = values("kyy_n_per_m", raw.kyy_n_per_m.as_ref(), Some(&kxx), true)?;
    let kxy = values("kxy_n_per_m", raw.kxy_n_per_m.as_ref(), None, false)?;
    let kyx = values("kyx_n_per_m", raw.kyx_n_per_m.as_ref(), None, false)?;
    let cxx = values("cxx_ns_per_m", raw.cxx_ns_per_m.as_ref(), None, true)?;
    let cyy = values("cyy_ns_per_m", raw.cyy_ns_per_m.as_ref(), Some(&cxx), true)?;
    let cxy = values("cxy_ns_per_m", raw.cxy_ns_per_m.as_ref(), None, false)?;
    let cyx = values("cyx_ns_per_m", raw.cyx_ns_per_m.as_ref(), None, false)?;
    let k: Vec<Matrix2> = (0..n)
        .map(|s| [[kxx[s], kxy[s]], [kyx[s], kyy[s]]])
        .collect();
    let c: Vec<Matrix2> = (0..n)
        .map(|s| [[cxx[s], cxy[s]], [cyx[s], cyy[s]]])
        .collect();
    Ok(CoefficientTable::new(&speeds, &k, &c))
}

fn bearing(
    raw: &RawBearing,
    i: usize,
    nodes: usize,
    supports: &[SupportSpec],
) -> Check<BearingSpec> {
    let k = |f: &str| format!("bearings[{i}].{f}");
    let node = node_index(&k("node"), raw.node, nodes)?;
    let support = match &raw.support {
        None => None,
        Some(s) => Some(supports.iter().position(|x| &x.name == s).ok_or_else(|| {
            let names: Vec<&str> = supports.iter().map(|x| x.name.as_str()).collect();
            fault(
                k("support"),
                format!("= \"{s}\": no such support; defined: {}", names.join(", ")),
            )
        })?),
    };
    let linear = match raw.linear_stiffness_n_per_m {
        Some(v) => Some(positive(&k("linear_stiffness_n_per_m"), v)?),
        None => None,
    };
    let table = match &raw.coefficients {
        Some(c) if raw.kind == RawBearingKind::Ball => {
            let _ = c;
            return Err(fault(
                k("coefficients"),
                "is for type = \"linear\" bearings only",
            ));
        }
        Some(c) => Some(coefficients(c, &k("coefficients"))?),
        None => None,
    };
    let ball = match raw.kind {
        RawBearingKind::Linear => {
            match (linear.is_some(), table.is_some()) {
                (false, false) => {
                    return Err(fault(
                        k("linear_stiffness_n_per_m"),
                        "is required for type = \"linear\" (or give the coefficients table)",
                    ))
                }
                (true, true) => {
                    return Err(fault(
                        k("coefficients"),
                        "give linear_stiffness_n_per_m or coefficients, not both",
                    ))
                }
                _ => {}
            }
            None
        }
        RawBearingKind::Ball => {
            let need = |f: &str, v: Option<f64>| {
                v.ok_or_else(|| fault(k(f), "is required for type = \"ball\""))
            };
            let balls = raw
                .balls
                .ok_or_else(|| fault(k("balls"), "is required for type = \"ball\""))?;
            if !(3..=200).contains(&balls) {
                return Err(fault(
                    k("balls"),
                    format!("= {balls}: a ball bearing needs 3..200 balls"),
                ));
            }
            let r = positive(
                &k("inner_race_radius_mm"),
                need("inner_race_radius_mm", raw.inner_race_radius_mm)?,
            )? * 1e-3;
            let big_r = positive(
                &k("outer_race_radius_mm"),
                need("outer_race_radius_mm", raw.outer_race_radius_mm)?,
            )? * 1e-3;
            if big_r <= r {
                return Err(fault(
                    k("outer_race_radius_mm"),
                    format!(
                        "= {}: must exceed inner_race_radius_mm = {} (the balls need room)",
                        big_r * 1e3,
                        r * 1e3
                    ),
                ));
            }
            let c0 =
                non_negative(&k("clearance_um"), need("clearance_um", raw.clearance_um)?)? * 1e-6;
            if c0 >= (big_r - r) / 2.0 {
                return Err(fault(
                    k("clearance_um"),
                    format!(
                        "= {}: larger than the ball radius; the bearing is undefined",
                        c0 * 1e6
                    ),
                ));
            }
            Some(BallBearing {
                balls: balls as usize,
                clearance_m: c0,
                contact_stiffness_n_per_m1_5: positive(
                    &k("contact_stiffness_n_per_m1_5"),
                    need(
                        "contact_stiffness_n_per_m1_5",
                        raw.contact_stiffness_n_per_m1_5,
                    )?,
                )?,
                inner_race_radius_m: r,
                outer_race_radius_m: big_r,
            })
        }
    };
    Ok(BearingSpec {
        name: raw.name.clone(),
        node,
        support,
        ball,
        linear_stiffness_n_per_m: linear,
        damping_ns_per_m: non_negative(&k("damping_ns_per_m"), raw.damping_ns_per_m)?,
        coefficients: table,
    })
}

fn damper(
    raw: &RawDamper,
    i: usize,
    supports: &[SupportSpec],
    band: (f64, f64),
) -> Check<DamperSpec> {
    let k = |f: &str| format!("dampers[{i}].{f}");
    let support = supports
        .iter()
        .position(|x| x.name == raw.support)
        .ok_or_else(|| {
            let names: Vec<&str> = supports.iter().map(|x| x.name.as_str()).collect();
            fault(
                k("support"),
                format!(
                    "= \"{}\": no such support; defined: {}",
                    raw.support,
                    names.join(", ")
                ),
            )
        })?;
    if supports[support].coefficients.is_some() {
        return Err(fault(
            k("support"),
            format!(
                "= \"{}\": a damper needs a support with a scalar stiffness_n_per_m (its design rules use it), not a coefficients table",
                raw.support
            ),
        ));
    }
    let window = match &raw.window_rpm {
        Some(w) => {
            let (a, b) = range(&k("window_rpm"), w, 0.0)?;
            (rpm_to_rad_s(a), rpm_to_rad_s(b))
        }
        None => band,
    };
    let hand = match &raw.hand {
        None => None,
        Some(h) => Some(hand_electrics(h, i)?),
    };
    let geometry = damper_geometry(raw, i, hand.as_ref())?;
    let (hand, hand_damping_ratio) = match (&raw.hand, hand) {
        (Some(h), Some(e)) => {
            let (d, z) = hand_design(h, e, i, &supports[support], &geometry)?;
            (Some(d), z)
        }
        _ => (None, None),
    };
    let limits = raw.limits.as_ref().map(|l| limits(l, i)).transpose()?;
    let bounds = raw.bounds.as_ref().map(|b| bounds(b, i)).transpose()?;
    let rule_band = match &raw.rule_band_rpm {
        Some(w) => {
            let (a, b) = range(&k("rule_band_rpm"), w, 0.0)?;
            (rpm_to_rad_s(a), rpm_to_rad_s(b))
        }
        None => window,
    };
    Ok(DamperSpec {
        site: DamperSite {
            name: raw.name.clone(),
            support,
            geometry,
            window_rad_s: window,
        },
        hand,
        hand_damping_ratio,
        limits,
        bounds,
        rule_band_rad_s: rule_band,
    })
}

/// A hand design's R, N, V and G (SI).
#[derive(Debug, Clone, Copy)]
struct HandElectrics {
    r_ohm: f64,
    n_turns: f64,
    v_volt: f64,
    gap_m: f64,
}

fn hand_electrics(h: &RawHand, i: usize) -> Check<HandElectrics> {
    let kh = |f: &str| format!("dampers[{i}].hand.{f}");
    Ok(HandElectrics {
        r_ohm: positive(&kh("r_ohm"), h.r_ohm)?,
        n_turns: positive(&kh("n_turns"), h.n_turns)?,
        v_volt: non_negative(&kh("v_volt"), h.v_volt)?,
        gap_m: mm_to_m(positive(&kh("gap_mm"), h.gap_mm)?),
    })
}

fn damper_geometry(
    raw: &RawDamper,
    i: usize,
    hand: Option<&HandElectrics>,
) -> Check<DamperGeometry> {
    let k = |f: &str| format!("dampers[{i}].{f}");
    let l0_mh = raw.hand.as_ref().and_then(|h| h.l0_mh);
    let area = match (raw.pole_area_mm2, hand.zip(l0_mh)) {
        (Some(a), _) => mm2_to_m2(positive(&k("pole_area_mm2"), a)?),
        (None, Some((e, l0))) => {
            2.0 * e.gap_m * positive(&format!("dampers[{i}].hand.l0_mh"), l0)? * 1e-3
                / (crate::damper::MU0_H_PER_M * e.n_turns * e.n_turns)
        }
        (None, None) => {
            return Err(fault(
                k("pole_area_mm2"),
                "is required (or give hand.l0_mh, from which A = 2 G L0 / (mu0 N^2))",
            ))
        }
    };
    Ok(DamperGeometry {
        pole_area_m2: area,
        wire_diameter_m: mm_to_m(positive(&k("wire_diameter_mm"), raw.wire_diameter_mm)?),
        turn_length_m: mm_to_m(positive(
            &k("mean_turn_length_mm"),
            raw.mean_turn_length_mm,
        )?),
        resistivity_ohm_m: positive(&k("resistivity_ohm_m"), raw.resistivity_ohm_m)?,
    })
}

/// The hand design, and the damping ratio it was made for if its k_m
/// comes from one (the paper's procedure).
fn hand_design(
    h: &RawHand,
    e: HandElectrics,
    i: usize,
    support: &SupportSpec,
    geometry: &DamperGeometry,
) -> Check<(DamperDesign, Option<f64>)> {
    let kh = |f: &str| format!("dampers[{i}].hand.{f}");
    let (k_m, ratio) = match (h.k_m_n_per_m, h.damping_ratio) {
        (Some(km), None) => (positive(&kh("k_m_n_per_m"), km)?, None),
        (None, Some(z)) => {
            let z = positive(&kh("damping_ratio"), z)?;
            let k_m = paper_k_m(
                z,
                support.stiffness_n_per_m,
                support.mass_kg,
                e.r_ohm,
                e.n_turns,
                e.gap_m,
                geometry,
            );
            (k_m, Some(z))
        }
        (Some(_), Some(_)) => {
            return Err(fault(
                kh("k_m_n_per_m"),
                "give k_m_n_per_m or damping_ratio, not both",
            ))
        }
        (None, None) => {
            return Err(fault(
                format!("dampers[{i}].hand"),
                "give k_m_n_per_m or damping_ratio",
            ))
        }
    };
    Ok((
        DamperDesign {
            r_ohm: e.r_ohm,
            n_turns: e.n_turns,
            v_volt: e.v_volt,
            gap_m: e.gap_m,
            k_m_n_per_m: k_m,
        },
        ratio,
    ))
}

fn limits(l: &RawLimits, i: usize) -> Check<DamperLimits> {
    let kl = |f: &str| format!("dampers[{i}].limits.{f}");
    Ok(DamperLimits {
        v_max_volt: positive(&kl("v_max_volt"), l.v_max_volt)?,
        current_density_max_a_per_m2: positive(
            &kl("current_density_max_a_per_mm2"),
            l.current_density_max_a_per_mm2,
        )? * 1e6,
        flux_density_max_t: positive(&kl("flux_density_max_t"), l.flux_density_max_t)?,
        gap_min_m: mm_to_m(positive(&kl("gap_min_mm"), l.gap_min_mm)?),
        gap_ratio: positive(&kl("gap_ratio"), l.gap_ratio)?,
        stability_margin: non_negative(&kl("stability_margin"), l.stability_margin)?,
    })
}

fn bounds(b: &RawBounds, i: usize) -> Check<PerVar<(f64, f64)>> {
    let kb = |f: &str| format!("dampers[{i}].bounds.{f}");
    let pos_range = |key: String, v: &[f64], scale: f64| -> Check<(f64, f64)> {
        let (a, b) = range(&key, v, 0.0)?;
        if a <= 0.0 {
            return Err(fault(key, format!("= [{a}, {b}]: the lower bound must be greater than 0 (the optimiser works in logarithms)")));
        }
        Ok((a * scale, b * scale))
    };
    Ok(PerVar([
        pos_range(kb("r_ohm"), &b.r_ohm, 1.0)?,
        pos_range(kb("n_turns"), &b.n_turns, 1.0)?,
        pos_range(kb("v_volt"), &b.v_volt, 1.0)?,
        pos_range(kb("gap_mm"), &b.gap_mm, 1e-3)?,
        pos_range(kb("k_m_n_per_m"), &b.k_m_n_per_m, 1.0)?,
    ]))
}

/// Most input shaft elements, and most elements after refinement: beyond
/// this the dense analyses take minutes.
pub const MAX_ELEMENTS: usize = 1000;

fn section(
    key: &str,
    mat: &Material,
    length_m: f64,
    (od, id): (f64, f64),
    right: Option<(f64, f64)>,
    kappa: f64,
) -> Check<BeamSection> {
    for (end, (o, i)) in [Some(("", (od, id))), right.map(|r| ("_right", r))]
        .into_iter()
        .flatten()
    {
        if i >= o {
            return Err(fault(
                format!("{key}.inner_diameter{end}_mm"),
                format!(
                    "= {}: must be smaller than outer_diameter{end}_mm = {}",
                    i * 1e3,
                    o * 1e3
                ),
            ));
        }
    }
    Ok(BeamSection {
        length_m,
        outer_diameter_m: od,
        inner_diameter_m: id,
        youngs_modulus_pa: mat.youngs_modulus_pa,
        shear_modulus_pa: mat.shear_modulus_pa,
        density_kg_per_m3: mat.density_kg_per_m3,
        shear_factor: kappa,
        taper: right
            .filter(|&r| r != (od, id))
            .map(|(o, i)| crate::model::beam::Taper {
                outer_diameter_m: o,
                inner_diameter_m: i,
            }),
    })
}

/// The shaft, in either form: one section over `node_z_mm`, or a list of
/// elements (each its own material, diameters, taper and options).
/// Returns node positions, elements, and the material disks default to.
fn shaft(s: &RawShaft, mats: &[Material]) -> Check<(Vec<f64>, Vec<ShaftElement>, String)> {
    match &s.elements {
        None => uniform_shaft(s, mats),
        Some(list) => element_shaft(s, list, mats),
    }
}

/// One section over `node_z_mm`.
fn uniform_shaft(s: &RawShaft, mats: &[Material]) -> Check<(Vec<f64>, Vec<ShaftElement>, String)> {
    let need = |key: &str| {
        fault(
            format!("shaft.{key}"),
            "is required (or give shaft.elements)",
        )
    };
    let name = s.material.as_deref().ok_or_else(|| need("material"))?;
    let mat = find(mats, "shaft.material", name)?;
    let od = positive(
        "shaft.outer_diameter_mm",
        s.outer_diameter_mm
            .ok_or_else(|| need("outer_diameter_mm"))?,
    )? * 1e-3;
    let id = non_negative(
        "shaft.inner_diameter_mm",
        s.inner_diameter_mm.unwrap_or(0.0),
    )? * 1e-3;
    let kappa = positive(
        "shaft.shear_factor",
        s.shear_factor.ok_or_else(|| need("shear_factor"))?,
    )?;
    let z = s.node_z_mm.as_ref().ok_or_else(|| need("node_z_mm"))?;
    if z.len() < 2 {
        return Err(fault("shaft.node_z_mm", "needs at least two nodes"));
    }
    if z.len() > MAX_ELEMENTS + 1 {
        return Err(fault(
            "shaft.node_z_mm",
            format!("has {} nodes: at most {}", z.len(), MAX_ELEMENTS + 1),
        ));
    }
    for (i, &v) in z.iter().enumerate() {
        finite(&format!("shaft.node_z_mm[{i}]"), v)?;
        if i > 0 && v <= z[i - 1] {
            return Err(fault(
                format!("shaft.node_z_mm[{i}]"),
                format!(
                    "= {v}: nodes must be strictly increasing (previous is {})",
                    z[i - 1]
                ),
            ));
        }
    }
    let z_m: Vec<f64> = z.iter().map(|v| v * 1e-3).collect();
    let elements = z_m
        .windows(2)
        .enumerate()
        .map(|(i, w)| {
            Ok(ShaftElement::new(
                i,
                section("shaft", mat, w[1] - w[0], (od, id), None, kappa)?,
            ))
        })
        .collect::<Check<_>>()?;
    Ok((z_m, elements, name.to_string()))
}

/// A list of elements, each its own material, diameters, taper and options.
fn element_shaft(
    s: &RawShaft,
    list: &[RawElement],
    mats: &[Material],
) -> Check<(Vec<f64>, Vec<ShaftElement>, String)> {
    for key in [
        "material",
        "outer_diameter_mm",
        "inner_diameter_mm",
        "shear_factor",
        "node_z_mm",
    ] {
        let given = match key {
            "material" => s.material.is_some(),
            "outer_diameter_mm" => s.outer_diameter_mm.is_some(),
            "inner_diameter_mm" => s.inner_diameter_mm.is_some(),
            "shear_factor" => s.shear_factor.is_some(),
            _ => s.node_z_mm.is_some(),
        };
        if given {
            return Err(fault(
                format!("shaft.{key}"),
                "give either the uniform shaft (material, diameters, shear_factor, node_z_mm) or shaft.elements, not both",
            ));
        }
    }
    if list.is_empty() || list.len() > MAX_ELEMENTS {
        return Err(fault(
            "shaft.elements",
            format!("has {} elements: give 1..{MAX_ELEMENTS}", list.len()),
        ));
    }
    let mut z = vec![0.0];
    let mut elements = Vec::new();
    for (i, e) in list.iter().enumerate() {
        let (element, layer) = shaft_element(e, i, mats, &elements)?;
        if !layer {
            z.push(z[z.len() - 1] + element.section.length_m);
        }
        elements.push(ShaftElement {
            left: z.len() - 2,
            ..element
        });
    }
    Ok((z, elements, list[0].material.clone()))
}

/// Element `i` of the list (its `left` node still to be set), and whether
/// it is a layer alongside the previous one.
fn shaft_element(
    e: &RawElement,
    i: usize,
    mats: &[Material],
    before: &[ShaftElement],
) -> Check<(ShaftElement, bool)> {
    let key = format!("shaft.elements[{i}]");
    let k = |f: &str| format!("{key}.{f}");
    let mat = find(mats, &k("material"), &e.material)?;
    let l = positive(&k("length_mm"), e.length_mm)? * 1e-3;
    let od = positive(&k("outer_diameter_mm"), e.outer_diameter_mm)? * 1e-3;
    let id = non_negative(&k("inner_diameter_mm"), e.inner_diameter_mm)? * 1e-3;
    let right = match (e.outer_diameter_right_mm, e.inner_diameter_right_mm) {
        (None, None) => None,
        (o, i) => Some((
            positive(&k("outer_diameter_right_mm"), o.unwrap_or(od * 1e3))? * 1e-3,
            non_negative(&k("inner_diameter_right_mm"), i.unwrap_or(id * 1e3))? * 1e-3,
        )),
    };
    // the shear factor from the mean diameters, as ROSS computes it
    let (om, im) = right.map_or((od, id), |(o, i)| ((od + o) / 2.0, (id + i) / 2.0));
    let nu = mat.youngs_modulus_pa / (2.0 * mat.shear_modulus_pa) - 1.0;
    let kappa = match (e.shear_factor, e.shear_method.as_deref()) {
        (Some(v), None) => positive(&k("shear_factor"), v)?,
        (None, None | Some("cowper")) => crate::model::beam::cowper_shear_factor(im / om, nu),
        (None, Some("hutchinson")) => crate::model::beam::hutchinson_shear_factor(im / om, nu),
        (None, Some("ross_hutchinson")) => {
            crate::model::beam::ross_hutchinson_shear_factor(im / om, nu)
        }
        (None, Some("none")) => f64::INFINITY,
        (None, Some(other)) => {
            return Err(fault(
                k("shear_method"),
                format!("= \"{other}\": use cowper, hutchinson, ross_hutchinson or none"),
            ))
        }
        (Some(_), Some(_)) => {
            return Err(fault(
                k("shear_method"),
                "give shear_factor or shear_method, not both",
            ))
        }
    };
    let alpha = non_negative(&k("damping_alpha_per_s"), e.damping_alpha_per_s)?;
    let beta = non_negative(&k("damping_beta_s"), e.damping_beta_s)?;
    if e.layer {
        // alongside the previous element, between the same two nodes
        let Some(prev) = before.last().map(|p: &ShaftElement| p.section.length_m) else {
            return Err(fault(
                k("layer"),
                "the first element cannot be a layer: there is no element to lie alongside",
            ));
        };
        if (l - prev).abs() > 1e-9 * prev {
            return Err(fault(
                k("length_mm"),
                format!(
                    "= {}: a layer must be as long as the element it lies alongside ({} mm)",
                    l * 1e3,
                    prev * 1e3
                ),
            ));
        }
    }
    let element = ShaftElement {
        rotary_inertia: e.rotary_inertia,
        gyroscopic: e.gyroscopic,
        proportional_damping: (alpha, beta),
        ..ShaftElement::new(0, section(&key, mat, l, (od, id), right, kappa)?)
    };
    Ok((element, e.layer))
}

fn validate(raw: &RawProblem, file: &str) -> Check<Problem> {
    let rotor = rotor(raw)?;
    let nodes = rotor.node_z_m.len();
    let supports = supports(raw)?;
    let bearings = bearings(raw, nodes, &supports)?;
    let cases = cases(raw, &rotor.disks)?;
    let run_up = raw
        .run_up
        .as_ref()
        .map(|r| run_up::run_up(r, &cases))
        .transpose()?;
    let (b0, b1) = range("operating.band_rpm", &raw.operating.band_rpm, 0.0)?;
    let band = (rpm_to_rad_s(b0), rpm_to_rad_s(b1));
    let analysis = analysis_settings(&raw.analysis)?;
    let dampers = dampers(raw, &supports, band)?;
    let tolerances = uncertain::tolerances(
        &raw.uncertain,
        &uncertain::Items {
            supports: &supports,
            bearings: {
                let mut site = 0;
                bearings
                    .iter()
                    .map(|b| {
                        let index = b.coefficients.is_none().then(|| {
                            site += 1;
                            site - 1
                        });
                        (b.name.clone(), index)
                    })
                    .collect()
            },
            disks: &rotor.disks,
            dampers: &dampers,
        },
    )?;
    uncertain::no_overlap(&tolerances)?;
    for (i, b) in bearings.iter().enumerate() {
        if b.ball.is_some()
            && b.linear_stiffness_n_per_m.is_none()
            && analysis.gravity_m_per_s2 == 0.0
        {
            return Err(fault(format!("bearings[{i}]"), "with analysis.gravity_m_per_s2 = 0 a ball bearing carries no load and its linear stiffness is undefined: give linear_stiffness_n_per_m"));
        }
    }
    Ok(Problem {
        name: raw.name.clone(),
        description: raw.description.clone(),
        file: file.to_string(),
        node_z_m: rotor.node_z_m,
        refine: raw.mesh.refine as usize,
        elements: rotor.elements,
        disks: rotor.disks,
        point_masses: rotor.point_masses,
        supports,
        bearings,
        cases,
        band_rad_s: band,
        analysis,
        dampers,
        optimizer: optimizer(&raw.optimizer, nodes)?,
        run_up,
        objective: {
            let o = run_up::Objective::from(raw.design.objective);
            if o == run_up::Objective::RunUp && raw.run_up.is_none() {
                return Err(fault(
                    "design.objective",
                    "= \"run_up\": the file has no [run_up] profile to judge the design on",
                ));
            }
            o
        },
        reference: reference(raw)?,
        robust: uncertain::robust_spec(raw.robust.as_ref(), raw.design.robust, &tolerances)?,
        tolerances,
        source: Source::ProblemFile,
    })
}

/// The rotor of a problem: shaft, mesh, disks and point masses.
struct Rotor {
    node_z_m: Vec<f64>,
    elements: Vec<ShaftElement>,
    disks: Vec<Disk>,
    point_masses: Vec<(usize, f64)>,
}

fn rotor(raw: &RawProblem) -> Check<Rotor> {
    if raw.name.trim().is_empty() || raw.name.contains(['/', '\\']) {
        return Err(fault(
            "name",
            format!(
                "= \"{}\": must be a non-empty name without slashes (it names the results folder)",
                raw.name
            ),
        ));
    }
    if raw.materials.is_empty() {
        return Err(fault("materials", "define at least one material"));
    }
    unique("materials", raw.materials.iter().map(|m| &m.name))?;
    let mats: Vec<Material> = raw
        .materials
        .iter()
        .enumerate()
        .map(|(i, m)| material(m, i))
        .collect::<Check<_>>()?;
    let (node_z_m, elements, shaft_material) = shaft(&raw.shaft, &mats)?;
    let nodes = node_z_m.len();
    if raw.mesh.refine < 1 || raw.mesh.refine > MAX_REFINE {
        return Err(fault(
            "mesh.refine",
            format!("= {}: must be 1..{MAX_REFINE}", raw.mesh.refine),
        ));
    }
    if elements.len() * raw.mesh.refine as usize > 2 * MAX_ELEMENTS {
        return Err(fault(
            "mesh.refine",
            format!(
                "= {}: {} elements after refinement, at most {}",
                raw.mesh.refine,
                elements.len() * raw.mesh.refine as usize,
                2 * MAX_ELEMENTS
            ),
        ));
    }
    unique("disks", raw.disks.iter().map(|d| &d.name))?;
    let disks: Vec<Disk> = raw
        .disks
        .iter()
        .enumerate()
        .map(|(i, d)| disk(d, i, nodes, &mats, &shaft_material))
        .collect::<Check<_>>()?;
    let point_masses = raw
        .point_masses
        .iter()
        .enumerate()
        .map(|(i, p)| {
            Ok((
                node_index(&format!("point_masses[{i}].node"), p.node, nodes)?,
                positive(&format!("point_masses[{i}].mass_kg"), p.mass_kg)?,
            ))
        })
        .collect::<Check<Vec<_>>>()?;
    Ok(Rotor {
        node_z_m,
        elements,
        disks,
        point_masses,
    })
}

fn supports(raw: &RawProblem) -> Check<Vec<SupportSpec>> {
    unique("supports", raw.supports.iter().map(|d| &d.name))?;
    raw.supports
        .iter()
        .enumerate()
        .map(|(i, x)| {
            let k = |f: &str| format!("supports[{i}].{f}");
            let table = match &x.coefficients {
                Some(c) => Some(coefficients(c, &k("coefficients"))?),
                None => None,
            };
            let stiffness =
                match (x.stiffness_n_per_m, &table) {
                    (Some(v), None) => positive(&k("stiffness_n_per_m"), v)?,
                    (None, Some(t)) => t.at(t.speeds_rad_s[0]).0[0][0],
                    (Some(_), Some(_)) => return Err(fault(
                        k("coefficients"),
                        "give stiffness_n_per_m (with damping_ns_per_m) or coefficients, not both",
                    )),
                    (None, None) => {
                        return Err(fault(
                            k("stiffness_n_per_m"),
                            "is required (or give the coefficients table)",
                        ))
                    }
                };
            Ok(SupportSpec {
                name: x.name.clone(),
                mass_kg: positive(&k("mass_kg"), x.mass_kg)?,
                stiffness_n_per_m: stiffness,
                damping_ns_per_m: non_negative(&k("damping_ns_per_m"), x.damping_ns_per_m)?,
                coefficients: table,
            })
        })
        .collect::<Check<_>>()
}

fn bearings(raw: &RawProblem, nodes: usize, supports: &[SupportSpec]) -> Check<Vec<BearingSpec>> {
    if raw.bearings.is_empty() {
        return Err(fault(
            "bearings",
            "define at least one bearing: the rotor is otherwise unrestrained",
        ));
    }
    unique("bearings", raw.bearings.iter().map(|d| &d.name))?;
    let bearings: Vec<BearingSpec> = raw
        .bearings
        .iter()
        .enumerate()
        .map(|(i, b)| bearing(b, i, nodes, supports))
        .collect::<Check<_>>()?;
    for (i, b) in bearings.iter().enumerate() {
        if let Some(j) = bearings[..i].iter().position(|o| o.node == b.node) {
            return Err(fault(
                format!("bearings[{i}].node"),
                format!(
                    "= {}: bearings[{j}] is on the same node; one bearing per node",
                    b.node + 1
                ),
            ));
        }
        if let Some(sup) = b.support {
            if let Some(j) = bearings[..i].iter().position(|o| o.support == Some(sup)) {
                return Err(fault(
                    format!("bearings[{i}].support"),
                    format!(
                        "= \"{}\": bearings[{j}] sits on that support already",
                        supports[sup].name
                    ),
                ));
            }
        }
    }
    for (j, sup) in supports.iter().enumerate() {
        if !bearings.iter().any(|b| b.support == Some(j)) {
            return Err(fault(
                format!("supports[{j}].name"),
                format!("= \"{}\": no bearing sits on this support", sup.name),
            ));
        }
    }
    Ok(bearings)
}

fn cases(raw: &RawProblem, disks: &[Disk]) -> Check<Vec<UnbalanceCase>> {
    unique(
        "unbalance_cases",
        raw.unbalance_cases.iter().map(|d| &d.name),
    )?;
    Ok(if raw.unbalance_cases.is_empty() {
        vec![UnbalanceCase::phased("static", vec![0.0; disks.len()])]
    } else {
        raw.unbalance_cases
            .iter()
            .enumerate()
            .map(|(i, c)| case(i, c, disks))
            .collect::<Check<_>>()?
    })
}

fn case(i: usize, c: &RawCase, disks: &[Disk]) -> Check<UnbalanceCase> {
    let key = format!("unbalance_cases[{i}].disk_phase_deg");
    match (c.kind.as_deref(), &c.disk_phase_deg) {
        (Some("worst_phase"), None) => Ok(UnbalanceCase {
            name: c.name.clone(),
            phases_rad: vec![0.0; disks.len()],
            kind: CaseKind::WorstPhase,
        }),
        (Some("worst_phase"), Some(_)) => Err(fault(
            key,
            "is given for a worst_phase case: it takes the worst phases itself; leave the phases out",
        )),
        (None | Some("phases"), None) => Err(fault(
            key,
            "is missing: give one phase per disk, in file order, or kind = \"worst_phase\"",
        )),
        (None | Some("phases"), Some(deg)) => {
            if deg.len() != disks.len() {
                return Err(fault(
                    key,
                    format!(
                        "has {} phases for {} disks: give one per disk, in file order",
                        deg.len(),
                        disks.len()
                    ),
                ));
            }
            let phases = deg
                .iter()
                .map(|&p| finite(&key, p).map(f64::to_radians))
                .collect::<Check<_>>()?;
            Ok(UnbalanceCase::phased(c.name.clone(), phases))
        }
        (Some(other), _) => Err(fault(
            format!("unbalance_cases[{i}].kind"),
            format!("= \"{other}\": must be \"phases\" or \"worst_phase\""),
        )),
    }
}

fn analysis_settings(a: &RawAnalysis) -> Check<AnalysisSettings> {
    let g = non_negative("analysis.gravity_m_per_s2", a.gravity_m_per_s2)?;
    if !(1..=100).contains(&a.branches) {
        return Err(fault(
            "analysis.branches",
            format!("= {}: must be 1..100", a.branches),
        ));
    }
    Ok(AnalysisSettings {
        gravity_m_per_s2: g,
        campbell: grid(
            "analysis.campbell_rpm",
            &a.campbell_rpm,
            "analysis.campbell_step_rpm",
            a.campbell_step_rpm,
        )?,
        response: grid(
            "analysis.response_rpm",
            &a.response_rpm,
            "analysis.response_step_rpm",
            a.response_step_rpm,
        )?,
        branches: a.branches as usize,
    })
}

fn dampers(raw: &RawProblem, supports: &[SupportSpec], band: (f64, f64)) -> Check<Vec<DamperSpec>> {
    unique("dampers", raw.dampers.iter().map(|d| &d.name))?;
    let dampers: Vec<DamperSpec> = raw
        .dampers
        .iter()
        .enumerate()
        .map(|(i, d)| damper(d, i, supports, band))
        .collect::<Check<_>>()?;
    for (i, d) in dampers.iter().enumerate() {
        if let Some(j) = dampers[..i]
            .iter()
            .position(|o| o.site.support == d.site.support)
        {
            return Err(fault(
                format!("dampers[{i}].support"),
                format!("dampers[{j}] acts on that support already"),
            ));
        }
    }
    Ok(dampers)
}

fn optimizer(o: &RawOptimizer, nodes: usize) -> Check<OptimizerSpec> {
    Ok(OptimizerSpec {
        power_budget_w: o
            .power_budget_w
            .map(|v| positive("optimizer.power_budget_w", v))
            .transpose()?,
        support_power_budget_w: o
            .support_power_budget_w
            .map(|v| positive("optimizer.support_power_budget_w", v))
            .transpose()?,
        pole_zero_rules: o.pole_zero_rules,
        starts: if (1..=256).contains(&o.starts) {
            o.starts as usize
        } else {
            return Err(fault(
                "optimizer.starts",
                format!("= {}: must be 1..256", o.starts),
            ));
        },
        max_iterations: if (1..=10_000).contains(&o.max_iterations) {
            o.max_iterations as usize
        } else {
            return Err(fault(
                "optimizer.max_iterations",
                format!("= {}: must be 1..10000", o.max_iterations),
            ));
        },
        response_nodes: match &o.response_nodes {
            None => None,
            Some(v) => {
                if v.is_empty() {
                    return Err(fault(
                        "optimizer.response_nodes",
                        "is empty: name at least one node, or leave it out for the disks",
                    ));
                }
                Some(
                    v.iter()
                        .enumerate()
                        .map(|(i, &n)| {
                            node_index(&format!("optimizer.response_nodes[{i}]"), n, nodes)
                        })
                        .collect::<Check<_>>()?,
                )
            }
        },
        pareto_budgets: if (2..=200).contains(&o.pareto_budgets) {
            o.pareto_budgets as usize
        } else {
            return Err(fault(
                "optimizer.pareto_budgets",
                format!("= {}: must be 2..200", o.pareto_budgets),
            ));
        },
        pareto_power_w: {
            let (a, b) = range("optimizer.pareto_power_w", &o.pareto_power_w, 0.0)?;
            if a <= 0.0 {
                return Err(fault(
                    "optimizer.pareto_power_w",
                    "the lowest budget must be greater than 0 (the budgets are log-spaced)",
                ));
            }
            (a, b)
        },
    })
}

fn reference(raw: &RawProblem) -> Check<Option<Reference>> {
    Ok(match &raw.reference {
        None => None,
        Some(r) => {
            for (i, &v) in r.forward_critical_speeds_rpm.iter().enumerate() {
                positive(&format!("reference.forward_critical_speeds_rpm[{i}]"), v)?;
            }
            Some(Reference {
                source: r.source.clone(),
                forward_critical_speeds_rpm: r.forward_critical_speeds_rpm.clone(),
                assumptions: r.assumptions.clone(),
            })
        }
    })
}

fn input_error(
    src: &str,
    file: &str,
    key: String,
    message: String,
    offset: Option<usize>,
) -> InputError {
    let span = offset.map(|o| o..o).or_else(|| spans::span_of(src, &key));
    let (line, column) = span.map_or((0, 0), |s| spans::line_col(src, s.start));
    InputError {
        file: file.to_string(),
        line,
        column,
        key,
        message,
    }
}

/// The link for a coefficient table: a constant one for a single speed.
fn table_link(name: &str, a: Point, b: Option<Point>, t: &CoefficientTable) -> Link {
    if t.speeds_rad_s.len() == 1 {
        let (k, c) = t.at(t.speeds_rad_s[0]);
        Link {
            stiffness_n_per_m: k,
            damping_ns_per_m: c,
            ..Link::isotropic(name, a, b, 0.0, 0.0)
        }
    } else {
        Link::tabulated(name, a, b, t.clone())
    }
}

impl Problem {
    /// Refuse `optimizer.pareto_power_w` where neighbouring budgets of the
    /// fronts would be under [`MIN_BUDGET_STEP`] apart: the front reports
    /// each budget's design from the one below (`front::reported`), and its
    /// folds are located to 0.1 % of the budget, so neighbours closer than
    /// that are one budget twice. Only the fronts form those budgets: the
    /// commands that build them ask this of the file (`src`, to name the
    /// line), the others take the file without it.
    pub fn check_front_budgets(&self, src: &str, file: &str) -> Result<(), InputError> {
        self.front_budgets_refused().map_or(Ok(()), |e| {
            Err(input_error(src, file, e.key, e.message, None))
        })
    }

    /// [`Problem::check_front_budgets`] without the file: the refusal, if
    /// any, with no line (for a library caller that built the problem).
    pub fn front_budgets_refused(&self) -> Option<InputError> {
        let ((a, b), n) = (self.optimizer.pareto_power_w, self.optimizer.pareto_budgets);
        let step = (b / a).powf(1.0 / (n as f64 - 1.0)) - 1.0;
        (step.is_nan() || step < MIN_BUDGET_STEP).then(|| InputError {
            file: "(problem)".into(),
            line: 0,
            column: 0,
            key: "optimizer.pareto_power_w".into(),
            message: format!(
                "= [{a}, {b}] with pareto_budgets = {n}: neighbouring budgets would be {step:.2e} apart (relative), less than {MIN_BUDGET_STEP:e}; widen the range or give fewer budgets"
            ),
        })
    }

    /// Parse and validate problem text; `file` names it in messages.
    pub fn from_toml(src: &str, file: &str) -> Result<Problem, InputError> {
        let raw: RawProblem = toml::from_str(src).map_err(|e| {
            let offset = e.span().map(|s| s.start);
            // a syntax error leaves no tree to walk: name the key on that line
            let line_key = |o: usize| -> Option<String> {
                let start = src[..o.min(src.len())].rfind('\n').map_or(0, |p| p + 1);
                let line = src[start..].lines().next().unwrap_or("");
                let k = line
                    .split('=')
                    .next()
                    .unwrap_or("")
                    .trim()
                    .trim_matches(|c| c == '[' || c == ']')
                    .trim();
                (!k.is_empty() && !k.starts_with('#')).then(|| k.to_string())
            };
            let key = offset
                .map(|o| spans::path_at(src, o))
                .filter(|k| !k.is_empty())
                .or_else(|| offset.and_then(line_key))
                .unwrap_or_else(|| "(document)".into());
            input_error(src, file, key, e.message().trim().to_string(), offset)
        })?;
        validate(&raw, file).map_err(|f| input_error(src, file, f.key, f.message, None))
    }

    /// Read, parse and validate a problem file.
    pub fn from_file(path: &std::path::Path) -> Result<Problem, InputError> {
        let file = path.display().to_string();
        let src = std::fs::read_to_string(path).map_err(|e| InputError {
            file: file.clone(),
            line: 0,
            column: 0,
            key: "(file)".into(),
            message: format!("cannot read: {e}"),
        })?;
        Problem::from_toml(&src, &file)
    }

    /// The elements of the refined mesh, each with the index of the input
    /// element it is part of: each input element split `refine` times
    /// (tapered ones into tapered parts).
    pub fn refined_elements(&self) -> Vec<(usize, ShaftElement)> {
        let r = self.refine;
        self.elements
            .iter()
            .enumerate()
            .flat_map(|(i, e)| {
                (0..r).map(move |k| {
                    let part = e
                        .section
                        .part(k as f64 / r as f64, (k + 1) as f64 / r as f64);
                    (
                        i,
                        ShaftElement {
                            left: e.left * r + k,
                            section: part,
                            ..*e
                        },
                    )
                })
            })
            .collect()
    }

    /// The same problem with another mesh refinement.
    pub fn with_refine(&self, refine: usize) -> Problem {
        Problem {
            refine,
            ..self.clone()
        }
    }

    /// The hand designs of all dampers, if every damper has one.
    pub fn hand_dampers(&self) -> Option<Vec<FittedDamper>> {
        self.dampers
            .iter()
            .map(|d| {
                d.hand.map(|h| FittedDamper {
                    site: d.site.clone(),
                    design: h,
                })
            })
            .collect()
    }

    /// Map the problem onto its refined mesh: nodes, elements, disks,
    /// point masses, supports and bearings (each with its given stiffness;
    /// ball bearings without one are linearised by `analysis::statics`).
    pub fn mesh(&self) -> Meshed {
        let r = self.refine;
        let mut z = Vec::new();
        for w in self.node_z_m.windows(2) {
            for k in 0..r {
                z.push(w[0] + (w[1] - w[0]) * k as f64 / r as f64);
            }
        }
        z.push(*self.node_z_m.last().expect("validated: two nodes or more"));
        let input_nodes: Vec<usize> = (0..self.node_z_m.len()).map(|i| i * r).collect();
        let model = Model {
            node_z_m: z,
            elements: self
                .refined_elements()
                .into_iter()
                .map(|(_, e)| e)
                .collect(),
            disks: self
                .disks
                .iter()
                .map(|d| Disk {
                    node: input_nodes[d.node],
                    ..d.clone()
                })
                .collect(),
            point_masses: self
                .point_masses
                .iter()
                .map(|&(n, m)| (input_nodes[n], m))
                .collect(),
            supports: self
                .supports
                .iter()
                .map(|s| SupportMass {
                    name: s.name.clone(),
                    mass_kg: s.mass_kg,
                })
                .collect(),
            bearings: self
                .bearings
                .iter()
                .filter(|b| b.coefficients.is_none())
                .map(|b| BearingSite {
                    name: b.name.clone(),
                    node: input_nodes[b.node],
                    support: b.support,
                    ball: b.ball,
                    linear_stiffness_n_per_m: b.linear_stiffness_n_per_m.unwrap_or(0.0),
                    linear_damping_ns_per_m: b.damping_ns_per_m,
                })
                .collect(),
            links: self.links(&input_nodes),
        };
        Meshed {
            model,
            bearings: self.bearing_entries(),
            input_nodes,
        }
    }

    /// The supports' springs to the casing, then the bearings with a
    /// coefficient table, as links.
    fn links(&self, input_nodes: &[usize]) -> Vec<Link> {
        self.supports
            .iter()
            .enumerate()
            .map(|(j, s)| match &s.coefficients {
                Some(t) => table_link(&s.name, Point::Support(j), None, t),
                None => Link::isotropic(
                    &s.name,
                    Point::Support(j),
                    None,
                    s.stiffness_n_per_m,
                    s.damping_ns_per_m,
                ),
            })
            .chain(self.bearings.iter().filter_map(|b| {
                b.coefficients.as_ref().map(|t| {
                    table_link(
                        &b.name,
                        Point::Rotor(input_nodes[b.node]),
                        b.support.map(Point::Support),
                        t,
                    )
                })
            }))
            .collect()
    }

    /// Each bearing as the mesh holds it: a site among the model's
    /// bearings (those without a table, in order), or a table link.
    fn bearing_entries(&self) -> Vec<BearingEntry> {
        let mut index = 0;
        self.bearings
            .iter()
            .map(|b| match &b.coefficients {
                Some(t) => BearingEntry::Table {
                    name: b.name.clone(),
                    stiffness: t.at(t.speeds_rad_s[0]).0,
                    over_speed: t.speeds_rad_s.len() > 1,
                },
                None => {
                    index += 1;
                    BearingEntry::Site {
                        index: index - 1,
                        given: b.linear_stiffness_n_per_m.is_some(),
                    }
                }
            })
            .collect()
    }
}
