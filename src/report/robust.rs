//! The robust design in summary.json, the text, the page and
//! monte_carlo.csv (um at this edge): the tolerance set, the robust
//! optimum's scenario set, each design's worst case, and each design's
//! Monte Carlo distribution with the yield, each figure with its scenario.

use super::table::Table;
use crate::study::robust::RobustStudy;
use crate::study::{DesignKind, Study};
use crate::units::m_to_um;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// One design's Monte Carlo figures.
#[derive(Debug, Clone, Serialize)]
pub struct McRow {
    p50_um: f64,
    p90_um: f64,
    p99_um: f64,
    max_um: f64,
    /// P(band peak <= limit_um); absent without a limit.
    #[serde(rename = "yield")]
    yield_fraction: Option<f64>,
    /// Fraction of samples in which the design keeps its support orbits,
    /// stability margin, current and flux density.
    constraints_hold_fraction: f64,
    /// Fraction of samples with every damper's k_m + k_EM > 0 as built.
    static_stable_fraction: f64,
}

/// The Monte Carlo in summary.json.
#[derive(Debug, Clone, Serialize)]
pub struct McSummary {
    samples: usize,
    seed: u64,
    limit_um: Option<f64>,
    scenario: &'static str,
    /// Whether a sample's `static_stable` proves it stable: the rotor but
    /// its dampers is passive (docs/model.md, section 4).
    static_stable_proves_stability: bool,
    designs: BTreeMap<&'static str, McRow>,
}

/// The scenario set in summary.json.
#[derive(Debug, Clone, Serialize)]
pub struct ScenariosRow {
    count: usize,
    /// The scenarios that decide the robust optimum: index and factors.
    binding: Vec<BTreeMap<String, f64>>,
    check_scenarios: usize,
    rounds: usize,
}

/// `robust` in summary.json.
#[derive(Debug, Clone, Serialize)]
pub struct RobustSummary {
    scenarios: ScenariosRow,
    /// Each design's worst band peak over the scenario set and the check.
    worst_case_um: BTreeMap<&'static str, f64>,
    monte_carlo: McSummary,
    robust_optimum_feasible: Option<bool>,
    /// The worst case over the scenario set the robust optimiser reached,
    /// feasible or not.
    robust_optimum_worst_case_um: Option<f64>,
    /// The constraints the robust optimiser's best design breaks, by
    /// scenario (`s<index>:`), normalised (> 0 violated).
    robust_optimum_violated: BTreeMap<String, f64>,
    tolerances: Vec<ToleranceRow>,
}

/// One tolerance, percent at this edge.
#[derive(Debug, Clone, Serialize)]
pub struct ToleranceRow {
    parameter: &'static str,
    items: Vec<String>,
    range_pct: [f64; 2],
    distribution: &'static str,
    sigma_pct: Option<f64>,
}

fn tolerance_rows(r: &RobustStudy) -> Vec<ToleranceRow> {
    use crate::study::Distribution as D;
    r.tolerances
        .0
        .iter()
        .map(|t| ToleranceRow {
            parameter: t.parameter.name(),
            items: t.item_names.clone(),
            range_pct: [100.0 * (t.low - 1.0), 100.0 * (t.high - 1.0)],
            distribution: match t.distribution {
                D::Uniform => "uniform",
                D::Normal { .. } => "normal (truncated)",
            },
            sigma_pct: match t.distribution {
                D::Uniform => None,
                D::Normal { sigma } => Some(100.0 * sigma),
            },
        })
        .collect()
}

