//! Plain-text renderings for the terminal.

use crate::input::Problem;
use crate::study::{Built, DamperReport, ModelFacts, Study, TransientReport};
use crate::units::rad_s_to_rpm;
use std::fmt::Write as _;

/// What `samd-opt check` prints: the model as built.
pub fn model_text(problem: &Problem, built: &Built, facts: &ModelFacts) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{}: {}", problem.name, problem.description);
    let _ = writeln!(
        s,
        "mesh: {} input nodes, refine {} -> {} nodes, {} Timoshenko elements, {} DOFs ({} rotor + {} support)",
        problem.node_z_m.len(),
        problem.refine,
        facts.rotor_nodes,
        facts.elements,
        facts.dofs,
        facts.rotor_dofs,
        facts.dofs - facts.rotor_dofs
    );
    let sections: Vec<_> = problem.elements.iter().map(|e| e.section).collect();
    let sec = &sections[0];
    // the same section apart from its length
    let uniform = sections.iter().all(|x| {
        (
            x.outer_diameter_m,
            x.inner_diameter_m,
            x.youngs_modulus_pa,
            x.shear_modulus_pa,
            x.density_kg_per_m3,
            x.shear_factor,
            x.taper,
        ) == (
            sec.outer_diameter_m,
            sec.inner_diameter_m,
            sec.youngs_modulus_pa,
            sec.shear_modulus_pa,
            sec.density_kg_per_m3,
            sec.shear_factor,
            sec.taper,
        )
    });
    let shaft_mass = facts.shaft_mass_kg;
    if uniform {
        let _ = writeln!(
            s,
            "shaft: OD {:.2} mm, ID {:.2} mm, E {:.1} GPa, G {:.2} GPa, rho {:.0} kg/m^3, kappa {:.3}, mass {:.4} kg",
            sec.outer_diameter_m * 1e3,
            sec.inner_diameter_m * 1e3,
            sec.youngs_modulus_pa * 1e-9,
            sec.shear_modulus_pa * 1e-9,
            sec.density_kg_per_m3,
            sec.shear_factor,
            shaft_mass
        );
    } else {
        let _ = writeln!(
            s,
            "shaft: {} elements of varying section ({} tapered), mass {:.4} kg",
            sections.len(),
            sections.iter().filter(|x| x.taper.is_some()).count(),
            shaft_mass
        );
    }
    let _ = writeln!(s, "nodes (input numbering, from 1):");
    for (i, z) in problem.node_z_m.iter().enumerate() {
        let mut what = Vec::new();
        for d in problem.disks.iter().filter(|d| d.node == i) {
            what.push(format!("disk {}", d.name));
        }
        for b in problem.bearings.iter().filter(|b| b.node == i) {
            what.push(format!("bearing {}", b.name));
        }
        let _ = writeln!(
            s,
            "  {:>3}  z = {:7.2} mm  {}",
            i + 1,
            z * 1e3,
            what.join(", ")
        );
    }
    for d in &problem.disks {
        let _ = writeln!(
            s,
            "disk {}: node {}, m {:.4} kg, Ip {:.4e} kg m^2, Id {:.4e} kg m^2, e {:.1} um",
            d.name,
            d.node + 1,
            d.mass_kg,
            d.polar_inertia_kg_m2,
            d.diametral_inertia_kg_m2,
            d.eccentricity_m * 1e6
        );
    }
    for sp in &problem.supports {
        let _ = writeln!(
            s,
            "support {}: m {:.3} kg, k_s {:.4e} N/m, c_s {:.2} N s/m per direction",
            sp.name, sp.mass_kg, sp.stiffness_n_per_m, sp.damping_ns_per_m
        );
    }
    for b in &built.bearing_stiffness {
        let _ = writeln!(
            s,
            "bearing {}: linear stiffness {:.4e} N/m ({}); vertical {:.4e}, horizontal {:.4e} N/m, static load {:.3} N on {} ball(s){}",
            b.name,
            b.used_n_per_m,
            b.method,
            b.vertical_n_per_m,
            b.horizontal_n_per_m,
            b.static_load_n,
            b.balls_in_contact,
            if b.balls_in_contact == 1 { " (one ball at the bottom: no horizontal stiffness at this cage position; the linear analyses use the vertical value in both directions)" } else { "" }
        );
    }
    let _ = writeln!(
        s,
        "rotor mass {:.4} kg (without support masses)",
        facts.total_mass_kg
    );
    s
}

