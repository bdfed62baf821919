//! Charts (plotters): SVG for the report, PNG beside it. The font is
//! embedded (DejaVu Sans), so no system font library is needed.

use crate::damper::Impedance;
use crate::files::write_atomic_with;
use crate::study::{Axis, DesignKind, DesignResult, Quantity, Study, TransientReport, Whirl};
use crate::units::{m_to_mm, rad_s_to_hz, rad_s_to_rpm};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

const FONT: &str = "sans-serif";

/// plotters keeps its fonts in a process-wide table; register ours once.
pub fn fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
    });
}

/// The colour of a design, the same in every chart.
pub fn design_colour(kind: DesignKind) -> RGBColor {
    match kind {
        DesignKind::Baseline => RGBColor(90, 90, 90),
        DesignKind::Hand => RGBColor(31, 119, 180),
        DesignKind::Optimised => RGBColor(214, 39, 40),
    }
}

const BAND: RGBColor = RGBColor(255, 200, 120);
type Res = Result<(), String>;

fn err<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

/// One chart and the results it draws.
pub enum Chart<'a> {
    /// Campbell diagram of a design, with the operating band (rpm).
    Campbell(&'a DesignResult, (f64, f64)),
    /// Unbalance response of every design in a case, linear or log scale.
    Response(&'a Study, usize, bool),
    /// The baseline's mode shapes at its critical speeds.
    Modes(&'a Study),
    /// Damper impedance of a design.
    Damper(&'a Study, &'a DesignResult),
    /// A transient run.
    Transient(&'a TransientReport),
    /// A run-up's waterfall.
    Waterfall(&'a TransientReport),
    /// The Pareto fronts.
    Pareto(&'a Study),
}

impl Chart<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Res {
        match *self {
            Chart::Campbell(d, band) => campbell(root, d, band),
            Chart::Response(study, case, log) => response(root, study, case, log),
            Chart::Modes(study) => mode_shapes(root, study),
            Chart::Damper(study, d) => damper(root, study, d),
            Chart::Transient(r) => transient(root, r),
            Chart::Waterfall(r) => waterfall(root, r),
            Chart::Pareto(study) => pareto(root, study),
        }
    }
}

/// Draw a chart to SVG text and to a PNG file (written whole or not at all).
pub fn render(chart: &Chart, size: (u32, u32), png: &Path) -> Result<String, String> {
    fonts();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        chart.draw(&root)?;
        root.present().map_err(err)?;
    }
    write_atomic_with(png, |tmp| {
        let root = BitMapBackend::new(tmp, size).into_drawing_area();
        let io = std::io::Error::other;
        root.fill(&WHITE).map_err(|e| io(err(e)))?;
        chart.draw(&root).map_err(io)?;
        root.present().map_err(|e| io(err(e)))
    })
    .map_err(err)?;
    Ok(svg)
}

/// The legend box, the same in every chart.
fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    size: u32,
) -> Res {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, size))
        .draw()
        .map_err(err)
}

/// The shaded band (speeds or frequencies) over the whole height, with a
/// legend entry when `label` is given.
fn band_rect<DB: DrawingBackend, X: Ranged<ValueType = f64>, Y: Ranged<ValueType = f64>>(
    chart: &mut ChartContext<DB, Cartesian2d<X, Y>>,
    band: (f64, f64),
    y: (f64, f64),
    label: bool,
) -> Res {
    let series = chart
        .draw_series(std::iter::once(Rectangle::new(
            [(band.0, y.0), (band.1, y.1)],
            BAND.mix(0.25).filled(),
        )))
        .map_err(err)?;
    if label {
        series
            .label("operating band")
            .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], BAND.mix(0.5).filled()));
    }
    Ok(())
}