/// `robust` of summary.json, if the study ran it.
pub fn summary(study: &Study) -> Option<RobustSummary> {
    let r = study.robust.as_ref()?;
    let mc = &r.monte_carlo;
    Some(RobustSummary {
        scenarios: ScenariosRow {
            count: r.scenario_count,
            binding: r
                .binding
                .iter()
                .map(|b| {
                    let mut m: BTreeMap<String, f64> = b.factors.iter().cloned().collect();
                    m.insert("index".into(), b.index as f64);
                    m
                })
                .collect(),
            check_scenarios: r.check_scenarios,
            rounds: r.rounds.len(),
        },
        worst_case_um: r
            .worst_case_m
            .iter()
            .map(|(k, v)| (k.label(), m_to_um(*v)))
            .collect(),
        monte_carlo: McSummary {
            samples: mc.samples,
            seed: mc.seed,
            limit_um: mc.limit_m.map(m_to_um),
            scenario: "band peak (linear, steady state) over the Monte Carlo samples of the tolerance distributions",
            static_stable_proves_stability: mc.passive_rotor,
            designs: mc
                .designs
                .iter()
                .map(|(k, d)| {
                    (
                        k.label(),
                        McRow {
                            p50_um: m_to_um(d.p50_m),
                            p90_um: m_to_um(d.p90_m),
                            p99_um: m_to_um(d.p99_m),
                            max_um: m_to_um(d.max_m),
                            yield_fraction: d.yield_fraction,
                            constraints_hold_fraction: d.holds_fraction,
                            static_stable_fraction: d.static_stable_fraction,
                        },
                    )
                })
                .collect(),
        },
        robust_optimum_feasible: r.optimum.as_ref().map(|o| o.optimum.feasible),
        robust_optimum_worst_case_um: r.optimum.as_ref().map(|o| m_to_um(o.optimum.objective_m)),
        robust_optimum_violated: r
            .optimum
            .iter()
            .flat_map(|o| o.violated.iter().cloned())
            .collect(),
        tolerances: tolerance_rows(r),
    })
}

/// monte_carlo.csv: per sample its factors and each design's band peak
/// (um). The rows hold numbers and booleans only, which CSV never quotes:
/// they are written straight into the text, the header through the `csv`
/// crate ([`Table`]).
pub fn csv(study: &Study) -> Option<Vec<u8>> {
    use super::table::push_fixed;
    let r = study.robust.as_ref()?;
    let mc = &r.monte_carlo;
    let mut header = vec!["sample".to_string()];
    header.extend(r.coordinates.iter().map(|c| format!("{c}_factor")));
    for (k, _) in &mc.designs {
        header.push(format!("{}_band_peak_um", k.label()));
        header.push(format!("{}_constraints_hold", k.label()));
    }
    let mut csv = Table {
        header,
        rows: Vec::new(),
    }
    .to_csv();
    let mut text = String::with_capacity(csv.len() * (mc.draws.len() + 1));
    for s in &mc.draws {
        let _ = write!(text, "{}", s.index);
        for f in &s.scenario.0 {
            text.push(',');
            push_fixed(&mut text, *f, 6);
        }
        for d in 0..mc.designs.len() {
            text.push(',');
            push_fixed(&mut text, m_to_um(s.peak_m[d]), 4);
            text.push_str(if s.holds[d] { ",true" } else { ",false" });
        }
        text.push('\n');
    }
    csv.extend_from_slice(text.as_bytes());
    Some(csv)
}

fn colour(k: DesignKind) -> &'static str {
    match k {
        DesignKind::Baseline => "#5a5a5a",
        DesignKind::Hand => "#1f77b4",
        DesignKind::Optimised => "#d62728",
        DesignKind::OptimisedRunUp => "#9467bd",
        DesignKind::Robust => "#2ca02c",
    }
}

