//! report.html: one self-contained page (inline SVG, no network).

use super::charts::Chart as Figure;
use crate::study::findings::worst_constraints;
use crate::study::{DamperReport, DesignKind, Optimisation, Study, VIOLATED};
use crate::units::{h_to_mh, m_to_mm, rad_s_to_hz, rad_s_to_rpm};
use std::fmt::Write as _;

/// A chart of the page: file stem, title, what it draws, size (px).
pub struct Planned<'a> {
    /// File stem (`campbell`, `response_static`, ...).
    pub name: String,
    /// Title in the report.
    pub title: String,
    /// The chart.
    pub figure: Figure<'a>,
    /// Size (px).
    pub size: (u32, u32),
}

/// A drawn chart: file stem, title, and SVG text if SVG was drawn.
pub struct Drawn {
    /// File stem.
    pub name: String,
    /// Title in the report.
    pub title: String,
    /// SVG text.
    pub svg: Option<String>,
}

/// Every chart of the study, in page order.
pub fn plan(study: &Study) -> Vec<Planned<'_>> {
    let mut out = Vec::new();
    let band = (
        rad_s_to_rpm(study.problem.band_rad_s.0),
        rad_s_to_rpm(study.problem.band_rad_s.1),
    );
    let mut push = |name: String, title: String, figure, size| {
        out.push(Planned {
            name,
            title,
            figure,
            size,
        })
    };
    for d in &study.designs {
        let name = match d.kind {
            DesignKind::Baseline => "campbell".to_string(),
            k => format!("campbell_{k}"),
        };
        let title = format!("Campbell diagram, {} design (linear, steady speed)", d.kind);
        push(name, title, Figure::Campbell(d, band), (900, 600));
    }
    if study.plan.ran.sweeps() {
        for (k, case) in study.problem.cases.iter().enumerate() {
            for log in [false, true] {
                let name = format!("response_{}{}", case.name, if log { "_log" } else { "" });
                let title = format!(
                    "Unbalance response, {} case (linear steady state, nominal){}",
                    case.name,
                    if log { ", log scale" } else { "" }
                );
                push(name, title, Figure::Response(study, k, log), (900, 700));
            }
        }
        if !study.support_orbits.is_empty() {
            let title =
                "Support orbits against the air-gap limit eta G (linear steady state, worst case)"
                    .to_string();
            push(
                "support_orbits".into(),
                title,
                Figure::SupportOrbits(study),
                (900, 560),
            );
        }
    }
    let title = "Mode shapes at the critical speeds (baseline, linear)".to_string();
    push("modes".into(), title, Figure::Modes(study), (900, 650));
    for d in study.designs.iter().filter(|d| !d.dampers.is_empty()) {
        let title = format!("Damper impedance, {} design", d.kind);
        push(
            format!("damper_{}", d.kind),
            title,
            Figure::Damper(study, d),
            (900, 700),
        );
    }
    for r in &study.transients {
        let name = super::transient_stem(r);
        let what = match (r.rpm, r.run_up_rpm) {
            (Some(rpm), _) => format!("Transient at a constant {rpm:.0} rpm"),
            (_, Some([a, b])) => format!("Run-up {a:.0} to {b:.0} rpm"),
            _ => String::new(),
        };
        let title = format!(
            "{what}, {} design, {} case (nonlinear: Hertz bearings, gravity)",
            r.design, r.case
        );
        push(name.clone(), title, Figure::Transient(r), (900, 650));
        if r.run_up_rpm.is_some() {
            let title = format!("Run-up waterfall, {} design (nonlinear)", r.design);
            push(
                format!("{name}_waterfall"),
                title,
                Figure::Waterfall(r),
                (900, 550),
            );
        }
    }
    if study.run_up.as_ref().is_some_and(|r| !r.rates.is_empty()) {
        let title =
            "Run-up peak against the rate (nonlinear transient, reduced model, cage angle 0)"
                .to_string();
        push(
            "run_up_rates".into(),
            title,
            Figure::RunUpRates(study),
            (900, 560),
        );
    }
    if study
        .optimisation
        .as_ref()
        .is_some_and(|o| !o.pareto.is_empty())
    {
        let title = "Pareto fronts: peak response against power (linear steady state)".to_string();
        push("pareto".into(), title, Figure::Pareto(study), (900, 600));
    }
    out
}