/// Campbell diagram of one design.
pub fn campbell<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    d: &DesignResult,
    band_rpm: (f64, f64),
) -> Res {
    let c = &d.campbell;
    let rpm: Vec<f64> = c.speeds_rad_s.iter().map(|w| rad_s_to_rpm(*w)).collect();
    let x_max = *rpm.last().unwrap_or(&1.0);
    let y_max = c
        .branches
        .iter()
        .flat_map(|b| b.frequency_rad_s.iter())
        .fold(0.0f64, |a, w| a.max(rad_s_to_hz(*w)))
        .min(x_max / 60.0 * 1.6)
        .max(1.0);
    let mut chart = ChartBuilder::on(root)
        .caption(format!("Campbell diagram ({})", d.kind), (FONT, 22))
        .margin(12)
        .margin_right(30)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x_max, 0.0..y_max)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("shaft speed (rpm)")
        .y_desc("natural frequency (Hz)")
        .label_style((FONT, 14))
        .draw()
        .map_err(err)?;
    band_rect(&mut chart, band_rpm, (0.0, y_max), true)?;
    let fw = RGBColor(31, 119, 180);
    let bw = RGBColor(255, 127, 14);
    let (mut fw_labelled, mut bw_labelled) = (false, false);
    for b in c
        .branches
        .iter()
        .filter(|b| b.frequency_rad_s.iter().any(|w| rad_s_to_hz(*w) < y_max))
    {
        // split each branch into runs of one whirl direction
        let mut start = 0;
        while start < rpm.len() {
            let w = b.whirl[start];
            let mut end = start;
            while end + 1 < rpm.len() && b.whirl[end + 1] == w {
                end += 1;
            }
            let pts: Vec<(f64, f64)> = (start..=(end + 1).min(rpm.len() - 1))
                .map(|k| (rpm[k], rad_s_to_hz(b.frequency_rad_s[k])))
                .collect();
            let colour = if w == Whirl::Backward { bw } else { fw };
            let series = chart
                .draw_series(LineSeries::new(pts, colour.stroke_width(2)))
                .map_err(err)?;
            if w == Whirl::Backward && !bw_labelled {
                series.label("backward whirl").legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 14, y)], bw.stroke_width(2))
                });
                bw_labelled = true;
            } else if w != Whirl::Backward && !fw_labelled {
                series.label("forward whirl").legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 14, y)], fw.stroke_width(2))
                });
                fw_labelled = true;
            }
            start = end + 1;
        }
    }
    chart
        .draw_series(LineSeries::new(
            vec![(0.0, 0.0), (x_max, x_max / 60.0)],
            BLACK.stroke_width(1),
        ))
        .map_err(err)?
        .label("1x (synchronous)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], BLACK));
    for (i, cs) in d.critical_speeds.iter().enumerate() {
        let (x, y) = (cs.speed_rpm(), cs.speed_rpm() / 60.0);
        chart
            .draw_series(std::iter::once(Circle::new((x, y), 5, RED.filled())))
            .map_err(err)?;
        let label = format!(
            "{:.0} rpm {}",
            cs.speed_rpm(),
            if cs.whirl == Whirl::Backward {
                "B"
            } else {
                "F"
            }
        );
        // alternate the labels below and above the line: close crossings stay readable
        let dy = if i % 2 == 0 { -0.04 } else { 0.06 };
        chart
            .draw_series(std::iter::once(Text::new(
                label,
                (x + 0.012 * x_max, y + dy * y_max),
                (FONT, 13),
            )))
            .map_err(err)?;
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft, 13)?;
    Ok(())
}

fn response_lines<DB: DrawingBackend, Y: Ranged<ValueType = f64>>(
    chart: &mut ChartContext<DB, Cartesian2d<plotters::coord::types::RangedCoordf64, Y>>,
    study: &Study,
    rpm: &[f64],
    f: &dyn Fn(&DesignResult, usize, usize) -> f64,
) -> Res {
    for d in &study.designs {
        let colour = design_colour(d.kind);
        for (i, &p) in study.disk_points.iter().enumerate() {
            let pts: Vec<(f64, f64)> = (0..rpm.len()).map(|k| (rpm[k], f(d, k, p))).collect();
            // first disk solid and bold, the others thinner and lighter
            let style = if i == 0 {
                colour.stroke_width(2)
            } else {
                colour.mix(0.55).stroke_width(1)
            };
            let label = format!("{} {}", d.kind, study.points[p].name);
            chart
                .draw_series(LineSeries::new(pts, style))
                .map_err(err)?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], style));
        }
    }
    Ok(())
}

