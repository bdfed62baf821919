//! report.html: one self-contained page (inline SVG, no network).

use super::charts;
use crate::analysis::rad_s_to_rpm;
use crate::render_chart;
use crate::study::Study;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A rendered chart: file stem and SVG text.
pub struct Chart {
    /// File stem (`campbell`, `response_static`, ...).
    pub name: String,
    /// Title in the report.
    pub title: String,
    /// SVG text.
    pub svg: String,
}

fn io(e: String) -> std::io::Error {
    std::io::Error::other(format!("drawing a chart: {e}"))
}

/// Draw every chart of the study into `dir` (SVG and PNG); returns them for the page.
pub fn charts(study: &Study, dir: &Path) -> std::io::Result<Vec<Chart>> {
    std::fs::create_dir_all(dir)?;
    let mut out = Vec::new();
    let band = (
        rad_s_to_rpm(study.problem.band_rad_s.0),
        rad_s_to_rpm(study.problem.band_rad_s.1),
    );
    let mut push = |name: String, title: String, svg: String| -> std::io::Result<()> {
        super::write_atomic(&dir.join(format!("{name}.svg")), svg.as_bytes())?;
        out.push(Chart { name, title, svg });
        Ok(())
    };
    for d in &study.designs {
        let name = if d.label == "baseline" {
            "campbell".to_string()
        } else {
            format!("campbell_{}", d.label)
        };
        let png = dir.join(format!("{name}.png"));
        let svg =
            render_chart!((900, 600), &png, |root| charts::campbell(root, d, band)).map_err(io)?;
        push(name, format!("Campbell diagram, {} design", d.label), svg)?;
    }
    for (k, case) in study.problem.cases.iter().enumerate() {
        for log in [false, true] {
            let name = format!("response_{}{}", case.name, if log { "_log" } else { "" });
            let png = dir.join(format!("{name}.png"));
            let svg = render_chart!((900, 700), &png, |root| charts::response(
                root, study, k, log
            ))
            .map_err(io)?;
            push(
                name,
                format!(
                    "Unbalance response, {} case{}",
                    case.name,
                    if log { " (log scale)" } else { "" }
                ),
                svg,
            )?;
        }
    }
    let png = dir.join("modes.png");
    let svg =
        render_chart!((900, 650), &png, |root| charts::mode_shapes(root, study)).map_err(io)?;
    push(
        "modes".into(),
        "Mode shapes at the critical speeds (baseline)".into(),
        svg,
    )?;
    for d in study.designs.iter().filter(|d| !d.dampers.is_empty()) {
        let name = format!("damper_{}", d.label);
        let png = dir.join(format!("{name}.png"));
        let svg =
            render_chart!((900, 700), &png, |root| charts::damper(root, study, d)).map_err(io)?;
        push(name, format!("Damper impedance, {} design", d.label), svg)?;
    }
    let q0 = study
        .built
        .static_equilibrium
        .as_ref()
        .map_or_else(|| vec![0.0; study.built.model.dofs()], |s| s.q.clone());
    for r in &study.transients {
        let name = super::transient_stem(r);
        let png = dir.join(format!("{name}.png"));
        let svg = render_chart!((900, 650), &png, |root| charts::transient(
            root,
            r,
            &study.built.model,
            &q0
        ))
        .map_err(io)?;
        let what = match (r.rpm, r.run_up_rpm) {
            (Some(rpm), _) => format!("Transient at {rpm:.0} rpm"),
            (_, Some([a, b])) => format!("Run-up {a:.0} to {b:.0} rpm"),
            _ => String::new(),
        };
        push(
            name,
            format!("{what}, {} design (nonlinear bearings, gravity)", r.design),
            svg,
        )?;
        if r.run_up_rpm.is_some() {
            let name = format!("{}_waterfall", super::transient_stem(r));
            let png = dir.join(format!("{name}.png"));
            let svg =
                render_chart!((900, 550), &png, |root| charts::waterfall(root, r)).map_err(io)?;
            push(name, format!("Run-up waterfall, {} design", r.design), svg)?;
        }
    }
    if study
        .optimisation
        .as_ref()
        .is_some_and(|o| !o.pareto.is_empty())
    {
        let png = dir.join("pareto.png");
        let svg =
            render_chart!((900, 600), &png, |root| charts::pareto(root, study)).map_err(io)?;
        push(
            "pareto".into(),
            "Pareto fronts: peak response against power".into(),
            svg,
        )?;
    }
    Ok(out)
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn table(s: &mut String, head: &[&str], rows: &[Vec<String>]) {
    s.push_str("<table><tr>");
    for h in head {
        let _ = write!(s, "<th>{}</th>", esc(h));
    }
    s.push_str("</tr>");
    for r in rows {
        s.push_str("<tr>");
        for c in r {
            let _ = write!(s, "<td>{}</td>", esc(c));
        }
        s.push_str("</tr>");
    }
    s.push_str("</table>\n");
}

/// The page.
pub fn page(study: &Study, charts: &[Chart]) -> String {
    let p = &study.problem;
    let b = &study.built;
    let mut s = String::new();
    let _ = write!(
        s,
        "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>samd-opt: {name}</title><style>\
         body{{font-family:sans-serif;max-width:1000px;margin:auto;padding:1em;color:#222}}\
         table{{border-collapse:collapse;margin:0.5em 0}}td,th{{border:1px solid #bbb;padding:3px 8px;text-align:right}}\
         th{{background:#eee}}svg{{max-width:100%;height:auto}}.note{{background:#fff6e0;padding:0.5em;border-left:4px solid #e0a000}}\
         </style></head><body><h1>samd-opt report: {name}</h1><p>{desc}</p>",
        name = esc(&p.name),
        desc = esc(&p.description)
    );
    for a in super::assumptions(study) {
        s.push_str(&format!("<p class=\"note\">{}</p>", esc(&a)));
    }
    s.push_str("<h2>Model</h2>");
    let mut rows = vec![
        vec!["DOFs".into(), b.model.dofs().to_string()],
        vec![
            "Timoshenko elements".into(),
            format!("{} (refine {})", b.model.elements.len(), p.refine),
        ],
        vec![
            "rotor mass (kg)".into(),
            format!("{:.4}", b.model.rotor_mass_kg()),
        ],
    ];
    for bs in &b.bearing_stiffness {
        rows.push(vec![
            format!("bearing {} stiffness (N/m)", bs.name),
            format!(
                "{:.4e} ({}; vertical {:.4e}, horizontal {:.4e}, load {:.2} N)",
                bs.used_n_per_m,
                bs.method,
                bs.vertical_n_per_m,
                bs.horizontal_n_per_m,
                bs.static_load_n
            ),
        ]);
    }
    let f: Vec<String> = study
        .natural_frequencies_rad_s
        .iter()
        .take(8)
        .map(|w| format!("{:.2}", w / (2.0 * std::f64::consts::PI)))
        .collect();
    rows.push(vec![
        "damped natural frequencies at rest (Hz)".into(),
        f.join(", "),
    ]);
    table(&mut s, &["quantity", "value"], &rows);
    s.push_str("<h2>Critical speeds and peak response</h2>");
    let mut rows = Vec::new();
    for d in &study.designs {
        let crit: Vec<String> = d
            .critical_speeds
            .iter()
            .map(|c| format!("{:.1} {}", c.rpm, &c.whirl.as_str()[..1].to_uppercase()))
            .collect();
        let mut r = vec![d.label.clone(), crit.join(", ")];
        for (k, _) in p.cases.iter().enumerate() {
            let pk = d.peaks[k].band_peak;
            r.push(format!(
                "{:.2} at {:.0}",
                pk.amplitude_m * 1e6,
                rad_s_to_rpm(pk.speed_rad_s)
            ));
        }
        r.push(format!("{:.2}", d.objective_m() * 1e6));
        rows.push(r);
    }
    let mut head: Vec<String> = vec!["design".into(), "critical speeds (rpm, F/B whirl)".into()];
    head.extend(
        p.cases
            .iter()
            .map(|c| format!("band peak, {} (um at rpm)", c.name)),
    );
    head.push("objective (um)".into());
    table(
        &mut s,
        &head.iter().map(String::as_str).collect::<Vec<_>>(),
        &rows,
    );
    if let Some(r) = study
        .problem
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
            &mut s,
            &["", "reference (rpm)", "samd-opt (rpm)", "difference"],
            &rows,
        );
        s.push_str("<p>The README's validation section shows which modelling choice explains each difference. Nothing is tuned toward the reference.</p>");
    }
    s.push_str("<h2>Damper designs</h2>");
    let designs: Vec<_> = study
        .designs
        .iter()
        .filter(|d| !d.dampers.is_empty())
        .collect();
    if !designs.is_empty() {
        let mut head = vec!["quantity".to_string()];
        let mut cols = Vec::new();
        for d in &designs {
            for r in study.damper_reports(&d.dampers) {
                head.push(format!("{} {}", d.label, r.name));
                cols.push(r);
            }
        }
        let q = |f: &dyn Fn(&crate::study::DamperReport) -> String| -> Vec<String> {
            cols.iter().map(f).collect()
        };
        let mut rows: Vec<Vec<String>> = Vec::new();
        let mut add = |name: &str, v: Vec<String>| {
            let mut r = vec![name.to_string()];
            r.extend(v);
            rows.push(r);
        };
        add("R (ohm)", q(&|r| format!("{:.4}", r.design.r_ohm)));
        add("N (turns)", q(&|r| format!("{:.0}", r.design.n_turns)));
        add("V (V)", q(&|r| format!("{:.4}", r.design.v_volt)));
        add("G (mm)", q(&|r| format!("{:.4}", r.design.gap_m * 1e3)));
        add("k_m (N/m)", q(&|r| format!("{:.2}", r.design.k_m_n_per_m)));
        add("L0 (mH)", q(&|r| format!("{:.4}", r.properties.l0_h * 1e3)));
        add(
            "w_RL (rad/s)",
            q(&|r| format!("{:.2}", r.properties.w_rl_rad_s)),
        );
        add(
            "w_z (rad/s)",
            q(&|r| format!("{:.2}", r.properties.w_z_rad_s)),
        );
        add(
            "k_EM (N/m)",
            q(&|r| format!("{:.2}", r.properties.k_em_n_per_m)),
        );
        add(
            "k_eq (N/m)",
            q(&|r| format!("{:.2}", r.properties.k_eq_n_per_m)),
        );
        add(
            "power per axis V^2/R (W)",
            q(&|r| format!("{:.5}", r.properties.power_w)),
        );
        add(
            "current (A)",
            q(&|r| format!("{:.4}", r.properties.current_a)),
        );
        add(
            "current density (A/mm^2)",
            q(&|r| format!("{:.3}", r.properties.current_density_a_per_m2 * 1e-6)),
        );
        add(
            "bias flux density (T)",
            q(&|r| format!("{:.4}", r.properties.flux_density_t)),
        );
        add(
            "coil wire resistance (ohm)",
            q(&|r| format!("{:.4}", r.properties.coil_resistance_ohm)),
        );
        add(
            "nominal c = k_m/w_RL (N s/m)",
            q(&|r| format!("{:.4}", r.properties.c_nominal_ns_per_m)),
        );
        for rpm in study.c_eq_speeds_rpm() {
            let key = format!("{rpm:.2}");
            add(
                &format!("exact c_eq at {rpm:.0} rpm (N s/m)"),
                q(&|r| {
                    r.c_eq_ns_per_m
                        .get(&key)
                        .map_or("-".into(), |v| format!("{v:.4}"))
                }),
            );
        }
        table(
            &mut s,
            &head.iter().map(String::as_str).collect::<Vec<_>>(),
            &rows,
        );
    }
    if let Some(o) = &study.optimisation {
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
        table(&mut s, &["", ""], &rows);
        s.push_str("<h3>Constraint status of the hand design</h3>");
        let rows: Vec<Vec<String>> = o
            .hand_constraints
            .iter()
            .map(|(n, v)| {
                vec![
                    n.clone(),
                    format!("{v:+.4}"),
                    if *v > crate::study::VIOLATED {
                        "violated".into()
                    } else {
                        "ok".into()
                    },
                ]
            })
            .collect();
        table(
            &mut s,
            &["constraint (value <= 0 holds)", "value", "status"],
            &rows,
        );
    }
    s.push_str("<h2>Charts</h2>");
    for c in charts {
        let _ = write!(s, "<h3>{}</h3>\n{}\n", esc(&c.title), c.svg);
    }
    s.push_str(
        "<p>Tables as CSV and everything as summary.json sit beside this page.</p></body></html>\n",
    );
    s
}

/// Write the charts and report.html; returns the files written.
pub fn write(study: &Study, dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let charts = charts(study, dir)?;
    let mut files: Vec<PathBuf> = charts
        .iter()
        .flat_map(|c| {
            [
                dir.join(format!("{}.svg", c.name)),
                dir.join(format!("{}.png", c.name)),
            ]
        })
        .collect();
    let path = dir.join("report.html");
    super::write_atomic(&path, page(study, &charts).as_bytes())?;
    files.push(path);
    Ok(files)
}
