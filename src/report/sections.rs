//! The parts of report.html that say what decides the design and where
//! everything is: provenance, the verdict, the Pareto points and the
//! transient figures as tables, the charts, and links to the files.

use super::charts::Formats;
use super::html::{esc, table, table_html, Drawn};
use super::Provenance;
use crate::study::findings::BoundFinding;
use crate::study::{
    DesignKind, FoldBranch, FoldReport, Front, Optimisation, ParetoPoint, Study, Whirl,
};
use crate::units::m_to_um;
use std::fmt::Write as _;

/// Where the results come from: samd-opt's version and commit, the input
/// file and its SHA-256.
pub fn provenance(s: &mut String, study: &Study, p: Option<&Provenance>) {
    let _ = match p {
        Some(p) => write!(
            s,
            "<p class=\"prov\">samd-opt {} (commit {}), input <code>{}</code>, SHA-256 <code>{}</code>; plan: {:?}.</p>",
            esc(p.samd_opt_version),
            esc(p.samd_opt_commit),
            esc(&p.input_file),
            esc(&p.input_sha256),
            study.plan.ran
        ),
        None => write!(
            s,
            "<p class=\"prov\">samd-opt {} (commit {}), input <code>{}</code>.</p>",
            super::VERSION,
            super::COMMIT,
            esc(&study.problem.file)
        ),
    };
}

/// The verdict, first on the page.
pub fn verdict(s: &mut String, study: &Study) {
    let paragraphs = super::verdict::paragraphs(study);
    if paragraphs.is_empty() {
        return;
    }
    s.push_str("<div class=\"verdict\" id=\"verdict\"><h2>Verdict</h2>");
    for p in paragraphs {
        let _ = write!(s, "<h3>{}</h3>", esc(p.heading));
        for line in p.sentences {
            let _ = write!(s, "<p>{}</p>", esc(&line));
        }
    }
    s.push_str("</div>\n");
}

fn bounds_text(b: &[BoundFinding]) -> String {
    b.iter()
        .map(|b| format!("{} {} {}", b.damper, b.variable, b.bound))
        .collect::<Vec<_>>()
        .join(", ")
}

fn pareto_rows(
    front: &str,
    points: &[ParetoPoint],
    bounds: &[Vec<BoundFinding>],
    chosen: Option<&Optimisation>,
) -> Vec<Vec<String>> {
    points
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let o = &p.optimum;
            vec![
                front.to_string(),
                format!("{:.4}", p.power_budget_w),
                format!("{:.4}", o.power_w),
                if o.feasible {
                    format!("{:.1}", m_to_um(o.objective_m))
                } else {
                    "no feasible design".into()
                },
                format!("{:?}", o.termination),
                o.active_constraints.join(", "),
                bounds.get(k).map_or(String::new(), |b| bounds_text(b)),
                match chosen.filter(|o| o.at_problem_budget(p)) {
                    Some(o) => match o.budget_point_note(p) {
                        Some(note) => format!("the problem's budget. {note}"),
                        None => "the problem's budget".into(),
                    },
                    None => String::new(),
                },
            ]
        })
        .collect()
}

/// The Pareto points as a table.
pub fn pareto(s: &mut String, study: &Study, o: &Optimisation) {
    if o.pareto.is_empty() {
        return;
    }
    s.push_str("<h2>Pareto points</h2><p>Linear steady state, nominal unbalance: the optimum at each total power budget (all dampers, both axes), with and without the paper's pole/zero rules. A budget whose optimum repeats a smaller budget's did not need the extra power. <a href=\"pareto.csv\">pareto.csv</a> has every design variable.</p>");
    let f = &study.findings;
    let mut rows = pareto_rows("with rules", &o.pareto, &f.pareto_on_bounds, Some(o));
    rows.extend(pareto_rows(
        "without rules",
        &o.pareto_without_rules,
        &f.pareto_free_on_bounds,
        None,
    ));
    for r in &o.folds {
        let _ = write!(s, "<p>{}</p>", esc(&fold_words(r)));
    }
    table(
        s,
        &[
            "front",
            "budget (W)",
            "power used (W)",
            "objective (um)",
            "termination",
            "binding constraints",
            "variables on a bound",
            "",
        ],
        &rows,
    );
}