/// The speeds of the unbalance sweeps (rpm).
fn sweep_rpm(study: &Study) -> Vec<f64> {
    study.designs[0]
        .sweep
        .speeds_rad_s
        .iter()
        .map(|w| rad_s_to_rpm(*w))
        .collect()
}

/// Unbalance response of every design in one case: disk amplitudes (top) and phase (bottom).
pub fn response<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    study: &Study,
    case: usize,
    log: bool,
) -> Res {
    let (top, bottom) = root.split_vertically((root.dim_in_pixel().1 as f64 * 0.68) as u32);
    response_amplitudes(&top, study, case, log)?;
    response_phases(&bottom, study, case)
}

/// The disk orbits' major semi-axes against speed, with the band and each
/// design's band peak marked.
fn response_amplitudes<DB: DrawingBackend>(
    top: &DrawingArea<DB, Shift>,
    study: &Study,
    case: usize,
    log: bool,
) -> Res {
    let rpm = sweep_rpm(study);
    let (x0, x1) = (rpm[0], *rpm.last().unwrap_or(&1.0));
    let band = (
        rad_s_to_rpm(study.problem.band_rad_s.0),
        rad_s_to_rpm(study.problem.band_rad_s.1),
    );
    let nk = rpm.len();
    let all: Vec<f64> = study
        .designs
        .iter()
        .flat_map(|d| {
            study
                .disk_points
                .iter()
                .flat_map(move |&p| (0..nk).map(move |k| d.sweep.major_m(case, k, p) * 1e6))
        })
        .collect();
    let y_max = all.iter().fold(0.0f64, |a, v| a.max(*v)) * 1.15;
    let y_min = all.iter().fold(f64::INFINITY, |a, v| a.min(*v)).max(1e-6);
    let name = &study.problem.cases[case].name;
    if log {
        let mut chart = ChartBuilder::on(top)
            .caption(format!("Unbalance response, {name} case"), (FONT, 22))
            .margin(12)
            .margin_right(30)
            .x_label_area_size(35)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, (y_min..y_max).log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .y_desc("orbit major semi-axis (um)")
            .label_style((FONT, 14))
            .draw()
            .map_err(err)?;
        band_rect(&mut chart, band, (y_min, y_max), false)?;
        response_lines(&mut chart, study, &rpm, &|d, k, p| {
            (d.sweep.major_m(case, k, p) * 1e6).max(y_min)
        })?;
        legend(&mut chart, SeriesLabelPosition::UpperRight, 12)?;
    } else {
        let mut chart = ChartBuilder::on(top)
            .caption(format!("Unbalance response, {name} case"), (FONT, 22))
            .margin(12)
            .margin_right(30)
            .x_label_area_size(35)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, 0.0..y_max)
            .map_err(err)?;
        chart
            .configure_mesh()
            .y_desc("orbit major semi-axis (um)")
            .label_style((FONT, 14))
            .draw()
            .map_err(err)?;
        band_rect(&mut chart, band, (0.0, y_max), true)?;
        response_lines(&mut chart, study, &rpm, &|d, k, p| {
            d.sweep.major_m(case, k, p) * 1e6
        })?;
        for d in &study.designs {
            let pk = d.peaks[case].band_peak;
            let (x, y) = (rad_s_to_rpm(pk.speed_rad_s), pk.amplitude_m * 1e6);
            chart
                .draw_series(std::iter::once(Circle::new(
                    (x, y),
                    4,
                    design_colour(d.kind).filled(),
                )))
                .map_err(err)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{y:.1} um"),
                    (x + 0.01 * (x1 - x0), y),
                    (FONT, 12),
                )))
                .map_err(err)?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight, 12)?;
    }
    Ok(())
}

