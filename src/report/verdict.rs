//! The verdict in words: the study's [`Findings`] as sentences, each
//! saying its scenario. report.html puts them first, `run` prints them
//! last. Nothing is computed here beyond unit conversion.

use crate::study::findings::{
    ConstraintFinding, Findings, TransientFinding, TransientProfile, STEADY_TIME_CONSTANTS,
};
use crate::study::{DesignKind, Study};
use crate::units::{m_to_um, rad_s_to_rpm};

/// One paragraph of the verdict: a short heading and its sentences.
#[derive(Debug, Clone, PartialEq)]
pub struct Paragraph {
    /// What it is about.
    pub heading: &'static str,
    /// Its sentences.
    pub sentences: Vec<String>,
}

/// What a constraint means, in words, from its name `damper.kind`.
pub fn constraint_words(name: &str) -> String {
    let (who, kind) = name.split_once('.').unwrap_or(("", name));
    let what = match kind {
        "zero_below_band" => "damper zero w_z against the band start (rule: w_z <= band start)",
        "pole_above_band" => "damper pole w_RL against the band end (rule: w_RL >= band end)",
        "support_orbit" => "support orbit against the air-gap limit eta G",
        "stability" => "(1 + margin)(-k_EM) against k_m (static stiffness)",
        "coil_resistance" => "coil wire resistance against R",
        "current_density" => "current density against its limit",
        "flux_density" => "bias flux density against its limit",
        "voltage" => "voltage against V_max",
        "gap_min" => "smallest buildable gap against G",
        "support_power" => "support power against its budget",
        "total_power" => "total power against the budget",
        other => other,
    };
    if who.is_empty() {
        what.to_string()
    } else {
        format!("{who}: {what}")
    }
}

/// A violated or binding constraint as "name (what): ratio x its limit".
pub fn constraint_phrase(c: &ConstraintFinding) -> String {
    let at_worst = if c.samples > 1 {
        format!(", worst of {} peaks", c.samples)
    } else {
        String::new()
    };
    format!(
        "{} ({}): {:.3} x its limit, {:+.1} %{at_worst}",
        c.name,
        constraint_words(&c.name),
        c.ratio,
        100.0 * c.value
    )
}

fn objective_paragraph(f: &Findings) -> Paragraph {
    let mut s = Vec::new();
    let base = f
        .objectives
        .iter()
        .find(|o| o.design == DesignKind::Baseline);
    for o in &f.objectives {
        let change = o.change_percent.map_or(String::new(), |c| {
            format!(" ({c:+.1} % against the baseline)")
        });
        let bad = if o.acceptable {
            ""
        } else {
            " NOT ACCEPTABLE: unstable or without static stiffness"
        };
        s.push(format!(
            "{}: {:.1} um{change}, disk {} in the {} case at {:.0} rpm{bad}.",
            o.design,
            m_to_um(o.objective_m),
            o.disk,
            o.case,
            rad_s_to_rpm(o.speed_rad_s)
        ));
    }
    if let (Some(b), Some(h), Some(opt)) = (
        base,
        f.objectives.iter().find(|o| o.design == DesignKind::Hand),
        f.objectives
            .iter()
            .find(|o| o.design == DesignKind::Optimised),
    ) {
        if h.objective_m < opt.objective_m && f.hand.as_ref().is_some_and(|x| !x.feasible) {
            s.push(format!(
                "The hand design looks better ({:.1} um) than the optimum ({:.1} um) only because it breaks the spec (below); against the baseline's {:.1} um the optimum is the best design that keeps it.",
                m_to_um(h.objective_m),
                m_to_um(opt.objective_m),
                m_to_um(b.objective_m)
            ));
        }
    }
    Paragraph {
        heading: "Objective: the largest disk orbit",
        sentences: std::iter::once(format!("Scenario: {}.", f.scenario))
            .chain(s)
            .collect(),
    }
}

fn hand_paragraph(f: &Findings) -> Option<Paragraph> {
    let h = f.hand.as_ref()?;
    let mut s = Vec::new();
    if h.feasible {
        s.push("The hand design keeps every constraint of the spec.".into());
    } else {
        s.push(format!(
            "The hand design is infeasible: it violates {} constraint{} of the spec (linear steady state, nominal, at the problem's budget):",
            h.violated.len(),
            if h.violated.len() == 1 { "" } else { "s" }
        ));
        s.extend(h.violated.iter().map(constraint_phrase));
    }
    Some(Paragraph {
        heading: "Hand design",
        sentences: s,
    })
}