/// What `samd-opt design` prints: the paper's procedure, per damper, from
/// the study's tables of the hand dampers.
pub fn design_text(problem: &Problem, reports: &[DamperReport]) -> String {
    let mut s = String::new();
    for d in &problem.dampers {
        let (Some(h), Some(r)) = (d.hand, reports.iter().find(|r| r.name == d.site.name)) else {
            let _ = writeln!(s, "damper {}: no hand design in the file", d.site.name);
            continue;
        };
        let sup = &problem.supports[d.site.support];
        let p = r.properties;
        let _ = writeln!(
            s,
            "damper {} on support {} (m = {} kg, k_s = {:.0} N/m)",
            d.site.name, sup.name, sup.mass_kg, sup.stiffness_n_per_m
        );
        let _ = writeln!(
            s,
            "  R = {} ohm, N = {}, G = {} mm, V = {} V",
            h.r_ohm,
            h.n_turns,
            h.gap_m * 1e3,
            h.v_volt
        );
        let _ = writeln!(
            s,
            "  L0 = {:.4} mH   w_RL = R/L0 = {:.2} rad/s ({:.0} rpm)",
            p.l0_h * 1e3,
            p.w_rl_rad_s,
            rad_s_to_rpm(p.w_rl_rad_s)
        );
        if let (Some(z), Some(proc)) = (d.hand_damping_ratio, r.paper) {
            let _ = writeln!(s, "  zeta = {z}: c = zeta sqrt(k_s/m) = {:.4} (the paper's rule; 2 zeta sqrt(k_s m) = {:.4} N s/m)", proc.c_paper_ns_per_m, proc.c_critical_ns_per_m);
            let _ = writeln!(s, "  k_m = c w_RL = {:.2} N/m", proc.k_m_n_per_m);
            let _ = writeln!(s, "  P = V^2/R = 0.5 G^2 w_RL k_m (1 - w_z/w_RL) = {:.5} W per axis; R = V^2/P = {:.4} ohm; N^2 A = {:.4e} m^2", proc.power_w, proc.r_ohm, proc.n2a_m2);
        }
        let _ = writeln!(
            s,
            "  k_EM = {:.2} N/m, k_eq = {:.2} N/m, w_z = {:.2} rad/s ({:.0} rpm)",
            p.k_em_n_per_m,
            p.k_eq_n_per_m,
            p.w_z_rad_s,
            rad_s_to_rpm(p.w_z_rad_s)
        );
        let _ = writeln!(
            s,
            "  I = {:.4} A, J = {:.3} A/mm^2, B = {:.4} T, coil wire {:.3} ohm, nominal c = k_m/w_RL = {:.4} N s/m",
            p.current_a,
            p.current_density_a_per_m2 * 1e-6,
            p.flux_density_t,
            p.coil_resistance_ohm,
            p.c_nominal_ns_per_m
        );
        for c in &r.c_eq {
            let _ = writeln!(
                s,
                "  exact c_eq at {:8.2} rpm = {:.4} N s/m",
                c.speed_rpm, c.c_eq_ns_per_m
            );
        }
    }
    s
}