/// The phase of each disk's x motion against speed.
fn response_phases<DB: DrawingBackend>(
    bottom: &DrawingArea<DB, Shift>,
    study: &Study,
    case: usize,
) -> Res {
    let rpm = sweep_rpm(study);
    let (x0, x1) = (rpm[0], *rpm.last().unwrap_or(&1.0));
    let mut chart = ChartBuilder::on(bottom)
        .margin(12)
        .margin_right(30)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, -180.0..180.0)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("shaft speed (rpm)")
        .y_desc("phase of x (deg)")
        .label_style((FONT, 14))
        .draw()
        .map_err(err)?;
    for d in &study.designs {
        let colour = design_colour(d.kind);
        for &p in &study.disk_points {
            let pts: Vec<(f64, f64)> = (0..rpm.len())
                .map(|k| (rpm[k], d.sweep.amplitudes[case][k][p].0.arg().to_degrees()))
                .collect();
            chart
                .draw_series(
                    pts.into_iter()
                        .map(|xy| Circle::new(xy, 1, colour.filled())),
                )
                .map_err(err)?;
        }
    }
    Ok(())
}

/// Deflected shaft of the mode at each critical speed (the real part of
/// its x motion, from the critical speed's own MAC-tracked shape).
pub fn mode_shapes<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, study: &Study) -> Res {
    let model = &study.built.model;
    let crit = &study.designs[0].critical_speeds;
    let n = crit.len().max(1);
    let areas = root.split_evenly((n.div_ceil(2), 2.min(n)));
    let z: Vec<f64> = model.node_z_m.iter().map(|z| m_to_mm(*z)).collect();
    for (cs, area) in crit.iter().zip(areas.iter()) {
        let m = &cs.shape;
        let defl = &m.x_deflection;
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!(
                    "mode {} at {:.0} rpm ({}, {:.1} Hz)",
                    cs.mode,
                    cs.speed_rpm(),
                    cs.whirl.as_str(),
                    rad_s_to_hz(m.frequency_rad_s)
                ),
                (FONT, 15),
            )
            .margin(8)
            .margin_right(20)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(z[0] - 10.0..z[z.len() - 1] + 10.0, -1.3..1.3)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("axial position (mm)")
            .y_desc("x deflection (normalised)")
            .label_style((FONT, 11))
            .draw()
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                z.iter().zip(defl).map(|(a, b)| (*a, *b)),
                BLUE.stroke_width(2),
            ))
            .map_err(err)?;
        for d in &model.disks {
            let x = z[d.node];
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [
                        (x - 3.0, defl[d.node] - 0.15),
                        (x + 3.0, defl[d.node] + 0.15),
                    ],
                    RGBColor(120, 120, 120).filled(),
                )))
                .map_err(err)?;
        }
        for b in &model.bearings {
            let x = z[b.node];
            chart
                .draw_series(std::iter::once(TriangleMarker::new(
                    (x, -1.2),
                    8,
                    RED.filled(),
                )))
                .map_err(err)?;
            if let Some(j) = b.support {
                chart
                    .draw_series(std::iter::once(Circle::new(
                        (x, m.support[j]),
                        4,
                        RED.mix(0.6).filled(),
                    )))
                    .map_err(err)?;
            }
        }
    }
    Ok(())
}

