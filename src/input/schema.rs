//! The problem file as written: edge units in the key names, every table
//! closed to unknown keys. See docs/problem-format.md.
// The keys are documented in docs/problem-format.md, next to their units.
#![allow(missing_docs)]

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawProblem {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub materials: Vec<RawMaterial>,
    pub shaft: RawShaft,
    #[serde(default)]
    pub mesh: RawMesh,
    #[serde(default)]
    pub disks: Vec<RawDisk>,
    #[serde(default)]
    pub point_masses: Vec<RawPointMass>,
    #[serde(default)]
    pub supports: Vec<RawSupport>,
    pub bearings: Vec<RawBearing>,
    #[serde(default)]
    pub unbalance_cases: Vec<RawCase>,
    pub operating: RawOperating,
    #[serde(default)]
    pub analysis: RawAnalysis,
    #[serde(default)]
    pub dampers: Vec<RawDamper>,
    #[serde(default)]
    pub optimizer: RawOptimizer,
    #[serde(default)]
    pub design: RawDesign,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub run_up: Option<RawRunUp>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference: Option<RawReference>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub uncertain: Vec<super::uncertain::RawUncertain>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robust: Option<super::uncertain::RawRobust>,
}

/// What the design is judged on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RawObjective {
    /// The steady-state (harmonic) peak over the band.
    #[default]
    Steady,
    /// The peak over the run-up profile (nonlinear transient).
    RunUp,
}

#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawDesign {
    #[serde(default)]
    pub objective: RawObjective,
    #[serde(default)]
    pub robust: bool,
}

/// How the machine is run through its band: a ramp or a speed-time table.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawRunUp {
    pub from_rpm: Option<f64>,
    pub to_rpm: Option<f64>,
    pub rate_rpm_per_s: Option<f64>,
    /// `[[t_s, rpm], ...]`, times increasing.
    pub speed_table: Option<Vec<Vec<f64>>>,
    /// Unbalance cases to run (default: every case).
    pub cases: Option<Vec<String>>,
    #[serde(default = "cage_phases")]
    pub cage_phases: i64,
    pub rates_rpm_per_s: Option<Vec<f64>>,
    #[serde(default = "reduction_cutoff")]
    pub reduction_cutoff_hz: f64,
    pub energy_budget_j: Option<f64>,
    #[serde(default = "window_min")]
    pub window_min_rpm: f64,
    #[serde(default = "run_up_dt")]
    pub dt_s: f64,
    /// The reduced model's step (default: `dt_s`).
    pub reduced_dt_s: Option<f64>,
}

fn cage_phases() -> i64 {
    4
}
fn reduction_cutoff() -> f64 {
    1000.0
}
fn window_min() -> f64 {
    100.0
}
fn run_up_dt() -> f64 {
    1e-4
}

/// Published figures the results are compared with, and the modelling
/// assumptions the report must state.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawReference {
    pub source: String,
    #[serde(default)]
    pub forward_critical_speeds_rpm: Vec<f64>,
    #[serde(default)]
    pub assumptions: Vec<String>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawOptimizer {
    pub power_budget_w: Option<f64>,
    pub support_power_budget_w: Option<f64>,
    #[serde(default = "yes")]
    pub pole_zero_rules: bool,
    #[serde(default = "starts")]
    pub starts: i64,
    #[serde(default = "iterations")]
    pub max_iterations: i64,
    pub response_nodes: Option<Vec<i64>>,
    #[serde(default = "pareto_budgets")]
    pub pareto_budgets: i64,
    #[serde(default = "pareto_range")]
    pub pareto_power_w: Vec<f64>,
}

fn yes() -> bool {
    true
}
fn starts() -> i64 {
    8
}
fn iterations() -> i64 {
    100
}
fn pareto_budgets() -> i64 {
    16
}
fn pareto_range() -> Vec<f64> {
    vec![1e-3, 10.0]
}