/// The transient checks' figures as a table.
pub fn transients(s: &mut String, study: &Study) {
    let f = &study.findings;
    if f.transients.is_empty() {
        return;
    }
    s.push_str("<h2>Transient checks</h2><p>Nonlinear (Hertz ball bearings with clearance, gravity, damper states), from the static equilibrium. Steady: the run gives the nearest forward mode enough envelope time constants 1/(zeta w) before its 1x window (constant speed), or crosses its half-power band slowly enough to build it (run-up). The histories are in the transient_*.csv files.</p>");
    let rows: Vec<Vec<String>> = f
        .transients
        .iter()
        .map(|t| {
            let profile = match &t.profile {
                crate::study::findings::TransientProfile::Constant { speed_rpm } => {
                    format!("constant {speed_rpm:.0} rpm")
                }
                crate::study::findings::TransientProfile::RunUp {
                    from_rpm,
                    to_rpm,
                    rate_rpm_per_s,
                } => format!("run-up {from_rpm:.0} to {to_rpm:.0} rpm, {rate_rpm_per_s:.0} rpm/s"),
            };
            let stem = esc(&match t.profile {
                crate::study::findings::TransientProfile::Constant { speed_rpm } => {
                    super::constant_stem(&t.design.to_string(), speed_rpm)
                }
                crate::study::findings::TransientProfile::RunUp { .. } => {
                    format!("transient_{}_run_up", t.design)
                }
            });
            vec![
                t.design.to_string(),
                esc(&t.case),
                profile,
                format!("{:.2}", t.duration_s),
                if t.completed {
                    "completed".into()
                } else {
                    "stopped at a limit".into()
                },
                t.one_x_major_m
                    .map_or("-".into(), |x| format!("{:.1}", m_to_um(x))),
                t.perturbed_one_x_m
                    .map_or("-".into(), |x| format!("{:.1}", m_to_um(x))),
                format!(
                    "{:.1} at {:.0} rpm",
                    m_to_um(t.max_amplitude_m),
                    t.max_at_rpm
                ),
                format!("{:.1}", m_to_um(t.linear_m)),
                t.mode.as_ref().map_or("-".into(), |m| {
                    format!("{:.2} ({:.2} s)", m.time_constants, m.time_constant_s)
                }),
                if t.steady { "yes".into() } else { "no".into() },
                format!("<a href=\"{stem}.csv\">{stem}.csv</a>"),
            ]
        })
        .collect();
    table_html(
        s,
        &[
            "design",
            "case",
            "speed",
            "duration (s)",
            "outcome",
            "1x major, last 0.2 s (um)",
            "the same from a cage 1 mrad further (um)",
            "largest displacement (um)",
            "linear steady state (um)",
            "time constants (1/(zeta w))",
            "steady",
            "history",
        ],
        &rows,
    );
    mechanisms(s, &f.transients);
}