/// Damper impedance against frequency: |Z|, phase and exact c_eq, with w_z, w_RL and the band.
pub fn damper<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    study: &Study,
    design: &DesignResult,
) -> Res {
    let nd = design.dampers.len().max(1);
    let cols = root.split_evenly((1, nd));
    let band = study.problem.band_rad_s;
    for ((d, report), area) in design
        .dampers
        .iter()
        .zip(&design.damper_reports)
        .zip(cols.iter())
    {
        let z = Impedance::of(&d.design, &d.site.geometry);
        let p = report.properties;
        let (w0, w1) = (10.0f64, 5000.0f64);
        let ws: Vec<f64> = (0..=300)
            .map(|k| (w0.ln() + (w1.ln() - w0.ln()) * k as f64 / 300.0).exp())
            .collect();
        let parts = area.split_evenly((3, 1));
        let mag: Vec<f64> = ws
            .iter()
            .map(|&w| z.at(faer::c64::new(0.0, w)).norm())
            .collect();
        let ph: Vec<f64> = ws
            .iter()
            .map(|&w| z.at(faer::c64::new(0.0, w)).arg().to_degrees())
            .collect();
        let ceq: Vec<f64> = ws.iter().map(|&w| z.c_eq_ns_per_m(w)).collect();
        let series: [(&str, &Vec<f64>); 3] = [
            ("|Z| (N/m)", &mag),
            ("phase of Z (deg)", &ph),
            ("c_eq (N s/m)", &ceq),
        ];
        for (k, ((desc, ys), part)) in series.iter().zip(parts.iter()).enumerate() {
            let (lo, hi) = ys.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, v| {
                (a.0.min(*v), a.1.max(*v))
            });
            let (lo, hi) = if k == 2 {
                (0.0, hi.max(p.c_nominal_ns_per_m) * 1.1)
            } else {
                (
                    lo - 0.05 * (hi - lo).abs() - 1e-9,
                    hi + 0.05 * (hi - lo).abs() + 1e-9,
                )
            };
            let mut chart = ChartBuilder::on(part)
                .caption(
                    if k == 0 {
                        format!("damper {} ({})", d.site.name, design.kind)
                    } else {
                        String::new()
                    },
                    (FONT, 15),
                )
                .margin(6)
                .margin_right(20)
                .x_label_area_size(30)
                .y_label_area_size(60)
                .build_cartesian_2d((w0..w1).log_scale(), lo..hi)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("frequency (rad/s)")
                .y_desc(*desc)
                .label_style((FONT, 11))
                .draw()
                .map_err(err)?;
            band_rect(&mut chart, band, (lo, hi), false)?;
            chart
                .draw_series(LineSeries::new(
                    ws.iter().zip(ys.iter()).map(|(a, b)| (*a, *b)),
                    design_colour(design.kind).stroke_width(2),
                ))
                .map_err(err)?;
            for (w, c) in [(p.w_z_rad_s, GREEN), (p.w_rl_rad_s, MAGENTA)] {
                chart
                    .draw_series(LineSeries::new(vec![(w, lo), (w, hi)], c.stroke_width(1)))
                    .map_err(err)?;
            }
            if k == 2 {
                chart
                    .draw_series(LineSeries::new(
                        vec![
                            (p.w_z_rad_s, p.c_nominal_ns_per_m),
                            (p.w_rl_rad_s, p.c_nominal_ns_per_m),
                        ],
                        BLACK.stroke_width(1),
                    ))
                    .map_err(err)?;
                chart
                    .draw_series(std::iter::once(Text::new(
                        format!("nominal k_m/w_RL = {:.2}", p.c_nominal_ns_per_m),
                        (p.w_z_rad_s, p.c_nominal_ns_per_m * 1.02),
                        (FONT, 11),
                    )))
                    .map_err(err)?;
            }
        }
    }
    Ok(())
}