/// monte_carlo_cdf.svg: each design's empirical CDF of the band peak, the
/// limit as a vertical line.
pub fn cdf_svg(study: &Study) -> Option<String> {
    let r = study.robust.as_ref()?;
    let mc = &r.monte_carlo;
    let (w, h, l, b) = (800.0, 480.0, 70.0, 50.0);
    let (pw, ph) = (w - l - 160.0, h - b - 30.0);
    let all = mc.draws.iter().flat_map(|s| s.peak_m.iter().copied());
    let (lo, hi) = all.fold((f64::INFINITY, 0.0f64), |(a, c), v| (a.min(v), c.max(v)));
    let hi = mc.limit_m.map_or(hi, |x| hi.max(x));
    let (lo, hi) = (m_to_um(lo) * 0.95, m_to_um(hi) * 1.05);
    let x = |v: f64| l + pw * (v - lo) / (hi - lo).max(1e-12);
    let y = |p: f64| 30.0 + ph * (1.0 - p);
    let mut s = format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"12\"><rect width=\"100%\" height=\"100%\" fill=\"white\"/>");
    let _ = write!(s, "<text x=\"{}\" y=\"18\" text-anchor=\"middle\" font-size=\"14\">Band peak over {} Monte Carlo samples of the tolerances (linear, steady state)</text>", w / 2.0, mc.samples);
    let _ = write!(
        s,
        "<rect x=\"{l}\" y=\"30\" width=\"{pw}\" height=\"{ph}\" fill=\"none\" stroke=\"#444\"/>"
    );
    for k in 0..=5 {
        let v = lo + (hi - lo) * k as f64 / 5.0;
        let _ = write!(
            s,
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{v:.0}</text>",
            x(v),
            30.0 + ph + 16.0
        );
        let p = k as f64 / 5.0;
        let _ = write!(s, "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{p:.1}</text><line x1=\"{l}\" x2=\"{:.1}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"#ddd\"/>", l - 6.0, y(p) + 4.0, l + pw, y(p), y(p));
    }
    let _ = write!(s, "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">largest disk orbit in the band (um)</text>", l + pw / 2.0, h - 8.0);
    let _ = write!(s, "<text x=\"16\" y=\"{:.1}\" transform=\"rotate(-90 16 {:.1})\" text-anchor=\"middle\">fraction of samples at or below</text>", 30.0 + ph / 2.0, 30.0 + ph / 2.0);
    for (d, (k, _)) in mc.designs.iter().enumerate() {
        let mut v: Vec<f64> = mc.draws.iter().map(|s| m_to_um(s.peak_m[d])).collect();
        v.sort_by(f64::total_cmp);
        let n = v.len() as f64;
        let pts: Vec<String> = v
            .iter()
            .enumerate()
            .map(|(i, &a)| format!("{:.1},{:.1}", x(a), y((i + 1) as f64 / n)))
            .collect();
        let _ = write!(
            s,
            "<polyline fill=\"none\" stroke=\"{}\" stroke-width=\"2\" points=\"{}\"/>",
            colour(*k),
            pts.join(" ")
        );
        let ly = 40.0 + 18.0 * d as f64;
        let _ = write!(s, "<line x1=\"{:.1}\" x2=\"{:.1}\" y1=\"{ly}\" y2=\"{ly}\" stroke=\"{}\" stroke-width=\"2\"/><text x=\"{:.1}\" y=\"{:.1}\">{}</text>", l + pw + 10.0, l + pw + 30.0, colour(*k), l + pw + 35.0, ly + 4.0, k.label());
    }
    if let Some(lim) = mc.limit_m {
        let xl = x(m_to_um(lim));
        let _ = write!(s, "<line x1=\"{xl:.1}\" x2=\"{xl:.1}\" y1=\"30\" y2=\"{:.1}\" stroke=\"black\" stroke-dasharray=\"5,4\"/><text x=\"{:.1}\" y=\"44\">limit {:.0} um</text>", 30.0 + ph, xl + 4.0, m_to_um(lim));
    }
    s.push_str("</svg>\n");
    Some(s)
}

fn cell(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{v:.1}"))
}

/// The robust section of the page, with the Monte Carlo's chart (`cdf`,
/// [`cdf_svg`], made once for the page and its file).
pub fn html(s: &mut String, study: &Study, cdf: Option<&str>) {
    use super::html::esc;
    let Some(r) = &study.robust else {
        return;
    };
    let mc = &r.monte_carlo;
    let _ = write!(s, "<h2>Robust design under tolerances</h2><p>Scenario: the linear steady-state band peak (largest disk orbit in the band, every unbalance case) of each design when the rotor and the dampers scatter within the tolerances below. 'Nominal' is the nominal rotor; 'worst case' the largest over the robust optimiser's scenario set ({} scenarios) and its worst-case search ({} points of the tolerance box: uniform points and corners); 'Monte Carlo' the percentiles over {} samples of the tolerance distributions (seed {}).</p>", r.scenario_count, r.check_scenarios, mc.samples, mc.seed);
    s.push_str(
        "<table><tr><th>parameter</th><th>items</th><th>range (%)</th><th>distribution</th></tr>",
    );
    for t in tolerance_rows(r) {
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{:+.1} .. {:+.1}</td><td>{}{}</td></tr>",
            t.parameter,
            esc(&t.items.join(", ")),
            t.range_pct[0],
            t.range_pct[1],
            t.distribution,
            t.sigma_pct
                .map_or(String::new(), |v| format!(", sigma {v:.1} %"))
        );
    }
    s.push_str("</table>");
    let limit = mc
        .limit_m
        .map_or("-".into(), |l| format!("{:.0}", m_to_um(l)));
    let _ = write!(s, "<table><tr><th>design</th><th>nominal (um)</th><th>worst case (um)</th><th>MC p50 (um)</th><th>MC p90 (um)</th><th>MC p99 (um)</th><th>MC max (um)</th><th>yield, peak &le; {limit} um</th><th>constraints hold</th><th>k_m + k_EM &gt; 0</th></tr>");
    for (k, d) in &mc.designs {
        let nominal = study.design(*k).map(|x| m_to_um(x.objective_m()));
        let worst = r
            .worst_case_m
            .iter()
            .find(|w| w.0 == *k)
            .map(|w| m_to_um(w.1));
        let _ = write!(s, "<tr><td>{}</td><td>{}</td><td>{}</td><td>{:.1}</td><td>{:.1}</td><td>{:.1}</td><td>{:.1}</td><td>{}</td><td>{:.1} %</td><td>{:.1} %</td></tr>", k.label(), cell(nominal), cell(worst), m_to_um(d.p50_m), m_to_um(d.p90_m), m_to_um(d.p99_m), m_to_um(d.max_m), d.yield_fraction.map_or("-".into(), |y| format!("{:.1} %", 100.0 * y)), 100.0 * d.holds_fraction, 100.0 * d.static_stable_fraction);
    }
    s.push_str("</table><p>Stability in the samples: each damper's static stiffness k_m + k_EM with k_m, G and R as built (the condition the electromagnet's negative stiffness can break). ");
    s.push_str(if mc.passive_rotor { "With it positive the damper is passive (a spring k_m + k_EM beside a spring -k_EM in series with a dashpot -k_EM/w_RL), and every other part of this rotor is passive too (no cross-coupled stiffness, no speed-dependent coefficients; the tolerances scale springs, masses and dampers), so a sample with it positive cannot gain energy at any speed: the column is a proof of stability, not only a static test." } else { "This rotor has cross-coupled or speed-dependent coefficients, so the column is not a proof of stability." });
    s.push_str(" The eigenvalues are computed on the nominal designs (Campbell diagrams above). 'Constraints hold': every support orbit within gap_ratio G (G as built), the stability margin, current and flux density in the sample.</p>");
    match &r.optimum {
        Some(o) => {
            let _ = write!(s, "<p>Robust optimiser: the worst band peak over a scenario set minimised, each scenario's support orbits, stability margin, current and flux density held, the design rules and the power budget on the nominal design. The set started from the nominal rotor and the linearised worst corner of the nominal optimum and grew in {} rounds to {} scenarios (the check's worst added while more than the tolerance worse than the set's worst or breaking a constraint). Worst case over the set: {:.1} um ({}).</p>", r.rounds.len(), r.scenario_count, m_to_um(o.optimum.objective_m), if o.optimum.feasible { "feasible in every scenario".to_string() } else { format!("no design feasible in every scenario was found at the budget, so no robust design is analysed; the best one breaks {}", esc(&o.violated.iter().map(|(n, v)| format!("{n} (+{:.1} %)", 100.0 * v)).collect::<Vec<_>>().join(", "))) });
        }
        None => s.push_str("<p>No robust optimisation ([design] robust = false): the worst case is over the worst-case search's scenarios.</p>"),
    }
    // inline like every chart of the page (it stands alone); the file beside it too
    if let Some(svg) = cdf {
        s.push_str("<p>");
        s.push_str(svg);
        s.push_str("</p>");
    }
}