impl Default for RawOptimizer {
    fn default() -> Self {
        RawOptimizer {
            power_budget_w: None,
            support_power_budget_w: None,
            pole_zero_rules: yes(),
            starts: starts(),
            max_iterations: iterations(),
            response_nodes: None,
            pareto_budgets: pareto_budgets(),
            pareto_power_w: pareto_range(),
        }
    }
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawBounds {
    pub r_ohm: Vec<f64>,
    pub n_turns: Vec<f64>,
    pub v_volt: Vec<f64>,
    pub gap_mm: Vec<f64>,
    pub k_m_n_per_m: Vec<f64>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawMaterial {
    pub name: String,
    pub youngs_modulus_gpa: f64,
    pub density_kg_per_m3: f64,
    pub poisson_ratio: Option<f64>,
    pub shear_modulus_gpa: Option<f64>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawShaft {
    pub material: Option<String>,
    pub outer_diameter_mm: Option<f64>,
    pub inner_diameter_mm: Option<f64>,
    pub shear_factor: Option<f64>,
    pub node_z_mm: Option<Vec<f64>>,
    pub elements: Option<Vec<RawElement>>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawElement {
    pub length_mm: f64,
    pub material: String,
    pub outer_diameter_mm: f64,
    #[serde(default)]
    pub inner_diameter_mm: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub outer_diameter_right_mm: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inner_diameter_right_mm: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shear_factor: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shear_method: Option<String>,
    #[serde(default = "yes", skip_serializing_if = "is_true")]
    pub rotary_inertia: bool,
    #[serde(default = "yes", skip_serializing_if = "is_true")]
    pub gyroscopic: bool,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub damping_alpha_per_s: f64,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub damping_beta_s: f64,
    #[serde(default, skip_serializing_if = "is_false")]
    pub layer: bool,
}

fn is_false(b: &bool) -> bool {
    !*b
}

fn is_true(b: &bool) -> bool {
    *b
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawMesh {
    #[serde(default = "default_refine")]
    pub refine: i64,
}

fn default_refine() -> i64 {
    2
}

impl Default for RawMesh {
    fn default() -> Self {
        RawMesh {
            refine: default_refine(),
        }
    }
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawDisk {
    pub name: String,
    pub node: i64,
    pub material: Option<String>,
    pub outer_diameter_mm: Option<f64>,
    pub bore_mm: Option<f64>,
    pub thickness_mm: Option<f64>,
    pub mass_kg: Option<f64>,
    pub polar_inertia_kg_m2: Option<f64>,
    pub diametral_inertia_kg_m2: Option<f64>,
    #[serde(default)]
    pub eccentricity_um: f64,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawPointMass {
    pub node: i64,
    pub mass_kg: f64,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawSupport {
    pub name: String,
    pub mass_kg: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stiffness_n_per_m: Option<f64>,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub damping_ns_per_m: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coefficients: Option<RawCoefficients>,
}

/// A coefficient: one value, or one per table speed.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(untagged)]
pub enum RawValues {
    One(f64),
    Many(Vec<f64>),
}

/// Linear stiffness and damping, cross terms included, optionally over speed.
#[derive(Debug, Clone, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RawCoefficients {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub speeds_rpm: Option<Vec<f64>>,
    pub kxx_n_per_m: Option<RawValues>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kxy_n_per_m: Option<RawValues>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kyx_n_per_m: Option<RawValues>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kyy_n_per_m: Option<RawValues>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cxx_ns_per_m: Option<RawValues>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cxy_ns_per_m: Option<RawValues>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cyx_ns_per_m: Option<RawValues>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cyy_ns_per_m: Option<RawValues>,
}

#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum RawBearingKind {
    Ball,
    Linear,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawBearing {
    pub name: String,
    pub node: i64,
    pub support: Option<String>,
    #[serde(rename = "type")]
    pub kind: RawBearingKind,
    pub balls: Option<i64>,
    pub clearance_um: Option<f64>,
    pub contact_stiffness_n_per_m1_5: Option<f64>,
    pub inner_race_radius_mm: Option<f64>,
    pub outer_race_radius_mm: Option<f64>,
    pub linear_stiffness_n_per_m: Option<f64>,
    #[serde(default)]
    pub damping_ns_per_m: f64,
    pub coefficients: Option<RawCoefficients>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawCase {
    pub name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disk_phase_deg: Option<Vec<f64>>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawOperating {
    pub band_rpm: Vec<f64>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawAnalysis {
    #[serde(default = "gravity")]
    pub gravity_m_per_s2: f64,
    #[serde(default = "campbell_range")]
    pub campbell_rpm: Vec<f64>,
    #[serde(default = "campbell_step")]
    pub campbell_step_rpm: f64,
    #[serde(default = "response_range")]
    pub response_rpm: Vec<f64>,
    #[serde(default = "response_step")]
    pub response_step_rpm: f64,
    #[serde(default = "branches")]
    pub branches: i64,
}

fn gravity() -> f64 {
    9.81
}
fn campbell_range() -> Vec<f64> {
    vec![0.0, 6000.0]
}
fn campbell_step() -> f64 {
    100.0
}
fn response_range() -> Vec<f64> {
    vec![500.0, 6000.0]
}
fn response_step() -> f64 {
    5.0
}
fn branches() -> i64 {
    12
}

impl Default for RawAnalysis {
    fn default() -> Self {
        RawAnalysis {
            gravity_m_per_s2: gravity(),
            campbell_rpm: campbell_range(),
            campbell_step_rpm: campbell_step(),
            response_rpm: response_range(),
            response_step_rpm: response_step(),
            branches: branches(),
        }
    }
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawDamper {
    pub name: String,
    pub support: String,
    pub wire_diameter_mm: f64,
    pub mean_turn_length_mm: f64,
    #[serde(default = "copper")]
    pub resistivity_ohm_m: f64,
    pub pole_area_mm2: Option<f64>,
    pub window_rpm: Option<Vec<f64>>,
    pub rule_band_rpm: Option<Vec<f64>>,
    pub hand: Option<RawHand>,
    pub limits: Option<RawLimits>,
    pub bounds: Option<RawBounds>,
}

fn copper() -> f64 {
    1.72e-8
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawHand {
    pub r_ohm: f64,
    pub n_turns: f64,
    pub v_volt: f64,
    pub gap_mm: f64,
    pub k_m_n_per_m: Option<f64>,
    pub damping_ratio: Option<f64>,
    pub l0_mh: Option<f64>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawLimits {
    pub v_max_volt: f64,
    pub current_density_max_a_per_mm2: f64,
    pub flux_density_max_t: f64,
    pub gap_min_mm: f64,
    pub gap_ratio: f64,
    #[serde(default = "margin")]
    pub stability_margin: f64,
}

fn margin() -> f64 {
    0.1
}