pub(super) fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

pub(super) fn table(s: &mut String, head: &[&str], rows: &[Vec<String>]) {
    let rows: Vec<Vec<String>> = rows
        .iter()
        .map(|r| r.iter().map(|c| esc(c)).collect())
        .collect();
    table_html(s, head, &rows);
}

/// A table whose cells are HTML already (links).
pub(super) fn table_html(s: &mut String, head: &[&str], rows: &[Vec<String>]) {
    s.push_str("<table><tr>");
    for h in head {
        let _ = write!(s, "<th>{}</th>", esc(h));
    }
    s.push_str("</tr>");
    for r in rows {
        s.push_str("<tr>");
        for c in r {
            let _ = write!(s, "<td>{c}</td>");
        }
        s.push_str("</tr>");
    }
    s.push_str("</table>\n");
}

fn model_section(s: &mut String, study: &Study) {
    let (p, b) = (&study.problem, &study.built);
    s.push_str("<h2>Model</h2>");
    let mut rows = vec![
        vec!["DOFs".into(), study.model.dofs.to_string()],
        vec![
            "Timoshenko elements".into(),
            format!("{} (refine {})", study.model.elements, p.refine),
        ],
        vec![
            "rotor mass (kg)".into(),
            format!("{:.4}", study.model.total_mass_kg),
        ],
    ];
    for bs in &b.bearing_stiffness {
        rows.push(vec![
            format!("bearing {} stiffness (N/m)", bs.name),
            format!(
                "{:.4e} ({}; vertical {:.4e}, horizontal {}, load {:.2} N on {} ball{})",
                bs.used_n_per_m,
                bs.method,
                bs.vertical_n_per_m,
                if bs.horizontal_n_per_m == 0.0 {
                    "0 at this cage position: the linear analyses use the vertical value in both directions".to_string()
                } else {
                    format!("{:.4e}", bs.horizontal_n_per_m)
                },
                bs.static_load_n,
                bs.balls_in_contact,
                if bs.balls_in_contact == 1 { "" } else { "s" }
            ),
        ]);
    }
    let f: Vec<String> = study
        .natural_frequencies_rad_s
        .iter()
        .take(8)
        .map(|w| format!("{:.2}", rad_s_to_hz(*w)))
        .collect();
    rows.push(vec![
        "damped natural frequencies at rest (Hz)".into(),
        f.join(", "),
    ]);
    table(s, &["quantity", "value"], &rows);
}

fn critical_section(s: &mut String, study: &Study) {
    let p = &study.problem;
    s.push_str("<h2>Critical speeds and peak response</h2><p>Linear; peaks are the unbalance response at steady speed with the nominal unbalance of each case.</p>");
    let mut rows = Vec::new();
    for d in &study.designs {
        let crit: Vec<String> = d
            .critical_speeds
            .iter()
            .map(|c| {
                format!(
                    "{:.1} {}",
                    c.speed_rpm(),
                    &c.whirl.as_str()[..1].to_uppercase()
                )
            })
            .collect();
        let mut r = vec![d.kind.label().to_string(), crit.join(", ")];
        for (k, _) in p.cases.iter().enumerate().filter(|_| !d.peaks.is_empty()) {
            let pk = d.peaks[k].band_peak;
            r.push(format!(
                "{:.2} at {:.0}",
                pk.amplitude_m * 1e6,
                rad_s_to_rpm(pk.speed_rad_s)
            ));
        }
        if !d.peaks.is_empty() {
            r.push(format!("{:.2}", d.objective_m() * 1e6));
        }
        rows.push(r);
    }
    let mut head: Vec<String> = vec!["design".into(), "critical speeds (rpm, F/B whirl)".into()];
    if study.plan.ran.sweeps() {
        head.extend(
            p.cases
                .iter()
                .map(|c| format!("band peak, {} (um at rpm)", c.name)),
        );
        head.push("objective (um)".into());
    }
    table(
        s,
        &head.iter().map(String::as_str).collect::<Vec<_>>(),
        &rows,
    );
    if let Some(r) = p
        .reference
        .as_ref()
        .filter(|r| !r.forward_critical_speeds_rpm.is_empty())
    {
        let rows: Vec<Vec<String>> = super::reference_rows(study)
            .into_iter()
            .map(|(label, r, o)| {
                vec![
                    label,
                    format!("{r:.0}"),
                    o.map_or("-".into(), |o| format!("{o:.1}")),
                    o.map_or("-".into(), |o| format!("{:+.2} %", 100.0 * (o - r) / r)),
                ]
            })
            .collect();
        s.push_str(&format!("<h3>Against {}</h3>", esc(&r.source)));
        table(
            s,
            &["", "reference (rpm)", "samd-opt (rpm)", "difference"],
            &rows,
        );
        s.push_str("<p>The README's validation section shows which modelling choice explains each difference. Nothing is tuned toward the reference.</p>");
    }
}