/// Pareto fronts: peak response against total power, the hand design marked.
pub fn pareto<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, study: &Study) -> Res {
    let Some(o) = &study.optimisation else {
        return Ok(());
    };
    let fronts = [
        (
            "with the pole/zero rules",
            &o.pareto,
            design_colour(DesignKind::Optimised),
        ),
        (
            "without the pole/zero rules",
            &o.pareto_without_rules,
            RGBColor(148, 103, 189),
        ),
    ];
    let pts = |f: &Vec<crate::study::ParetoPoint>| -> Vec<(f64, f64)> {
        f.iter()
            .filter(|p| p.optimum.feasible)
            .map(|p| (p.optimum.power_w, p.optimum.objective_m * 1e6))
            .collect()
    };
    let all: Vec<(f64, f64)> = fronts
        .iter()
        .flat_map(|f| pts(f.1))
        .chain(o.hand_objective_m.map(|j| (o.spec.power_budget_w, j * 1e6)))
        .collect();
    if all.is_empty() {
        return Ok(());
    }
    let (x0, x1) = all
        .iter()
        .fold((f64::INFINITY, 0.0f64), |a, p| (a.0.min(p.0), a.1.max(p.0)));
    let y1 = all.iter().fold(0.0f64, |a, p| a.max(p.1)) * 1.1;
    let baseline = study.designs[0].objective_m() * 1e6;
    let mut chart = ChartBuilder::on(root)
        .caption("Peak response against damper power", (FONT, 22))
        .margin(12)
        .margin_right(30)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(
            (x0 * 0.7..x1 * 1.4).log_scale(),
            0.0..y1.max(baseline * 1.05),
        )
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("total electrical power, all dampers (W)")
        .y_desc("peak disk orbit in the band (um)")
        .label_style((FONT, 14))
        .draw()
        .map_err(err)?;
    for (name, f, colour) in fronts {
        let p = pts(f);
        chart
            .draw_series(LineSeries::new(p.clone(), colour.stroke_width(2)))
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 14, y)], colour.stroke_width(2))
            });
        chart
            .draw_series(p.into_iter().map(|xy| Circle::new(xy, 4, colour.filled())))
            .map_err(err)?;
    }
    chart
        .draw_series(LineSeries::new(
            vec![(x0 * 0.7, baseline), (x1 * 1.4, baseline)],
            design_colour(DesignKind::Baseline).stroke_width(1),
        ))
        .map_err(err)?
        .label("baseline (no damper)")
        .legend(|(x, y)| {
            PathElement::new(
                vec![(x, y), (x + 14, y)],
                design_colour(DesignKind::Baseline),
            )
        });
    if let Some(j) = o.hand_objective_m {
        let hand = design_colour(DesignKind::Hand);
        chart
            .draw_series(std::iter::once(Cross::new(
                (o.spec.power_budget_w, j * 1e6),
                8,
                hand.stroke_width(3),
            )))
            .map_err(err)?
            .label("hand design (violates the spec)")
            .legend(move |(x, y)| Cross::new((x + 7, y), 5, hand.stroke_width(2)));
    }
    legend(&mut chart, SeriesLabelPosition::LowerLeft, 13)?;
    Ok(())
}

/// A transient run: disk displacement from the static position against time
/// (or speed, for a run-up) on top, orbits and forces in the middle, the
/// first disk's x spectrum below.
pub fn transient<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, r: &TransientReport) -> Res {
    let height = root.dim_in_pixel().1 as f64;
    let (top, rest) = root.split_vertically((height * 0.38) as u32);
    let (middle, bottom) = rest.split_vertically((height * 0.34) as u32);
    let (orbit_area, force_area) =
        middle.split_horizontally((root.dim_in_pixel().0 as f64 * 0.4) as u32);
    orbit(&orbit_area, r)?;
    forces(&force_area, r)?;
    displacements(&top, r)?;
    spectrum(&bottom, r)
}

fn transient_title(r: &TransientReport) -> String {
    let stopped = if r.completed() {
        ""
    } else {
        " (stopped at a limit)"
    };
    match (r.rpm, r.run_up_rpm) {
        (Some(rpm), _) => format!(
            "Transient at {rpm:.0} rpm, {} design, {} case{stopped}",
            r.design, r.case
        ),
        (_, Some([a, b])) => format!(
            "Run-up {a:.0} to {b:.0} rpm, {} design, {} case{stopped}",
            r.design, r.case
        ),
        _ => String::new(),
    }
}