fn optimum_paragraph(f: &Findings) -> Option<Paragraph> {
    let o = f.optimum.as_ref()?;
    let mut s = vec![format!(
        "{} at {:.4} W of a {:.4} W budget (total, all dampers, both axes).",
        if o.feasible {
            "The optimum is feasible"
        } else {
            "The optimiser found NO feasible design"
        },
        o.power_w,
        o.power_budget_w
    )];
    if !o.binding.is_empty() {
        s.push(format!(
            "Binding constraints (at their limit): {}.",
            o.binding
                .iter()
                .map(|n| format!("{n} ({})", constraint_words(n)))
                .collect::<Vec<_>>()
                .join("; ")
        ));
    }
    if !o.on_bounds.is_empty() {
        s.push(format!(
            "On a variable bound: {}.",
            o.on_bounds
                .iter()
                .map(|b| format!("{} {} {} ({:.4e})", b.damper, b.variable, b.bound, b.value))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    Some(Paragraph {
        heading: "Optimum",
        sentences: s,
    })
}

fn damping_paragraph(f: &Findings) -> Option<Paragraph> {
    if f.damping.is_empty() {
        return None;
    }
    let mut s = Vec::new();
    for d in &f.damping {
        let c: Vec<String> = d
            .c_eq_at_critical
            .iter()
            .map(|(rpm, c)| format!("{c:.3} at {rpm:.0} rpm"))
            .collect();
        if c.is_empty() {
            continue;
        }
        s.push(format!(
            "{} design, damper {}: exact c_eq {} N s/m, against the support's own {:.2} N s/m (linear, at the baseline's critical speeds in the band).",
            d.design,
            d.damper,
            c.join(", "),
            d.support_damping_ns_per_m
        ));
    }
    (!s.is_empty()).then_some(Paragraph {
        heading: "Damping added",
        sentences: s,
    })
}

fn orbit_paragraph(f: &Findings) -> Option<Paragraph> {
    let mut s = Vec::new();
    for (o, limit) in f
        .support_orbits
        .iter()
        .filter_map(|o| o.limit_m.map(|l| (o, l)))
    {
        s.push(format!(
            "{} design, support {}: {:.1} um at {:.0} rpm ({} case) against eta G = {:.1} um: {:.2} x the limit.",
            o.design,
            o.support,
            m_to_um(o.orbit_m),
            rad_s_to_rpm(o.speed_rad_s),
            o.case,
            m_to_um(limit),
            o.orbit_m / limit
        ));
    }
    (!s.is_empty()).then_some(Paragraph {
        heading: "Support orbits (linear steady state, worst case, grid speeds in the band)",
        sentences: s,
    })
}

/// One transient check in words: what it shows, and what it cannot.
pub fn transient_sentence(t: &TransientFinding) -> String {
    let (what, linear) = match &t.profile {
        TransientProfile::Constant { speed_rpm } => (
            format!("constant {speed_rpm:.0} rpm for {:.2} s", t.duration_s),
            format!(
                "the linear steady state there is {:.1} um",
                m_to_um(t.linear_m)
            ),
        ),
        TransientProfile::RunUp {
            from_rpm,
            to_rpm,
            rate_rpm_per_s,
        } => (
            format!(
                "run-up {from_rpm:.0} to {to_rpm:.0} rpm in {:.2} s ({rate_rpm_per_s:.0} rpm/s)",
                t.duration_s
            ),
            format!(
                "the linear steady-state peak in that range is {:.1} um",
                m_to_um(t.linear_m)
            ),
        ),
    };
    let ended = if t.completed {
        "ran to its end (no air gap, Hertz range or divergence reached)"
    } else {
        "STOPPED at a physical limit"
    };
    let figures = match t.one_x_major_m {
        Some(x) => format!(
            "1x orbit {:.1} um over the last 0.2 s{}, largest displacement {:.1} um",
            m_to_um(x),
            t.perturbed_one_x_m.map_or(String::new(), |p| format!(
                " ({:.1} um from a cage started 1 mrad further: through the clearance the settled orbit is chaotic, {:.0} % apart)",
                m_to_um(p),
                100.0 * (p - x).abs() / x
            )),
            m_to_um(t.max_amplitude_m)
        ),
        None => format!(
            "largest displacement {:.1} um at {:.0} rpm",
            m_to_um(t.max_amplitude_m),
            t.max_at_rpm
        ),
    };
    let steady = match (&t.mode, &t.profile) {
        (Some(m), TransientProfile::Constant { .. }) => format!(
            "{} steady: the {:.0} rpm mode (zeta {:.4}) builds with time constant 1/(zeta w) = {:.2} s, and the run gives it {:.2} of them before its 1x window ({} needed){}",
            if t.steady { "it is" } else { "it is NOT" },
            m.critical_rpm,
            m.damping_ratio,
            m.time_constant_s,
            m.time_constants,
            STEADY_TIME_CONSTANTS,
            t.envelope_change.map_or(String::new(), |c| format!(
                "; its 1x envelope moves {:.1} % between its last two windows ({:.0} % allowed)",
                100.0 * c,
                100.0 * crate::study::transient_run::STEADY_CHANGE
            ))
        ),
        (Some(m), TransientProfile::RunUp { .. }) => format!(
            "{}: it crosses the half-power band of the {:.0} rpm mode (zeta {:.4}) in {:.2} time constants (1/(zeta w) = {:.2} s; {} needed to build the resonance)",
            if t.steady { "slow enough" } else { "too fast to build the resonance" },
            m.critical_rpm,
            m.damping_ratio,
            m.time_constants,
            m.time_constant_s,
            STEADY_TIME_CONSTANTS
        ),
        (None, _) => "no forward critical speed of the design lies in its range".into(),
    };
    let compare = if t.steady {
        format!("{linear}: the two can be compared")
    } else {
        format!("{linear}: the transient does not test that figure")
    };
    format!(
        "{} design, {} case, {what} (nonlinear, from the static equilibrium): {ended}; {figures}; {steady}; {compare}.",
        t.design, t.case
    )
}

fn transient_paragraph(f: &Findings) -> Option<Paragraph> {
    if f.transients.is_empty() {
        return None;
    }
    Some(Paragraph {
        heading: "Transient checks (nonlinear)",
        sentences: f.transients.iter().map(transient_sentence).collect(),
    })
}

/// The run-up study: every design's run-up peak beside its steady one, and
/// whether any stands out of the scatter.
fn run_up_paragraph(study: &Study) -> Option<Paragraph> {
    let r = study.run_up.as_ref()?;
    let p = &r.profile;
    let mut sentences = vec![format!(
        "Scenario: run-up {:.0} to {:.0} rpm at {:.0} rpm/s, cases {}; nonlinear transient (Hertz ball bearings with clearance, gravity, damper states and windows), full model, mean over {} cage start angles [smallest, largest].",
        rad_s_to_rpm(p.from_rad_s),
        rad_s_to_rpm(p.to_rad_s),
        rad_s_to_rpm(p.rate_rad_s2),
        p.cases.join(", "),
        p.cage_starts_rad.len()
    )];
    for d in &r.designs {
        sentences.push(format!(
            "{}: {:.1} um [{:.1}, {:.1}] at {:.0} rpm ({} case, disk {}){}; energy {:.3} J per run-up.",
            d.kind,
            m_to_um(d.full.mean_m),
            m_to_um(d.full.range_m.0),
            m_to_um(d.full.range_m.1),
            rad_s_to_rpm(d.full.at_rad_s),
            d.full.case,
            d.full.disk,
            if d.kind == crate::study::DesignKind::Baseline {
                ""
            } else if d.beyond_scatter {
                ", apart from the baseline beyond the scatter"
            } else {
                ", within the scatter of the baseline"
            },
            d.energy_j
        ));
    }
    for d in r.designs.iter().filter(|d| !d.orbits_within_limits) {
        sentences.push(format!(
            "{}: a support's run-up orbit leaves its air-gap limit eta G on the full model (the magnets would touch).",
            d.kind
        ));
    }
    if r.designs.iter().skip(1).all(|d| !d.beyond_scatter) {
        sentences.push("No design changes the run-up peak by more than the scatter over the cage start angles: a run-up crosses the critical speeds too fast for the resonance to build, and the dampers' equivalent damping at this budget is small against the supports' own (Damping added, above).".into());
    }
    if let Some(o) = &r.optimum {
        sentences.push(format!(
            "Run-up optimiser (reduced model, cage angle 0): {:?} after {} iterations, {}.",
            o.termination,
            o.iterations,
            if o.feasible { "feasible" } else { "infeasible" }
        ));
        let c = super::run_up::choice(o, p.cage_starts_rad.len());
        if !c.is_empty() {
            sentences.push(c);
        }
    }
    sentences.push(super::run_up::step_sentence(&r.step_check));
    Some(Paragraph {
        heading: "Run-up (nonlinear transient through the profile)",
        sentences,
    })
}

/// The verdict's paragraphs, most decisive first.
pub fn paragraphs(study: &Study) -> Vec<Paragraph> {
    let f = &study.findings;
    let mut out = Vec::new();
    if !f.objectives.is_empty() {
        out.push(objective_paragraph(f));
    }
    out.extend(hand_paragraph(f));
    out.extend(optimum_paragraph(f));
    out.extend(damping_paragraph(f));
    out.extend(orbit_paragraph(f));
    out.extend(transient_paragraph(f));
    out.extend(run_up_paragraph(study));
    let unstable: Vec<String> = study
        .designs
        .iter()
        .filter(|d| !d.verdict.is_stable())
        .map(|d| format!("{} design: {}.", d.kind, d.verdict.describe()))
        .collect();
    if !unstable.is_empty() {
        out.insert(
            0,
            Paragraph {
                heading: "Stability (linear, over the Campbell range)",
                sentences: unstable,
            },
        );
    }
    out
}