/// The robust lines of the text summary.
pub fn text(study: &Study) -> String {
    let mut s = String::new();
    let Some(r) = &study.robust else {
        return s;
    };
    let mc = &r.monte_carlo;
    let _ = writeln!(
        s,
        "  Robust design ({} tolerance coordinates; band peak, linear steady state):",
        r.coordinates.len()
    );
    for (k, d) in &mc.designs {
        let worst = r
            .worst_case_m
            .iter()
            .find(|w| w.0 == *k)
            .map(|w| m_to_um(w.1));
        let _ = writeln!(s, "    {:<10} worst case {} um; Monte Carlo ({} samples) p50 {:.1}, p90 {:.1}, p99 {:.1} um{}", k.label(), cell(worst), mc.samples, m_to_um(d.p50_m), m_to_um(d.p90_m), m_to_um(d.p99_m), d.yield_fraction.zip(mc.limit_m).map_or(String::new(), |(y, l)| format!(", yield {:.1} % at {:.0} um", 100.0 * y, m_to_um(l))));
    }
    if let Some(o) = r.optimum.as_ref().filter(|o| !o.optimum.feasible) {
        let _ = writeln!(
            s,
            "    robust optimiser: no design keeps every constraint in every scenario at the budget; its best breaks {}",
            o.violated
                .iter()
                .map(|(n, v)| format!("{n} (+{:.1} %)", 100.0 * v))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    s
}