/// Each disk's distance from its static position (um).
fn displacements<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, r: &TransientReport) -> Res {
    let h = &r.result.history;
    let against_speed = r.run_up_rpm.is_some();
    let xs: Vec<f64> = if against_speed {
        h.speed_rad_s.iter().map(|w| rad_s_to_rpm(*w)).collect()
    } else {
        h.t.clone()
    };
    let (x0, x1) = (xs[0], xs[xs.len() - 1].max(xs[0] + 1e-9));
    let series: Vec<(String, Vec<f64>)> = r
        .disk_static_m
        .iter()
        .enumerate()
        .filter_map(|(i, &(sx, sy))| {
            let x = h.series(Quantity::Disk(i), Axis::X)?;
            let y = h.series(Quantity::Disk(i), Axis::Y)?;
            let name = h
                .channels
                .iter()
                .find(|c| c.quantity == Quantity::Disk(i))?;
            let v = (0..h.len())
                .map(|k| ((x[k] - sx).powi(2) + (y[k] - sy).powi(2)).sqrt() * 1e6)
                .collect();
            Some((name.element.clone(), v))
        })
        .collect();
    let y1 = series
        .iter()
        .flat_map(|s| s.1.iter())
        .fold(0.0f64, |a, v| a.max(*v))
        .max(1e-9)
        * 1.1;
    let mut chart = ChartBuilder::on(area)
        .caption(transient_title(r), (FONT, 20))
        .margin(12)
        .margin_right(30)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, 0.0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(if against_speed {
            "shaft speed (rpm)"
        } else {
            "time (s)"
        })
        .y_desc("disk displacement from static (um)")
        .label_style((FONT, 13))
        .draw()
        .map_err(err)?;
    let colours = [RGBColor(31, 119, 180), RGBColor(255, 127, 14)];
    let stride = (h.len() / 4000).max(1);
    for (i, (name, v)) in series.iter().enumerate() {
        let c = colours[i % 2];
        let pts: Vec<(f64, f64)> = (0..h.len())
            .step_by(stride)
            .map(|k| (xs[k], v[k]))
            .collect();
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(1)))
            .map_err(err)?
            .label(format!("disk {name}"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], c.stroke_width(2)));
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft, 12)
}

/// The first disk's x spectrum over the second half of the run.
fn spectrum<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, r: &TransientReport) -> Res {
    let f_max = 500.0f64;
    let pts: Vec<(f64, f64)> = r
        .full_spectrum
        .iter()
        .filter(|l| l.freq_hz <= f_max)
        .map(|l| (l.freq_hz, l.amp))
        .collect();
    let a1 = pts.iter().fold(0.0f64, |a, p| a.max(p.1)).max(1e-9) * 1.1;
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .margin_right(30)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..f_max, 0.0..a1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("frequency (Hz), first disk x, second half of the run")
        .y_desc("amplitude (um)")
        .label_style((FONT, 13))
        .draw()
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(pts, BLACK.stroke_width(1)))
        .map_err(err)?;
    if let Some(vc) = r.varying_compliance_hz.filter(|v| *v < f_max) {
        chart
            .draw_series(LineSeries::new(
                vec![(vc, 0.0), (vc, a1)],
                RED.stroke_width(1),
            ))
            .map_err(err)?
            .label("ball passage N_b w_cage")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], RED));
        legend(&mut chart, SeriesLabelPosition::UpperRight, 12)?;
    }
    Ok(())
}

/// Orbits of the disks over the last 0.2 s, about their means.
fn orbit<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, r: &TransientReport) -> Res {
    let h = &r.result.history;
    let k0 = h.len().saturating_sub((0.2 / r.dt_s) as usize);
    let colours = [RGBColor(31, 119, 180), RGBColor(255, 127, 14)];
    let mut curves = Vec::new();
    let mut lim = 1e-9f64;
    for i in 0..r.disk_static_m.len() {
        let (Some(x), Some(y)) = (
            h.series(Quantity::Disk(i), Axis::X),
            h.series(Quantity::Disk(i), Axis::Y),
        ) else {
            continue;
        };
        let (x, y) = (&x[k0..], &y[k0..]);
        let (mx, my) = (
            x.iter().sum::<f64>() / x.len() as f64,
            y.iter().sum::<f64>() / y.len() as f64,
        );
        let pts: Vec<(f64, f64)> = x
            .iter()
            .zip(y)
            .map(|(a, b)| ((a - mx) * 1e6, (b - my) * 1e6))
            .collect();
        lim = pts.iter().fold(lim, |m, p| m.max(p.0.abs()).max(p.1.abs()));
        curves.push(pts);
    }
    let lim = lim * 1.1;
    let mut chart = ChartBuilder::on(area)
        .caption("disk orbits, last 0.2 s", (FONT, 14))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(-lim..lim, -lim..lim)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("x (um)")
        .y_desc("y (um)")
        .label_style((FONT, 11))
        .draw()
        .map_err(err)?;
    for (i, pts) in curves.into_iter().enumerate() {
        let c = colours[i % 2];
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(1)))
            .map_err(err)?;
    }
    Ok(())
}