/// One row of the damper table: a quantity for every damper of every design.
fn damper_rows(study: &Study, cols: &[&DamperReport]) -> Vec<Vec<String>> {
    let mut rows: Vec<Vec<String>> = Vec::new();
    let mut add = |name: &str, f: &dyn Fn(&DamperReport) -> String| {
        let mut r = vec![name.to_string()];
        r.extend(cols.iter().map(|c| f(c)));
        rows.push(r);
    };
    add("R (ohm)", &|r| format!("{:.4}", r.design.r_ohm));
    add("N (turns)", &|r| format!("{:.0}", r.design.n_turns));
    add("V (V)", &|r| format!("{:.4}", r.design.v_volt));
    add("G (mm)", &|r| format!("{:.4}", m_to_mm(r.design.gap_m)));
    add("k_m (N/m)", &|r| format!("{:.2}", r.design.k_m_n_per_m));
    add("L0 (mH)", &|r| format!("{:.4}", h_to_mh(r.properties.l0_h)));
    add("w_RL (rad/s)", &|r| {
        format!("{:.2}", r.properties.w_rl_rad_s)
    });
    add("w_z (rad/s)", &|r| format!("{:.2}", r.properties.w_z_rad_s));
    add("k_EM (N/m)", &|r| {
        format!("{:.2}", r.properties.k_em_n_per_m)
    });
    add("k_eq (N/m)", &|r| {
        format!("{:.2}", r.properties.k_eq_n_per_m)
    });
    add("power per axis V^2/R (W)", &|r| {
        format!("{:.5}", r.properties.power_w)
    });
    add("current (A)", &|r| format!("{:.4}", r.properties.current_a));
    add("current density (A/mm^2)", &|r| {
        format!("{:.3}", r.properties.current_density_a_per_m2 * 1e-6)
    });
    add("bias flux density (T)", &|r| {
        format!("{:.4}", r.properties.flux_density_t)
    });
    add("coil wire resistance (ohm)", &|r| {
        format!("{:.4}", r.properties.coil_resistance_ohm)
    });
    add("nominal c = k_m/w_RL (N s/m)", &|r| {
        format!("{:.4}", r.properties.c_nominal_ns_per_m)
    });
    for (k, rpm) in study.c_eq_speeds_rpm.iter().enumerate() {
        let what = study
            .c_eq_speed_labels
            .get(k)
            .map_or(String::new(), |l| format!(", {l}"));
        add(&format!("exact c_eq at {rpm:.0} rpm{what} (N s/m)"), &|r| {
            r.c_eq
                .get(k)
                .map_or("-".into(), |c| format!("{:.4}", c.c_eq_ns_per_m))
        });
    }
    rows
}

fn damper_section(s: &mut String, study: &Study) {
    s.push_str("<h2>Damper designs</h2>");
    let mut head = vec!["quantity".to_string()];
    let mut cols = Vec::new();
    for d in study.designs.iter().filter(|d| !d.dampers.is_empty()) {
        for r in &d.damper_reports {
            head.push(format!("{} {}", d.kind, r.name));
            cols.push(r);
        }
    }
    if !cols.is_empty() {
        table(
            s,
            &head.iter().map(String::as_str).collect::<Vec<_>>(),
            &damper_rows(study, &cols),
        );
    }
}