/// What the `transient` command prints.
pub fn transient_text(r: &TransientReport, dir: &std::path::Path) -> String {
    let mut text = String::new();
    for (name, d) in &r.disks {
        let one_x = d
            .one_x_major_um
            .map_or(String::new(), |v| format!("1x major {v:.2} um, "));
        text.push_str(&format!(
            "disk {name}: mean ({:.2}, {:.2}) um over the last 0.2 s, {one_x}r_max {:.2} um, max from static {:.2} um at {:.0} rpm\n",
            d.mean_x_um, d.mean_y_um, d.r_max_um, d.max_amplitude_um, d.at_rpm
        ));
    }
    if let crate::study::Outcome::Stopped(stop) = &r.outcome {
        let (what, hint) = stop.limit.describe();
        text.push_str(&format!(
            "STOPPED at t = {:.5} s ({:.1} rpm): {what}; {hint}; the figures cover the run up to there\n",
            stop.time_s,
            rad_s_to_rpm(stop.speed_rad_s)
        ));
    }
    if let Some(c) = &r.step_check {
        text.push_str(&run_step_sentence(c));
        text.push('\n');
    }
    text.push_str(&format!(
        "{} steps of {:.1e} s ({}) in {:.2} s, {:.2} Newton iterations per step, {} factorisations; results in {}\n",
        r.result.steps_taken,
        r.dt_s,
        scheme_name(r.scheme),
        r.seconds,
        r.newton_per_step,
        r.result.factorisations,
        dir.display()
    ));
    text
}

/// A scheme as an engineer names it, with its parameter.
pub fn scheme_name(s: crate::study::transient_run::Scheme) -> String {
    use crate::study::transient_run::Scheme;
    match s {
        Scheme::WilsonTheta(theta) => format!("Wilson-theta, theta {theta}"),
        Scheme::NewmarkAverage => "Newmark average acceleration".into(),
        Scheme::GeneralisedAlpha(rho) => format!("generalised-alpha, rho_inf {rho}"),
    }
}

/// The transient command's step check as a sentence, with the step to set
/// where the figures are not converged.
pub fn run_step_sentence(c: &crate::study::transient_run::RunStepCheck) -> String {
    let k = &c.check;
    let head = format!(
        "time step: the {} reads {:.2} um at {:.1e} s and {:.2} um at half that step, {:+.1} %",
        c.figure,
        crate::units::m_to_um(k.peak_m),
        k.dt_s,
        crate::units::m_to_um(k.half_step_peak_m),
        100.0 * k.change
    );
    let tol = format!(
        "{:.0} % (the larger of {:.0} % and twice the {:.1} % a cage started {} rad further moves it by)",
        100.0 * k.tolerance,
        100.0 * crate::study::run_up::STEP_TOLERANCE,
        100.0 * c.scatter,
        crate::study::transient_run::CAGE_PERTURBATION_RAD
    );
    let again = format!("run again with --dt-s {:.1e} or less", 0.25 * k.dt_s);
    match (k.converged, c.same_outcome) {
        (true, _) => format!("{head}, within {tol}: converged in the step"),
        (false, true) => format!(
            "{head}, beyond {tol}: NOT converged in the step, the figures carry an error of that size; {again}"
        ),
        (false, false) => format!(
            "{head}; the runs at the two steps or from the two cage angles did not all end alike (a limit reached in some): NOT converged in the step; {again}"
        ),
    }
}