/// Damper forces on the supports (the paper's Fig. 7), or the bearing contact forces without dampers.
fn forces<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, r: &TransientReport) -> Res {
    let h = &r.result.history;
    let dampers = h
        .channels
        .iter()
        .any(|c| matches!(c.quantity, Quantity::Damper(_)));
    let chans: Vec<usize> = h
        .channels
        .iter()
        .enumerate()
        .filter(|(_, c)| {
            c.axis == Axis::X
                && if dampers {
                    matches!(c.quantity, Quantity::Damper(_))
                } else {
                    matches!(c.quantity, Quantity::Contact(_))
                }
        })
        .map(|(i, _)| i)
        .collect();
    let lim = chans
        .iter()
        .flat_map(|&c| h.values[c].iter())
        .fold(1e-12f64, |m, v| m.max(v.abs()))
        * 1.1;
    let (t0, t1) = (h.t[0], h.t[h.len() - 1].max(h.t[0] + 1e-9));
    let title = if dampers {
        "damper forces on the supports, x"
    } else {
        "bearing contact forces, x"
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 14))
        .margin(8)
        .margin_right(20)
        .x_label_area_size(30)
        .y_label_area_size(55)
        .build_cartesian_2d(t0..t1, -lim..lim)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("force (N)")
        .label_style((FONT, 11))
        .draw()
        .map_err(err)?;
    let colours = [RGBColor(44, 160, 44), RGBColor(148, 103, 189)];
    let stride = (h.len() / 3000).max(1);
    for (i, &c) in chans.iter().enumerate() {
        let col = colours[i % 2];
        let pts: Vec<(f64, f64)> = (0..h.len())
            .step_by(stride)
            .map(|k| (h.t[k], h.values[c][k]))
            .collect();
        chart
            .draw_series(LineSeries::new(pts, col.stroke_width(1)))
            .map_err(err)?
            .label(h.channels[c].element.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], col.stroke_width(2)));
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight, 11)
}

/// Waterfall of a run-up: the study's spectrogram of the first disk's x
/// against speed and frequency, with the 1x line.
pub fn waterfall<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, r: &TransientReport) -> Res {
    let Some(sg) = &r.spectrogram else {
        return Ok(());
    };
    let cells = &sg.cells;
    if cells.is_empty() {
        return Ok(());
    }
    let f_max = 150.0f64;
    let top = cells.iter().fold(1e-12f64, |m, c| m.max(c.2));
    let (r0, r1) = cells
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, c| {
            (a.0.min(c.0), a.1.max(c.0))
        });
    let dr = ((r1 - r0) / sg.columns as f64).max(1.0);
    let df = sg.df_hz;
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!(
                "Run-up waterfall, {} design, first disk x (colour: amplitude, log)",
                r.design
            ),
            (FONT, 18),
        )
        .margin(12)
        .margin_right(30)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(r0 - dr / 2.0..r1 + dr / 2.0, 0.0..f_max)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("shaft speed (rpm)")
        .y_desc("frequency (Hz)")
        .label_style((FONT, 13))
        .draw()
        .map_err(err)?;
    chart
        .draw_series(cells.iter().map(|&(rpm, f, a)| {
            // three decades of amplitude from white to dark red
            let level = ((a / top).log10() / 3.0 + 1.0).clamp(0.0, 1.0);
            let c = RGBColor(
                255,
                (255.0 * (1.0 - level)) as u8,
                (255.0 * (1.0 - level).powi(2)) as u8,
            );
            Rectangle::new(
                [
                    (rpm - dr / 2.0, f - df / 2.0),
                    (rpm + dr / 2.0, f + df / 2.0),
                ],
                c.filled(),
            )
        }))
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            vec![(r0, r0 / 60.0), (r1, r1 / 60.0)],
            BLACK.stroke_width(1),
        ))
        .map_err(err)?
        .label("1x")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], BLACK));
    legend(&mut chart, SeriesLabelPosition::UpperLeft, 12)
}