/// Per forward critical speed checked, the steady state with the bearing
/// model changed one step at a time, and a sentence per design on the step
/// that makes the difference.
fn mechanisms(s: &mut String, transients: &[crate::study::findings::TransientFinding]) {
    use crate::study::findings::TransientProfile;
    let mut speeds: Vec<f64> = Vec::new();
    for t in transients.iter().filter(|t| t.mechanisms.is_some()) {
        if let TransientProfile::Constant { speed_rpm } = t.profile {
            if !speeds.contains(&speed_rpm) {
                speeds.push(speed_rpm);
            }
        }
    }
    if speeds.is_empty() {
        return;
    }
    s.push_str("<h3>Why the nonlinear steady state differs from the linear one</h3><p>The same constant-speed run (same design, case and speed, steady state, largest disk's 1x orbit major semi-axis), the bearing model changed one step at a time: (1) linear bearings, the isotropic Hertz tangent at the static equilibrium the linear analyses use, with gravity (reduced Craig-Bampton model, twice the check's length; it must equal the harmonic solution: what it misses is the integration); (2) Hertz contact with zero clearance, every ball preloaded by gravity (reduced model); (3) Hertz contact with the clearance: the check above (full model). Each ratio is a step's amplitude over the one before it.</p>");
    let um = |m: f64| format!("{:.1}", m_to_um(m));
    let run = |r: &crate::study::mechanisms::MechanismRun, ratio: f64| {
        let note = match (&r.outcome, r.steady) {
            (crate::study::Outcome::Stopped(_), _) => ", stopped at a limit",
            (_, false) => ", not steady",
            _ => "",
        };
        format!("{} (x{ratio:.2}{note})", um(r.amplitude_m))
    };
    for rpm in speeds {
        let _ = write!(s, "<p><b>Constant {rpm:.0} rpm</b></p>");
        let mut sentences = String::new();
        let rows: Vec<Vec<String>> = transients
            .iter()
            .filter(|t| t.profile == TransientProfile::Constant { speed_rpm: rpm })
            .filter_map(|t| t.mechanisms.as_ref().map(|m| (t, m)))
            .map(|(t, m)| {
                let peak = m.run_up_peak.map_or(String::new(), |(at, amp)| {
                    format!(
                        " The nonlinear run-up check peaks at {at:.0} rpm ({} um).",
                        um(amp)
                    )
                });
                let _ = write!(
                    sentences,
                    "<li>{}: linear {} um, linear bearings {} um (x{:.2}), Hertz without clearance {} um (x{:.2}), with the clearance {} um (x{:.2}): the difference is made by {}.{peak}</li>",
                    t.design,
                    um(m.linear_harmonic_m),
                    um(m.runs[0].amplitude_m),
                    m.ratios[0],
                    um(m.runs[1].amplitude_m),
                    m.ratios[1],
                    um(m.runs[2].amplitude_m),
                    m.ratios[2],
                    esc(m.dominant.describe())
                );
                vec![
                    t.design.to_string(),
                    um(m.linear_harmonic_m),
                    run(&m.runs[0], m.ratios[0]),
                    run(&m.runs[1], m.ratios[1]),
                    run(&m.runs[2], m.ratios[2]),
                ]
            })
            .collect();
        table_html(
            s,
            &[
                "design",
                "linear, harmonic (um)",
                "(1) linear bearings, transient (um)",
                "(2) Hertz, zero clearance (um)",
                "(3) Hertz with clearance: the check (um)",
            ],
            &rows,
        );
        let _ = write!(s, "<ul>{sentences}</ul>");
    }
}

/// The charts: inline SVG, or the PNG files linked, or a note.
pub fn charts(s: &mut String, charts: &[&Drawn], formats: Formats) {
    s.push_str("<h2>Charts</h2>");
    if formats == Formats::None {
        s.push_str("<p>No charts: the run was given <code>--charts none</code>.</p>");
        return;
    }
    for c in charts {
        let _ = writeln!(s, "<h3 id=\"{}\">{}</h3>", esc(&c.name), esc(&c.title));
        match &c.svg {
            Some(svg) => {
                s.push_str(svg);
                s.push('\n');
            }
            None => {
                let _ = writeln!(s, "<img src=\"{0}.png\" alt=\"{0}\">", esc(&c.name));
            }
        }
    }
}