fn optimiser_section(s: &mut String, o: &Optimisation) {
    s.push_str("<h2>Optimiser</h2>");
    let op = &o.optimum;
    let rows = vec![
        vec!["termination".into(), format!("{:?}", op.termination)],
        vec!["feasible".into(), op.feasible.to_string()],
        vec![
            "objective (um)".into(),
            format!("{:.3}", op.objective_m * 1e6),
        ],
        vec![
            "power (W) / budget (W)".into(),
            format!("{:.4} / {:.4}", op.power_w, o.spec.power_budget_w),
        ],
        vec!["pole/zero rules".into(), o.spec.pole_zero_rules.to_string()],
        vec![
            "starts (at the best)".into(),
            format!("{} ({})", op.starts, op.starts_at_best),
        ],
        vec![
            "iterations of the best start".into(),
            op.iterations.to_string(),
        ],
        vec!["evaluations".into(), op.evaluations.to_string()],
        vec![
            "active constraints".into(),
            op.active_constraints.join(", "),
        ],
    ];
    table(s, &["quantity", "value"], &rows);
    s.push_str("<h3>Constraint status of the hand design</h3><p>Linear steady state, nominal unbalance, at the problem's budget. Each constraint is its quantity over its limit, minus 1: it holds at 0 or below. A constraint sampled at several response peaks is shown at its worst.</p>");
    let rows: Vec<Vec<String>> = worst_constraints(&o.hand_constraints)
        .iter()
        .map(|c| {
            vec![
                c.name.clone(),
                super::verdict::constraint_words(&c.name),
                format!("{:+.4}", c.value),
                c.samples.to_string(),
                if c.value > VIOLATED {
                    "violated".into()
                } else {
                    "ok".into()
                },
            ]
        })
        .collect();
    table(
        s,
        &[
            "constraint",
            "what",
            "value (<= 0 holds)",
            "samples",
            "status",
        ],
        &rows,
    );
}

/// The page, with its charts drawn and the Monte Carlo's chart (`cdf`).
pub fn page(
    study: &Study,
    charts: &[&Drawn],
    cdf: Option<&str>,
    options: &super::WriteOptions,
) -> String {
    let p = &study.problem;
    let mut s = String::new();
    let _ = write!(
        s,
        "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>samd-opt: {name}</title><style>\
         body{{font-family:sans-serif;max-width:1000px;margin:auto;padding:1em;color:#222}}\
         table{{border-collapse:collapse;margin:0.5em 0}}td,th{{border:1px solid #bbb;padding:3px 8px;text-align:right}}\
         th{{background:#eee}}svg,img{{max-width:100%;height:auto}}.note{{background:#fff6e0;padding:0.5em;border-left:4px solid #e0a000}}\
         .verdict{{background:#eef4fb;padding:0.2em 1em 0.6em;border-left:4px solid #1f77b4}}.verdict h3{{margin:0.6em 0 0.2em}}\
         .verdict p{{margin:0.15em 0}}.prov{{color:#555;font-size:90%}}\
         </style></head><body><h1>samd-opt report: {name}</h1><p>{desc}</p>",
        name = esc(&p.name),
        desc = esc(&p.description)
    );
    super::sections::provenance(&mut s, study, options.provenance);
    super::sections::verdict(&mut s, study);
    for a in super::assumptions(study) {
        s.push_str(&format!("<p class=\"note\">{}</p>", esc(&a)));
    }
    model_section(&mut s, study);
    critical_section(&mut s, study);
    damper_section(&mut s, study);
    if let Some(o) = &study.optimisation {
        optimiser_section(&mut s, o);
        super::sections::pareto(&mut s, study, o);
    }
    super::sections::transients(&mut s, study);
    super::run_up::html(&mut s, study);
    super::robust::html(&mut s, study, cdf);
    super::sections::charts(&mut s, charts, options.charts);
    super::sections::files(&mut s, study);
    s.push_str("</body></html>\n");
    s
}