/// The optimiser's lines of [`study_text`]: its termination, the distinct
/// optima, the designs and the Pareto fronts.
fn optimisation_text(study: &Study, s: &mut String) {
    if let Some(o) = &study.optimisation {
        let op = &o.optimum;
        let _ = writeln!(
            s,
            "optimizer: {:?}, feasible {}, {} iterations, {}/{} starts at the best, {} evaluations, {:.2} s",
            op.termination, op.feasible, op.iterations, op.starts_at_best, op.starts, op.evaluations, o.seconds
        );
        if op.local_optima.len() > 1 {
            let list: Vec<String> = op
                .local_optima
                .iter()
                .map(|l| {
                    format!(
                        "{:.1} um ({} starts)",
                        crate::units::m_to_um(l.objective_m),
                        l.starts
                    )
                })
                .collect();
            let _ = writeln!(
                s,
                "  distinct optima the starts reached (linear steady state, nominal): {}",
                list.join(", ")
            );
        }
        for (site, d) in study.problem.dampers.iter().zip(&op.designs) {
            let p = d.properties(&site.site.geometry);
            let _ = writeln!(
                s,
                "  {}: R {:.3} ohm, N {:.0}, V {:.3} V, G {:.3} mm, k_m {:.1} N/m -> w_z {:.1}, w_RL {:.1} rad/s",
                site.site.name, d.r_ohm, d.n_turns, d.v_volt, d.gap_m * 1e3, d.k_m_n_per_m, p.w_z_rad_s, p.w_rl_rad_s
            );
        }
        if !o.pareto.is_empty() {
            let _ = writeln!(
                s,
                "  Pareto fronts: {} budgets each, {:.2} s",
                o.pareto.len(),
                o.pareto_seconds
            );
            for r in &o.folds {
                let _ = writeln!(s, "  {}", super::sections::fold_words(r));
            }
        }
    }
}

/// The closing summary of a study command: per design, its critical
/// speeds and peaks; the optimiser; the verdict; the files, the last line
/// naming report.html.
pub fn study_text(study: &Study, out: &std::path::Path, files: usize) -> String {
    let mut s = String::new();
    for d in &study.designs {
        let crit: Vec<String> = d
            .critical_speeds
            .iter()
            .map(|c| format!("{:.1} ({})", c.speed_rpm(), c.whirl.as_str()))
            .collect();
        let _ = writeln!(
            s,
            "{}: critical speeds rpm {} (linear)",
            d.kind,
            crit.join(", ")
        );
        if !d.acceptable() {
            let _ = writeln!(s, "  NOT ACCEPTABLE: {}", d.verdict.describe());
        } else if let Some(w) = d.campbell.onset_rad_s {
            let _ = writeln!(
                s,
                "  UNSTABLE from {:.0} rpm (largest eigenvalue real part {:.3e} 1/s): the responses above that speed are not reached in practice",
                rad_s_to_rpm(w),
                d.campbell.max_real_part
            );
        }
        for (k, case) in study
            .problem
            .cases
            .iter()
            .enumerate()
            .filter(|_| !d.peaks.is_empty())
        {
            let p = &d.peaks[k];
            let _ = writeln!(
                s,
                "  {}: peak {:.2} um at {:.1} rpm; band peak {:.2} um at {:.1} rpm (linear steady state, nominal)",
                case.name,
                p.peak.amplitude_m * 1e6,
                rad_s_to_rpm(p.peak.speed_rad_s),
                p.band_peak.amplitude_m * 1e6,
                rad_s_to_rpm(p.band_peak.speed_rad_s)
            );
        }
    }
    optimisation_text(study, &mut s);
    s.push_str(&super::run_up::text(study));
    s.push_str(&super::robust::text(study));
    for r in &study.transients {
        if let crate::study::Outcome::Stopped(stop) = &r.outcome {
            let _ = writeln!(
                s,
                "{}: STOPPED at t = {:.5} s ({:.1} rpm): {}",
                super::transient_stem(r),
                stop.time_s,
                rad_s_to_rpm(stop.speed_rad_s),
                stop.limit.describe().0
            );
        }
    }
    let paragraphs = super::verdict::paragraphs(study);
    if !paragraphs.is_empty() {
        let _ = writeln!(s, "\nVERDICT");
        for p in paragraphs {
            let _ = writeln!(s, "{}:", p.heading);
            for line in p.sentences {
                let _ = writeln!(s, "  {line}");
            }
        }
        s.push('\n');
    }
    let _ = writeln!(
        s,
        "{files} files in {}; the report: {}",
        out.display(),
        out.join("report.html").display()
    );
    s
}