/// Links to the tables and the summary beside the page.
pub fn files(s: &mut String, study: &Study) {
    let mut names: Vec<String> = study
        .designs
        .iter()
        .map(|d| match d.kind {
            DesignKind::Baseline => "campbell.csv".to_string(),
            k => format!("campbell_{k}.csv"),
        })
        .collect();
    if study.plan.ran.sweeps() {
        names.extend(
            study
                .problem
                .cases
                .iter()
                .map(|c| format!("response_{}.csv", c.name)),
        );
    }
    if study
        .optimisation
        .as_ref()
        .is_some_and(|o| !o.pareto.is_empty())
    {
        names.extend(["pareto.csv".to_string(), "pareto.json".to_string()]);
    }
    names.extend(
        study
            .transients
            .iter()
            .map(|r| format!("{}.csv", super::transient_stem(r))),
    );
    if study.run_up.is_some() {
        names.extend(["run_up.csv".to_string(), "run_up_rates.csv".to_string()]);
    }
    names.push("summary.json".into());
    s.push_str("<h2>Files</h2><p>Beside this page: ");
    let links: Vec<String> = names
        .iter()
        .map(|n| format!("<a href=\"{0}\">{0}</a>", esc(n)))
        .collect();
    s.push_str(&links.join(", "));
    s.push_str(". Wall times are in timings.json, kept out of summary.json so that it is the same for the same input.</p>\n");
}

/// Forward critical speeds (rpm) and damping ratios of a list, as text.
fn forward_text(c: &[crate::study::CriticalSpeed]) -> (String, String) {
    let f: Vec<_> = c.iter().filter(|c| c.whirl == Whirl::Forward).collect();
    (
        f.iter()
            .map(|c| format!("{:.0}", c.speed_rpm()))
            .collect::<Vec<_>>()
            .join(" and "),
        f.iter()
            .map(|c| format!("{:.4}", c.damping_ratio))
            .collect::<Vec<_>>()
            .join(" and "),
    )
}

/// Each damper of a fold's side: gap, stiffness, orbit against its limit,
/// c_eq at the forward critical speeds against the support's own damping.
fn dampers_text(b: &FoldBranch) -> String {
    b.dampers
        .iter()
        .map(|d| {
            let c: Vec<String> = d.c_eq_ns_per_m.iter().map(|c| format!("{c:.2}")).collect();
            format!(
                "{}: G {:.2} mm, k_m {:.0} N/m, support orbit {:.0} um against eta G {:.0} um, c_eq {} N s/m against the support's own {:.1} N s/m",
                d.name,
                d.gap_m * 1e3,
                d.k_m_n_per_m,
                m_to_um(d.support_orbit_m),
                m_to_um(d.orbit_limit_m),
                c.join(" and "),
                d.baseline_damping_ns_per_m
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// A fold in words, with the mechanism from the linear analyses of its two
/// sides (linear steady state, nominal unbalance).
pub fn fold_words(r: &FoldReport) -> String {
    let front = match r.front {
        Front::Rules => "with the pole/zero rules",
        Front::Free => "without the pole/zero rules",
    };
    let f = &r.fold;
    let (base_w, base_z) = forward_text(&r.baseline_critical_speeds);
    let (from_w, from_z) = forward_text(&r.from.critical_speeds);
    let (to_w, to_z) = forward_text(&r.to.critical_speeds);
    let gap = |b: &FoldBranch| b.dampers.iter().map(|d| d.gap_m).fold(0.0, f64::max);
    let power_ratio = (gap(&r.from) / gap(&r.to)).powi(2);
    format!(
        "Fold of the front {front} at {:.4} W (bracketed {:.4}-{:.4} W, linear steady state, nominal unbalance): below it the best design is on a branch at {:.1} um, from it on another at {:.1} um; both branches exist on either side and the front keeps each one's designs. The forward critical speeds move little, {from_w} rpm on the first branch and {to_w} rpm on the second (baseline {base_w} rpm); what changes is their damping ratios, {from_z} against {to_z} (baseline {base_z}). First branch: {}. Second branch: {}. The mechanism is the support-orbit limit: on the first branch the orbits hold the gap wide; once the damping is strong the orbits shrink, the gap can fall to its minimum, and since c_eq grows as V^2/(R G^2) the same damping costs about (G/G_min)^2 = {power_ratio:.0} times less power, so the two branches overlap in budget and the optimum jumps.",
        f.budget_w(),
        f.bracket_w.0,
        f.bracket_w.1,
        m_to_um(f.from.objective_m),
        m_to_um(f.to.objective_m),
        dampers_text(&r.from),
        dampers_text(&r.to),
    )
}
