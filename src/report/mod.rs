//! Results on disk: summary.json and CSV tables, each written to a
//! temporary file in the target folder and renamed, so a killed run leaves
//! the old file or the new one, never a torn one.

pub mod charts;
pub mod html;
pub mod text;

use crate::analysis::{orbit_major, rad_s_to_rpm};
use crate::study::{DesignResult, Study};
use serde_json::{json, Map, Value};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Write `bytes` to `path` atomically (temporary file in the same folder, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

fn um(m: f64) -> f64 {
    m * 1e6
}

fn peaks_json(d: &DesignResult, case: usize) -> Value {
    let p = &d.peaks[case];
    json!({
        "peak_um": um(p.peak.amplitude_m),
        "peak_rpm": rad_s_to_rpm(p.peak.speed_rad_s),
        "band_peak_um": um(p.band_peak.amplitude_m),
        "band_peak_rpm": rad_s_to_rpm(p.band_peak.speed_rad_s),
    })
}

fn critical_json(d: &DesignResult) -> Value {
    Value::Array(
        d.critical_speeds
            .iter()
            .map(|c| json!({"rpm": c.rpm, "whirl": c.whirl.as_str(), "mode": c.mode, "damping_ratio": c.damping_ratio}))
            .collect(),
    )
}

/// The problem's reference figures (`[reference]`) beside ours:
/// `(label, published rpm, samd-opt rpm)` per forward critical speed.
pub fn reference_rows(study: &Study) -> Vec<(String, f64, Option<f64>)> {
    let forward: Vec<f64> = study.designs[0]
        .critical_speeds
        .iter()
        .filter(|c| c.whirl.as_str() == "forward")
        .map(|c| c.rpm)
        .collect();
    study
        .problem
        .reference
        .iter()
        .flat_map(|r| r.forward_critical_speeds_rpm.iter().copied())
        .enumerate()
        .map(|(i, r)| {
            (
                format!("forward critical speed {}", i + 1),
                r,
                forward.get(i).copied(),
            )
        })
        .collect()
}

/// What the results assume: the problem's stated assumptions, and how ball
/// bearings enter the linear analyses when there are any.
pub fn assumptions(study: &Study) -> Vec<String> {
    let mut out: Vec<String> = study
        .problem
        .reference
        .iter()
        .flat_map(|r| r.assumptions.iter().cloned())
        .collect();
    if study.problem.bearings.iter().any(|b| b.ball.is_some()) {
        out.push("Bearing linearisation: ball bearings enter the linear analyses as isotropic springs equal to the vertical Hertz tangent stiffness at the static equilibrium under gravity, ball 1 at the bottom.".into());
    }
    out
}

/// The summary as JSON.
pub fn summary(study: &Study) -> Value {
    let p = &study.problem;
    let b = &study.built;
    let base = &study.designs[0];
    let mut response = Map::new();
    for (k, case) in p.cases.iter().enumerate() {
        let mut per = Map::new();
        for d in &study.designs {
            per.insert(d.label.clone(), peaks_json(d, k));
        }
        response.insert(case.name.clone(), Value::Object(per));
    }
    let mut objective = Map::new();
    for d in &study.designs {
        objective.insert(d.label.clone(), json!(um(d.objective_m())));
    }
    let mut dampers = Map::new();
    for d in study.designs.iter().filter(|d| !d.dampers.is_empty()) {
        let list: Vec<Value> = study
            .damper_reports(&d.dampers)
            .into_iter()
            .map(|r| {
                let (x, q) = (r.design, r.properties);
                json!({
                    "name": r.name, "support": r.support, "node": r.node,
                    "r_ohm": x.r_ohm, "n_turns": x.n_turns, "v_volt": x.v_volt, "gap_m": x.gap_m, "k_m_n_per_m": x.k_m_n_per_m,
                    "l0_h": q.l0_h, "w_rl_rad_s": q.w_rl_rad_s, "w_z_rad_s": q.w_z_rad_s, "k_em_n_per_m": q.k_em_n_per_m,
                    "k_eq_n_per_m": q.k_eq_n_per_m, "power_w": q.power_w, "power_support_w": 2.0 * q.power_w,
                    "current_a": q.current_a, "current_density_a_per_mm2": q.current_density_a_per_m2 * 1e-6,
                    "flux_density_t": q.flux_density_t, "coil_resistance_ohm": q.coil_resistance_ohm,
                    "c_nominal_ns_per_m": q.c_nominal_ns_per_m, "c_eq_ns_per_m": r.c_eq_ns_per_m,
                })
            })
            .collect();
        dampers.insert(d.label.clone(), Value::Array(list));
    }
    let reference: Value = match p
        .reference
        .as_ref()
        .filter(|r| !r.forward_critical_speeds_rpm.is_empty())
    {
        Some(r) => json!({
            "source": r.source,
            "forward_critical_speeds": reference_rows(study)
                .into_iter()
                .map(|(_, r, ours)| json!({"reference_rpm": r, "samd_opt_rpm": ours, "difference_percent": ours.map(|o| 100.0 * (o - r) / r)}))
                .collect::<Vec<_>>(),
        }),
        None => Value::Null,
    };
    let mut critical = Map::new();
    for d in &study.designs {
        critical.insert(d.label.clone(), critical_json(d));
    }
    let (optimizer, pareto_list) = match &study.optimisation {
        Some(o) => optimiser_json(o),
        None => (Value::Null, Value::Null),
    };
    json!({
        "problem": p.name,
        "file": p.file,
        "assumptions": assumptions(study),
        "model": {
            "dofs": b.model.dofs(),
            "elements": b.model.elements.len(),
            "mesh_refine": p.refine,
            "total_mass_kg": b.model.rotor_mass_kg(),
            "bearing_linear_stiffness_n_per_m": b.bearing_stiffness.iter().map(|s| s.used_n_per_m).collect::<Vec<_>>(),
            "bearings": b.bearing_stiffness,
        },
        "natural_frequencies_at_rest": {
            "undamped_hz": study.at_rest.undamped_rad_s.iter().map(|w| w / (2.0 * std::f64::consts::PI)).collect::<Vec<_>>(),
            "damped_hz": study.at_rest.damped_rad_s.iter().map(|w| w / (2.0 * std::f64::consts::PI)).collect::<Vec<_>>(),
            "damping_ratios": study.at_rest.damping_ratios,
            "log_decrements": study.at_rest.log_decrements,
        },
        "eigenvalues": {
            "range_hz": crate::study::MODAL_CUTOFF_HZ,
            "at_rest": study.at_rest.accuracy,
            "campbell": study.designs.iter().map(|d| (d.label.clone(), json!(d.campbell.accuracy))).collect::<serde_json::Map<_, _>>(),
        },
        "critical_speeds": critical_json(base),
        "critical_speeds_by_design": critical,
        "stability": study.designs.iter().map(|d| (d.label.clone(), json!({
            "stable": d.campbell.onset_rad_s.is_none(),
            "onset_rpm": d.campbell.onset_rad_s.map(rad_s_to_rpm),
            "max_real_part_per_s": d.campbell.max_real_part,
        }))).collect::<serde_json::Map<_, _>>(),
        "reference_comparison": reference,
        "response": response,
        "objective_um": objective,
        "dampers": dampers,
        "optimizer": optimizer,
        "pareto": pareto_list.get("with_rules").cloned().unwrap_or(Value::Null),
        "pareto_without_pole_zero_rules": pareto_list.get("without_pole_zero_rules").cloned().unwrap_or(Value::Null),
        "pareto_hand": pareto_list.get("hand").cloned().unwrap_or(Value::Null),
        "transient": transient_json(study),
    })
}

fn design_name(label: &str) -> &str {
    if label == "none" {
        "baseline"
    } else {
        label
    }
}

fn transient_json(study: &Study) -> Value {
    if study.transients.is_empty() {
        return Value::Null;
    }
    let mut constant = Map::new();
    let mut run_up = Map::new();
    for r in &study.transients {
        let worst = r
            .disks
            .values()
            .map(|d| d.max_amplitude_um)
            .fold(0.0, f64::max);
        let at = r
            .disks
            .values()
            .max_by(|a, b| a.max_amplitude_um.total_cmp(&b.max_amplitude_um))
            .map_or(0.0, |d| d.at_rpm);
        match r.rpm {
            Some(rpm) => {
                constant.insert("rpm".into(), json!(rpm));
                constant.insert("case".into(), json!(r.case));
                let amp = r
                    .disks
                    .values()
                    .filter_map(|d| d.one_x_major_um)
                    .fold(0.0, f64::max);
                constant.insert(design_name(&r.design).into(), json!({"disk_amplitude_um": amp, "r_max_um": r.disks.values().map(|d| d.r_max_um).fold(0.0, f64::max), "disks": r.disks}));
            }
            None => {
                run_up.insert("run_up_rpm".into(), json!(r.run_up_rpm));
                run_up.insert("case".into(), json!(r.case));
                run_up.insert(
                    design_name(&r.design).into(),
                    json!({"max_disk_amplitude_um": worst, "at_rpm": at, "disks": r.disks}),
                );
            }
        }
    }
    json!({"constant_speed": constant, "run_up": run_up, "dt_s": study.transients[0].dt_s, "scheme": "Wilson-theta, theta 1.4, Hertz ball bearings, gravity, damper states"})
}

/// transient.json of one run (the `transient` command).
pub fn transient_report_json(r: &crate::transient_study::TransientReport) -> Value {
    json!({
        "rpm": r.rpm, "run_up_rpm": r.run_up_rpm, "duration_s": r.duration_s, "dt_s": r.dt_s,
        "case": r.case, "design": r.design, "seconds": r.seconds, "newton_per_step": r.newton_per_step,
        "disks": r.disks,
        "spectrum": r.spectrum.iter().map(|l| json!({"freq_hz": l.freq_hz, "amp_um": l.amp})).collect::<Vec<_>>(),
        "varying_compliance_hz": r.varying_compliance_hz,
    })
}

/// Stem of a transient run's files.
pub fn transient_stem(r: &crate::transient_study::TransientReport) -> String {
    format!(
        "transient_{}_{}",
        design_name(&r.design),
        if r.rpm.is_some() {
            "constant"
        } else {
            "run_up"
        }
    )
}

fn designs_json(designs: &[crate::damper::DamperDesign]) -> Value {
    Value::Array(
        designs
            .iter()
            .map(|d| json!({"r_ohm": d.r_ohm, "n_turns": d.n_turns, "v_volt": d.v_volt, "gap_m": d.gap_m, "k_m_n_per_m": d.k_m_n_per_m}))
            .collect(),
    )
}

fn front_json(front: &[crate::optimise::design::ParetoPoint]) -> Value {
    Value::Array(
        front
            .iter()
            .map(|pt| {
                let o = &pt.optimum;
                json!({
                    "power_budget_w": pt.power_budget_w,
                    "power_w": o.power_w,
                    "objective_um": if o.feasible { json!(um(o.objective_m)) } else { Value::Null },
                    "feasible": o.feasible,
                    "termination": o.termination,
                    "active_constraints": o.active_constraints,
                    "designs": designs_json(&o.designs),
                })
            })
            .collect(),
    )
}

fn optimiser_json(o: &crate::study::Optimisation) -> (Value, Value) {
    let opt = &o.optimum;
    let hand: Vec<Value> = o
        .hand_constraints
        .iter()
        .map(|(n, v)| json!({"constraint": n, "value": v, "violated": *v > crate::study::VIOLATED}))
        .collect();
    let violated = o.hand_violations();
    let optimizer = json!({
        "termination": opt.termination,
        "feasible": opt.feasible,
        "iterations": opt.iterations,
        "starts": opt.starts,
        "starts_at_best": opt.starts_at_best,
        "evaluations": opt.evaluations,
        "active_constraints": opt.active_constraints,
        "objective_um": if opt.feasible { json!(um(opt.objective_m)) } else { Value::Null },
        "power_w": opt.power_w,
        "power_budget_w": o.spec.power_budget_w,
        "pole_zero_rules": o.spec.pole_zero_rules,
        "tie_break": "least total power, then least current, at the same k_m, k_EM and w_RL per damper",
        "designs": designs_json(&opt.designs),
        "seconds": "in timings.json (wall time would make summary.json differ between runs)",
        "hand_design": {
            "objective_um": o.hand_objective_m.map(um),
            "feasible": violated.is_empty(),
            "violated_constraints": violated,
            "constraints": hand,
        },
    });
    let pareto = json!({
        "with_rules": front_json(&o.pareto),
        "without_pole_zero_rules": front_json(&o.pareto_without_rules),
        "hand": o.hand_objective_m.map(|j| json!({"power_w": o.spec.power_budget_w, "objective_um": um(j)})),
    });
    (optimizer, pareto)
}

/// pareto.csv: both fronts, one row per budget.
pub fn pareto_csv(o: &crate::study::Optimisation) -> String {
    let mut s = String::from("front,power_budget_w,power_w,objective_um,feasible");
    let nd = o.optimum.designs.len();
    for d in 0..nd {
        let _ = write!(
            s,
            ",d{d}_r_ohm,d{d}_n_turns,d{d}_v_volt,d{d}_gap_mm,d{d}_k_m_n_per_m"
        );
    }
    s.push('\n');
    for (name, front) in [
        ("with_rules", &o.pareto),
        ("without_pole_zero_rules", &o.pareto_without_rules),
    ] {
        for pt in front {
            let op = &pt.optimum;
            let j = if op.feasible {
                format!("{:.6}", um(op.objective_m))
            } else {
                String::new()
            };
            let _ = write!(
                s,
                "{name},{:.6e},{:.6e},{j},{}",
                pt.power_budget_w, op.power_w, op.feasible
            );
            for d in &op.designs {
                let _ = write!(
                    s,
                    ",{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}",
                    d.r_ohm,
                    d.n_turns,
                    d.v_volt,
                    d.gap_m * 1e3,
                    d.k_m_n_per_m
                );
            }
            s.push('\n');
        }
    }
    s
}

/// campbell.csv of one design: speed and, per branch, frequency, damping ratio, whirl.
pub fn campbell_csv(d: &DesignResult) -> String {
    let c = &d.campbell;
    let mut s = String::from("speed_rpm");
    for b in &c.branches {
        let _ = write!(s, ",mode{0}_hz,mode{0}_damping_ratio,mode{0}_whirl", b.mode);
    }
    s.push('\n');
    for (k, &w) in c.speeds_rad_s.iter().enumerate() {
        let _ = write!(s, "{:.3}", rad_s_to_rpm(w));
        for b in &c.branches {
            let _ = write!(
                s,
                ",{:.6},{:.6e},{}",
                b.frequency_rad_s[k] / (2.0 * std::f64::consts::PI),
                b.damping_ratio[k],
                b.whirl[k].as_str()
            );
        }
        s.push('\n');
    }
    s
}

/// response_<case>.csv: per speed, per design, per point the major semi-axis (um) and x phase (deg).
pub fn response_csv(study: &Study, case: usize) -> String {
    let mut s = String::from("speed_rpm");
    for d in &study.designs {
        for p in &study.points {
            let _ = write!(s, ",{0}_{1}_major_um,{0}_{1}_phase_deg", d.label, p.name);
        }
    }
    s.push('\n');
    let speeds = &study.designs[0].sweep.speeds_rad_s;
    for (k, &w) in speeds.iter().enumerate() {
        let _ = write!(s, "{:.3}", rad_s_to_rpm(w));
        for d in &study.designs {
            for (i, _) in study.points.iter().enumerate() {
                let (x, y) = d.sweep.amplitudes[case][k][i];
                let _ = write!(
                    s,
                    ",{:.6e},{:.3}",
                    um(orbit_major(x, y)),
                    x.arg().to_degrees()
                );
            }
        }
        s.push('\n');
    }
    s
}

/// Refuse to write a result with a non-finite number in it: JSON would turn
/// it into null and a CSV into "NaN", both silently.
pub fn check_finite(study: &Study) -> Result<(), String> {
    let bad = |what: &str| {
        Err(format!(
            "non-finite {what}: the model or a design is numerically broken; check the inputs"
        ))
    };
    if study
        .natural_frequencies_rad_s
        .iter()
        .any(|v| !v.is_finite())
    {
        return bad("natural frequency");
    }
    for d in &study.designs {
        if d.critical_speeds
            .iter()
            .any(|c| !c.rpm.is_finite() || !c.damping_ratio.is_finite())
        {
            return bad(&format!("critical speed ({})", d.label));
        }
        if d.peaks.iter().any(|p| {
            !(p.peak.amplitude_m.is_finite()
                && p.band_peak.amplitude_m.is_finite()
                && p.peak.speed_rad_s.is_finite()
                && p.band_peak.speed_rad_s.is_finite())
        }) {
            return bad(&format!("response peak ({})", d.label));
        }
        if d.sweep.amplitudes.iter().flatten().flatten().any(|(x, y)| {
            !(x.re.is_finite() && x.im.is_finite() && y.re.is_finite() && y.im.is_finite())
        }) {
            return bad(&format!("response amplitude ({})", d.label));
        }
        if d.campbell.branches.iter().any(|b| {
            b.frequency_rad_s
                .iter()
                .chain(&b.damping_ratio)
                .any(|v| !v.is_finite())
        }) {
            return bad(&format!("Campbell frequency ({})", d.label));
        }
    }
    for r in &study.transients {
        if r.disks.values().any(|d| {
            !(d.max_amplitude_um.is_finite() && d.r_max_um.is_finite() && d.mean_y_um.is_finite())
        }) {
            return bad("transient figure");
        }
    }
    Ok(())
}

/// Write summary.json and the CSV tables into `dir`; returns the files written.
pub fn write_study(study: &Study, dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    check_finite(study).map_err(std::io::Error::other)?;
    let mut files = Vec::new();
    let mut put = |name: String, bytes: Vec<u8>| -> std::io::Result<()> {
        let path = dir.join(name);
        write_atomic(&path, &bytes)?;
        files.push(path);
        Ok(())
    };
    for d in &study.designs {
        let name = if d.label == "baseline" {
            "campbell.csv".to_string()
        } else {
            format!("campbell_{}.csv", d.label)
        };
        put(name, campbell_csv(d).into_bytes())?;
    }
    for (k, case) in study.problem.cases.iter().enumerate() {
        put(
            format!("response_{}.csv", case.name),
            response_csv(study, k).into_bytes(),
        )?;
    }
    if let Some(o) = &study.optimisation {
        if !o.pareto.is_empty() {
            put("pareto.csv".into(), pareto_csv(o).into_bytes())?;
            let (_, front) = optimiser_json(o);
            put(
                "pareto.json".into(),
                (serde_json::to_string_pretty(&front).expect("plain data") + "\n").into_bytes(),
            )?;
        }
        let t = json!({"optimizer_seconds": o.seconds, "pareto_seconds": o.pareto_seconds});
        put(
            "timings.json".into(),
            (serde_json::to_string_pretty(&t).expect("plain data") + "\n").into_bytes(),
        )?;
    }
    for r in &study.transients {
        put(
            format!("{}.csv", transient_stem(r)),
            crate::transient_study::history_csv(r, 10).into_bytes(),
        )?;
    }
    let pages = html::write(study, dir)?;
    let mut json = serde_json::to_string_pretty(&summary(study)).expect("summary is plain data");
    json.push('\n');
    put("summary.json".into(), json.into_bytes())?;
    files.extend(pages);
    Ok(files)
}

/// The files of one `transient` command: transient.json, the histories, a chart.
pub fn write_transient(
    r: &crate::transient_study::TransientReport,
    built: &crate::input::Built,
    dir: &Path,
) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let stem = transient_stem(r);
    let mut files = Vec::new();
    let json = serde_json::to_string_pretty(&transient_report_json(r)).expect("plain data") + "\n";
    let p = dir.join("transient.json");
    write_atomic(&p, json.as_bytes())?;
    files.push(p);
    let p = dir.join(format!("{stem}.csv"));
    write_atomic(&p, crate::transient_study::history_csv(r, 10).as_bytes())?;
    files.push(p);
    let q0 = built
        .static_equilibrium
        .as_ref()
        .map_or_else(|| vec![0.0; built.model.dofs()], |s| s.q.clone());
    let png = dir.join(format!("{stem}.png"));
    let svg = crate::render_chart!((900, 650), &png, |root| charts::transient(
        root,
        r,
        &built.model,
        &q0
    ))
    .map_err(std::io::Error::other)?;
    let p = dir.join(format!("{stem}.svg"));
    write_atomic(&p, svg.as_bytes())?;
    files.extend([p, png]);
    Ok(files)
}
