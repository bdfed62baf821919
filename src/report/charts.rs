//! Charts (plotters): SVG for the report, PNG beside it. The font is
//! embedded (DejaVu Sans), so no system font library is needed.

use crate::damper::Impedance;
use crate::files::Batch;
use crate::report::glyphs::Glyphs;
use crate::study::{Axis, DesignKind, DesignResult, Quantity, Study, TransientReport, Whirl};
use crate::units::{m_to_mm, m_to_um, rad_s_to_hz, rad_s_to_rpm};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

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
        DesignKind::OptimisedRunUp => RGBColor(148, 103, 189),
        DesignKind::Robust => RGBColor(44, 160, 44),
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
    /// The damped supports' orbits against the air-gap limit.
    SupportOrbits(&'a Study),
    /// The run-up peak against the rate of the run-up.
    RunUpRates(&'a Study),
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
            Chart::SupportOrbits(study) => support_orbits(root, study),
            Chart::RunUpRates(study) => run_up_rates(root, study),
        }
    }
}

/// Which chart files a command writes (`--charts`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Formats {
    /// SVG files (the page inlines them).
    Svg,
    /// PNG files (the page links them).
    Png,
    /// Both.
    Both,
    /// No charts.
    None,
}

impl Formats {
    /// Whether SVG is drawn.
    pub fn svg(self) -> bool {
        matches!(self, Formats::Svg | Formats::Both)
    }
    /// Whether PNG is drawn.
    pub fn png(self) -> bool {
        matches!(self, Formats::Png | Formats::Both)
    }
}

/// Draw a chart in the formats asked for, as `stem.svg` and `stem.png`
/// staged in `batch`; returns the SVG text, if drawn.
pub fn render(
    chart: &Chart,
    size: (u32, u32),
    formats: Formats,
    batch: &Batch,
    stem: &str,
) -> Result<Option<String>, String> {
    fonts();
    let svg = if formats.svg() {
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
            root.fill(&WHITE).map_err(err)?;
            chart.draw(&root)?;
            root.present().map_err(err)?;
        }
        batch
            .put(&format!("{stem}.svg"), svg.as_bytes())
            .map_err(err)?;
        Some(svg)
    } else {
        None
    };
    if formats.png() {
        batch
            .put_with(&format!("{stem}.png"), |tmp| {
                let root = Glyphs(BitMapBackend::new(tmp, size)).into_drawing_area();
                let io = std::io::Error::other;
                root.fill(&WHITE).map_err(|e| io(err(e)))?;
                chart.draw(&root).map_err(io)?;
                root.present().map_err(|e| io(err(e)))
            })
            .map_err(err)?;
    }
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

/// Axis tick text: integers without a decimal point, others with the
/// digits they need, very large or small values in exponent form.
pub fn tick(v: &f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        return format!("{v:.0e}");
    }
    if (v - v.round()).abs() <= 1e-9 * a.max(1.0) {
        return format!("{:.0}", v.round());
    }
    let s = format!("{v:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The colours of the disks and the elements named after them, the same
/// in every panel of a chart.
const ELEMENT_COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
];

/// The colour of element `name` among `names` (disks first, in model
/// order): an element named after a disk shares its colour.
fn element_colour(names: &[String], name: &str) -> RGBColor {
    let i = names.iter().position(|n| n == name).unwrap_or(names.len());
    ELEMENT_COLOURS[i % ELEMENT_COLOURS.len()]
}

/// The line style of a design in the response charts: the baseline wide
/// and light under the others, so that a design drawn over it leaves it
/// visible.
fn design_style(kind: DesignKind, disk: usize) -> ShapeStyle {
    let c = design_colour(kind);
    let (alpha, width) = match kind {
        DesignKind::Baseline => (0.45, 5),
        DesignKind::Hand => (1.0, 2),
        DesignKind::Optimised | DesignKind::OptimisedRunUp | DesignKind::Robust => (1.0, 1),
    };
    if disk == 0 {
        c.mix(alpha).stroke_width(width)
    } else {
        c.mix(alpha * 0.7).stroke_width(width.div_ceil(2))
    }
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
    let one_x_top = x_max / 60.0;
    // the branches that reach below the 1x line's top, and that line
    let shown: Vec<_> = c
        .branches
        .iter()
        .filter(|b| {
            b.frequency_rad_s
                .iter()
                .any(|w| rad_s_to_hz(*w) < one_x_top)
        })
        .collect();
    let y_max = shown
        .iter()
        .flat_map(|b| b.frequency_rad_s.iter())
        .map(|w| rad_s_to_hz(*w))
        .filter(|f| *f < 2.0 * one_x_top)
        .fold(one_x_top, f64::max)
        * 1.08;
    let hidden = c.branches.len() - shown.len();
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!("Campbell diagram, {} design (linear)", d.kind),
            (FONT, 22),
        )
        .margin(12)
        .margin_right(30)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x_max, 0.0..y_max)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(if hidden > 0 {
            format!("shaft speed (rpm); {hidden} branches above the 1x line not drawn")
        } else {
            "shaft speed (rpm)".to_string()
        })
        .y_desc("natural frequency (Hz)")
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .label_style((FONT, 14))
        .draw()
        .map_err(err)?;
    band_rect(&mut chart, band_rpm, (0.0, y_max), true)?;
    campbell_branches(&mut chart, &shown, &rpm)?;
    chart
        .draw_series(LineSeries::new(
            vec![(0.0, 0.0), (x_max, one_x_top)],
            BLACK.stroke_width(1),
        ))
        .map_err(err)?
        .label("1x (synchronous)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], BLACK));
    campbell_criticals(&mut chart, d, x_max, y_max)?;
    legend(&mut chart, SeriesLabelPosition::UpperLeft, 13)?;
    Ok(())
}

type Cart =
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>;

/// The branches, split into runs of one whirl: forward wide and solid,
/// backward dashed on top, so that coincident branches both show.
fn campbell_branches<DB: DrawingBackend>(
    chart: &mut ChartContext<DB, Cart>,
    shown: &[&crate::study::Branch],
    rpm: &[f64],
) -> Res {
    let fw = RGBColor(31, 119, 180);
    let bw = RGBColor(255, 127, 14);
    let (mut fw_labelled, mut bw_labelled) = (false, false);
    for pass in [Whirl::Forward, Whirl::Backward] {
        for b in shown {
            let mut start = 0;
            while start < rpm.len() {
                let w = b.whirl[start];
                let mut end = start;
                while end + 1 < rpm.len() && b.whirl[end + 1] == w {
                    end += 1;
                }
                let backward = w == Whirl::Backward;
                if backward == (pass == Whirl::Backward) {
                    let pts: Vec<(f64, f64)> = (start..=(end + 1).min(rpm.len() - 1))
                        .map(|k| (rpm[k], rad_s_to_hz(b.frequency_rad_s[k])))
                        .collect();
                    if backward {
                        let s = chart
                            .draw_series(DashedLineSeries::new(pts, 7, 5, bw.stroke_width(2)))
                            .map_err(err)?;
                        if !bw_labelled {
                            s.label("backward whirl (dashed)").legend(move |(x, y)| {
                                PathElement::new(vec![(x, y), (x + 14, y)], bw.stroke_width(2))
                            });
                            bw_labelled = true;
                        }
                    } else {
                        let s = chart
                            .draw_series(LineSeries::new(pts, fw.mix(0.8).stroke_width(4)))
                            .map_err(err)?;
                        if !fw_labelled {
                            s.label("forward whirl").legend(move |(x, y)| {
                                PathElement::new(vec![(x, y), (x + 14, y)], fw.stroke_width(4))
                            });
                            fw_labelled = true;
                        }
                    }
                }
                start = end + 1;
            }
        }
    }
    Ok(())
}

/// The critical speeds: forward as filled dots, backward as rings, each
/// labelled with its speed; labels of close crossings stacked apart.
fn campbell_criticals<DB: DrawingBackend>(
    chart: &mut ChartContext<DB, Cart>,
    d: &DesignResult,
    x_max: f64,
    y_max: f64,
) -> Res {
    let mut last_y = f64::NEG_INFINITY;
    for cs in &d.critical_speeds {
        let (x, y) = (cs.speed_rpm(), cs.speed_rpm() / 60.0);
        let backward = cs.whirl == Whirl::Backward;
        if backward {
            chart
                .draw_series(std::iter::once(Circle::new((x, y), 6, RED.stroke_width(2))))
                .map_err(err)?;
        } else {
            chart
                .draw_series(std::iter::once(Circle::new((x, y), 4, RED.filled())))
                .map_err(err)?;
        }
        let label = format!(
            "{:.0} rpm {}",
            cs.speed_rpm(),
            if backward { "B" } else { "F" }
        );
        // below the line and to the right, pushed down under the previous label
        let ly = (y - 0.035 * y_max).min(last_y - 0.045 * y_max);
        let ly = if ly.is_finite() {
            ly
        } else {
            y - 0.035 * y_max
        };
        last_y = ly;
        chart
            .draw_series(std::iter::once(Text::new(
                label,
                (x + 0.012 * x_max, ly),
                (FONT, 13),
            )))
            .map_err(err)?;
    }
    Ok(())
}

/// The name of disk `i` of the study.
fn disk_name(study: &Study, i: usize) -> &str {
    study.problem.disks.get(i).map_or("", |d| d.name.as_str())
}

fn response_lines<DB: DrawingBackend, Y: Ranged<ValueType = f64>>(
    chart: &mut ChartContext<DB, Cartesian2d<plotters::coord::types::RangedCoordf64, Y>>,
    study: &Study,
    rpm: &[f64],
    f: &dyn Fn(&DesignResult, usize, usize) -> f64,
) -> Res {
    for d in &study.designs {
        for (i, &p) in study.disk_points.iter().enumerate() {
            let pts: Vec<(f64, f64)> = (0..rpm.len()).map(|k| (rpm[k], f(d, k, p))).collect();
            let style = design_style(d.kind, i);
            let label = format!("{}, disk {}", d.kind, disk_name(study, i));
            let s = if i == 0 {
                chart.draw_series(LineSeries::new(pts, style))
            } else {
                chart.draw_series(DashedLineSeries::new(pts, 6, 4, style))
            }
            .map_err(err)?;
            s.label(label)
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

/// The band peaks of each design, labelled with the design's name and
/// value, the labels stacked in one column so that none overlaps another.
fn peak_labels<DB: DrawingBackend>(
    chart: &mut ChartContext<DB, Cart>,
    study: &Study,
    case: usize,
    (x0, x1): (f64, f64),
    y_max: f64,
) -> Res {
    let mut peaks: Vec<(DesignKind, f64, f64)> = study
        .designs
        .iter()
        .map(|d| {
            let pk = d.peaks[case].band_peak;
            (
                d.kind,
                rad_s_to_rpm(pk.speed_rad_s),
                m_to_um(pk.amplitude_m),
            )
        })
        .collect();
    peaks.sort_by(|a, b| b.2.total_cmp(&a.2));
    let span = x1 - x0;
    let right = peaks.iter().map(|p| p.1).fold(x0, f64::max);
    let left_side = right + 0.35 * span > x1;
    let column = if left_side {
        peaks.iter().map(|p| p.1).fold(x1, f64::min) - 0.03 * span
    } else {
        right + 0.03 * span
    };
    let anchor = if left_side { HPos::Right } else { HPos::Left };
    let mut prev = f64::INFINITY;
    for (kind, x, y) in peaks {
        let ly = y.min(prev - 0.065 * y_max);
        prev = ly;
        let c = design_colour(kind);
        chart
            .draw_series(std::iter::once(Circle::new((x, y), 4, c.filled())))
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                vec![(x, y), (column, ly)],
                c.stroke_width(1),
            ))
            .map_err(err)?;
        let style = TextStyle::from((FONT, 13).into_font())
            .color(&c)
            .pos(Pos::new(anchor, VPos::Center));
        chart
            .draw_series(std::iter::once(Text::new(
                format!("{kind}: {y:.1} um at {x:.0} rpm"),
                (column, ly),
                style,
            )))
            .map_err(err)?;
    }
    Ok(())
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
                .flat_map(move |&p| (0..nk).map(move |k| m_to_um(d.sweep.major_m(case, k, p))))
        })
        .collect();
    let y_max = all.iter().fold(0.0f64, |a, v| a.max(*v)) * 1.15;
    let y_min = all.iter().fold(f64::INFINITY, |a, v| a.min(*v)).max(1e-6);
    let name = &study.problem.cases[case].name;
    let caption = format!("Unbalance response, {name} case (linear steady state, nominal)");
    let builder = |area| {
        let mut b = ChartBuilder::on(area);
        b.caption(&caption, (FONT, 20))
            .margin(12)
            .margin_right(30)
            .x_label_area_size(35)
            .y_label_area_size(70);
        b
    };
    if log {
        let mut chart = builder(top)
            .build_cartesian_2d(x0..x1, (y_min..y_max).log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .y_desc("disk orbit major semi-axis (um)")
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .label_style((FONT, 14))
            .draw()
            .map_err(err)?;
        band_rect(&mut chart, band, (y_min, y_max), false)?;
        response_lines(&mut chart, study, &rpm, &|d, k, p| {
            m_to_um(d.sweep.major_m(case, k, p)).max(y_min)
        })?;
        legend(&mut chart, SeriesLabelPosition::UpperRight, 12)?;
    } else {
        let mut chart = builder(top)
            .build_cartesian_2d(x0..x1, 0.0..y_max)
            .map_err(err)?;
        chart
            .configure_mesh()
            .y_desc("disk orbit major semi-axis (um)")
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .label_style((FONT, 14))
            .draw()
            .map_err(err)?;
        band_rect(&mut chart, band, (0.0, y_max), true)?;
        response_lines(&mut chart, study, &rpm, &|d, k, p| {
            m_to_um(d.sweep.major_m(case, k, p))
        })?;
        peak_labels(&mut chart, study, case, (x0, x1), y_max)?;
        legend(&mut chart, SeriesLabelPosition::UpperRight, 12)?;
    }
    Ok(())
}

/// The phase of each disk's x motion against speed, as lines broken where
/// the phase wraps at +-180 deg.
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
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .label_style((FONT, 14))
        .draw()
        .map_err(err)?;
    for d in &study.designs {
        for (i, &p) in study.disk_points.iter().enumerate() {
            let style = design_style(d.kind, i);
            let ph: Vec<f64> = (0..rpm.len())
                .map(|k| d.sweep.amplitudes[case][k][p].0.arg().to_degrees())
                .collect();
            let mut start = 0;
            for k in 1..=rpm.len() {
                if k == rpm.len() || (ph[k] - ph[k - 1]).abs() > 180.0 {
                    let pts: Vec<(f64, f64)> = (start..k).map(|j| (rpm[j], ph[j])).collect();
                    if i == 0 {
                        chart.draw_series(LineSeries::new(pts, style))
                    } else {
                        chart.draw_series(DashedLineSeries::new(pts, 6, 4, style))
                    }
                    .map_err(err)?;
                    start = k;
                }
            }
        }
    }
    Ok(())
}

/// Each damped support's orbit against speed, the largest over the cases,
/// per design, with the air-gap limit eta G of each design's damper.
pub fn support_orbits<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, study: &Study) -> Res {
    let mut supports: Vec<&str> = Vec::new();
    for c in &study.support_orbits {
        if !supports.contains(&c.support.as_str()) {
            supports.push(&c.support);
        }
    }
    let rpm = sweep_rpm(study);
    let (x0, x1) = (rpm[0], *rpm.last().unwrap_or(&1.0));
    let band = (
        rad_s_to_rpm(study.problem.band_rad_s.0),
        rad_s_to_rpm(study.problem.band_rad_s.1),
    );
    let areas = root.split_evenly((1, supports.len().max(1)));
    for (s, area) in supports.iter().zip(areas.iter()) {
        let curves: Vec<_> = study
            .support_orbits
            .iter()
            .filter(|c| c.support == *s)
            .collect();
        let y_max = curves
            .iter()
            .flat_map(|c| c.major_m.iter().copied().chain(c.limit_m))
            .fold(0.0f64, f64::max)
            * 1e6
            * 1.12;
        let mut chart = ChartBuilder::on(area)
            .caption(format!("support {s}"), (FONT, 17))
            .margin(10)
            .margin_right(20)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, 0.0..y_max.max(1e-3))
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("shaft speed (rpm)")
            .y_desc("support orbit major semi-axis (um)")
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .label_style((FONT, 12))
            .draw()
            .map_err(err)?;
        band_rect(&mut chart, band, (0.0, y_max), true)?;
        for c in &curves {
            let style = design_style(c.design, 0);
            let pts: Vec<(f64, f64)> = rpm
                .iter()
                .zip(&c.major_m)
                .map(|(x, m)| (*x, m_to_um(*m)))
                .collect();
            chart
                .draw_series(LineSeries::new(pts, style))
                .map_err(err)?
                .label(c.design.to_string())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], style));
            if let Some(l) = c.limit_m {
                let col = design_colour(c.design);
                chart
                    .draw_series(DashedLineSeries::new(
                        vec![(x0, m_to_um(l)), (x1, m_to_um(l))],
                        9,
                        5,
                        col.stroke_width(2),
                    ))
                    .map_err(err)?
                    .label(format!("{} limit eta G = {:.0} um", c.design, m_to_um(l)))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 6, y)], col.stroke_width(2))
                    });
            }
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight, 11)?;
    }
    Ok(())
}

/// Each design's run-up peak against the rate (log scale), beside its
/// steady band peak: the peak grows toward the steady one as the run-up
/// slows.
pub fn run_up_rates<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, study: &Study) -> Res {
    let Some(r) = &study.run_up else {
        return Ok(());
    };
    let pts: Vec<(f64, f64)> = r
        .rates
        .iter()
        .flat_map(|c| c.points.iter().map(|&(a, m)| (rad_s_to_rpm(a), m_to_um(m))))
        .collect();
    if pts.is_empty() {
        return Ok(());
    }
    let (x0, x1) = pts
        .iter()
        .fold((f64::INFINITY, 0.0f64), |a, p| (a.0.min(p.0), a.1.max(p.0)));
    let y1 = pts.iter().fold(0.0f64, |a, p| a.max(p.1)) * 1.15;
    let mut chart = ChartBuilder::on(root)
        .caption(
            "Run-up peak against the rate (nonlinear, reduced model)",
            (FONT, 20),
        )
        .margin(12)
        .margin_right(30)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d((0.9 * x0..1.1 * x1).log_scale(), 0.0..y1.max(1e-3))
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("run-up rate (rpm/s)")
        .y_desc("largest disk excursion during the run-up (um)")
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .label_style((FONT, 12))
        .draw()
        .map_err(err)?;
    for c in &r.rates {
        let style = design_style(c.kind, 0);
        let line: Vec<(f64, f64)> = c
            .points
            .iter()
            .map(|&(a, m)| (rad_s_to_rpm(a), m_to_um(m)))
            .collect();
        chart
            .draw_series(LineSeries::new(line.clone(), style))
            .map_err(err)?
            .label(c.kind.to_string())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], style));
        let col = design_colour(c.kind);
        chart
            .draw_series(line.iter().map(|&p| Circle::new(p, 3, col.filled())))
            .map_err(err)?;
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight, 11)?;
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
    let mut first = true;
    for (cs, area) in crit.iter().zip(areas.iter()) {
        let m = &cs.shape;
        let defl = &m.x_deflection;
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!(
                    "{:.0} rpm, {} whirl ({:.1} Hz, branch {})",
                    cs.speed_rpm(),
                    cs.whirl.as_str(),
                    rad_s_to_hz(m.frequency_rad_s),
                    cs.mode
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
            .y_desc("x, real part (normalised)")
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .label_style((FONT, 11))
            .draw()
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                z.iter().zip(defl).map(|(a, b)| (*a, *b)),
                BLUE.stroke_width(2),
            ))
            .map_err(err)?
            .label("shaft")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 12, y)], BLUE.stroke_width(2)));
        let grey = RGBColor(120, 120, 120);
        chart
            .draw_series(model.disks.iter().map(|d| {
                let x = z[d.node];
                Rectangle::new(
                    [
                        (x - 3.0, defl[d.node] - 0.15),
                        (x + 3.0, defl[d.node] + 0.15),
                    ],
                    grey.filled(),
                )
            }))
            .map_err(err)?
            .label("disk")
            .legend(move |(x, y)| Rectangle::new([(x + 3, y - 5), (x + 9, y + 5)], grey.filled()));
        chart
            .draw_series(
                model
                    .bearings
                    .iter()
                    .map(|b| TriangleMarker::new((z[b.node], -1.2), 8, RED.filled())),
            )
            .map_err(err)?
            .label("bearing")
            .legend(|(x, y)| TriangleMarker::new((x + 6, y), 6, RED.filled()));
        let support_colour = RED.mix(0.6);
        chart
            .draw_series(model.bearings.iter().filter_map(|b| {
                b.support
                    .map(|j| Circle::new((z[b.node], m.support[j]), 4, support_colour.filled()))
            }))
            .map_err(err)?
            .label("support mass (its x)")
            .legend(move |(x, y)| Circle::new((x + 6, y), 4, support_colour.filled()));
        if first {
            legend(&mut chart, SeriesLabelPosition::LowerRight, 10)?;
            first = false;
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
            // the nominal c_eq is drawn to scale unless it is far above the curve
            let nominal_fits = p.c_nominal_ns_per_m <= 2.0 * hi;
            let (lo, hi) = if k == 2 {
                let top = if nominal_fits {
                    hi.max(p.c_nominal_ns_per_m)
                } else {
                    hi
                };
                (0.0, top * 1.15)
            } else {
                (
                    lo - 0.05 * (hi - lo).abs() - 1e-9,
                    hi + 0.05 * (hi - lo).abs() + 1e-9,
                )
            };
            let mut chart = ChartBuilder::on(part)
                .caption(
                    if k == 0 {
                        format!("damper {} ({} design)", d.site.name, design.kind)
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
                .x_label_formatter(&tick)
                .y_label_formatter(&tick)
                .label_style((FONT, 11))
                .draw()
                .map_err(err)?;
            band_rect(&mut chart, band, (lo, hi), k == 0)?;
            chart
                .draw_series(LineSeries::new(
                    ws.iter().zip(ys.iter()).map(|(a, b)| (*a, *b)),
                    design_colour(design.kind).stroke_width(2),
                ))
                .map_err(err)?;
            for (w, c, name) in [
                (p.w_z_rad_s, GREEN, "zero w_z"),
                (p.w_rl_rad_s, MAGENTA, "pole w_RL"),
            ] {
                let s = chart
                    .draw_series(LineSeries::new(vec![(w, lo), (w, hi)], c.stroke_width(1)))
                    .map_err(err)?;
                if k == 0 {
                    s.label(format!("{name} = {w:.0} rad/s"))
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 12, y)], c.stroke_width(2))
                        });
                }
            }
            if k == 2 {
                damper_c_eq_lines(
                    &mut chart,
                    study,
                    d,
                    p.c_nominal_ns_per_m,
                    nominal_fits,
                    (w0, w1),
                    hi,
                )?;
            }
            if k != 1 {
                legend(&mut chart, SeriesLabelPosition::UpperRight, 10)?;
            }
        }
    }
    Ok(())
}

type LogCart = Cartesian2d<
    plotters::coord::combinators::LogCoord<f64>,
    plotters::coord::types::RangedCoordf64,
>;

/// On the c_eq panel: the paper's nominal k_m/w_RL and the support's own
/// viscous damping, as dashed lines across (or named in the legend when
/// off the scale).
fn damper_c_eq_lines<DB: DrawingBackend>(
    chart: &mut ChartContext<DB, LogCart>,
    study: &Study,
    d: &crate::damper::FittedDamper,
    nominal: f64,
    nominal_fits: bool,
    (w0, w1): (f64, f64),
    hi: f64,
) -> Res {
    let c_s = study.problem.supports[d.site.support].damping_ns_per_m;
    for (value, colour, name) in [
        (nominal, BLACK, "nominal c = k_m/w_RL"),
        (c_s, RGBColor(90, 90, 90), "support's own damping c_s"),
    ] {
        let fits = value <= hi && (value != nominal || nominal_fits);
        let y = if fits { value } else { hi * 0.97 };
        let label = if fits {
            format!("{name} = {value:.2} N s/m")
        } else {
            format!("{name} = {value:.2} N s/m (off the scale)")
        };
        chart
            .draw_series(DashedLineSeries::new(
                vec![(w0, y), (w1, y)],
                6,
                4,
                colour.stroke_width(if fits { 1 } else { 0 }),
            ))
            .map_err(err)?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 12, y)], colour.stroke_width(1))
            });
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
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .label_style((FONT, 14))
        .draw()
        .map_err(err)?;
    for (name, f, colour) in fronts {
        let folds: Vec<f64> = o
            .folds
            .iter()
            .filter(|r| std::ptr::eq(f, front_of(o, r.front)))
            .map(|r| r.fold.budget_w())
            .collect();
        for (i, seg) in segments(f, &folds).into_iter().enumerate() {
            let series = chart
                .draw_series(LineSeries::new(seg, colour.stroke_width(2)))
                .map_err(err)?;
            if i == 0 {
                series.label(name).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 14, y)], colour.stroke_width(2))
                });
            }
        }
        chart
            .draw_series(
                pts(f)
                    .into_iter()
                    .map(|xy| Circle::new(xy, 4, colour.filled())),
            )
            .map_err(err)?;
    }
    fold_marks(&mut chart, o)?;
    let grey = design_colour(DesignKind::Baseline);
    chart
        .draw_series(DashedLineSeries::new(
            vec![(x0 * 0.7, baseline), (x1 * 1.4, baseline)],
            10,
            6,
            grey.stroke_width(2),
        ))
        .map_err(err)?
        .label(format!("baseline (no damper), {baseline:.1} um"))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], grey.stroke_width(2)));
    pareto_marks(&mut chart, study, o, x0 * 0.7)?;
    if let Some(j) = o.hand_objective_m {
        let hand = design_colour(DesignKind::Hand);
        let feasible = study.findings.hand.as_ref().is_none_or(|h| h.feasible);
        chart
            .draw_series(std::iter::once(Cross::new(
                (o.spec.power_budget_w, j * 1e6),
                8,
                hand.stroke_width(3),
            )))
            .map_err(err)?
            .label(if feasible {
                "hand design"
            } else {
                "hand design (violates the spec)"
            })
            .legend(move |(x, y)| Cross::new((x + 7, y), 5, hand.stroke_width(2)));
    }
    legend(&mut chart, SeriesLabelPosition::LowerLeft, 13)?;
    Ok(())
}

/// The front `which` of `o`.
fn front_of(
    o: &crate::study::Optimisation,
    which: crate::study::Front,
) -> &Vec<crate::study::ParetoPoint> {
    match which {
        crate::study::Front::Rules => &o.pareto,
        crate::study::Front::Free => &o.pareto_without_rules,
    }
}

/// The feasible points of a front (power, um) in runs that no fold
/// crosses: a line between two branches would show designs that do not
/// exist.
fn segments(f: &[crate::study::ParetoPoint], folds: &[f64]) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    let mut last: Option<f64> = None;
    for p in f.iter().filter(|p| p.optimum.feasible) {
        let b = p.power_budget_w;
        let jumped = last.is_some_and(|l| folds.iter().any(|&w| w > l && w <= b * (1.0 + 1e-12)));
        if jumped {
            out.push(Vec::new());
        }
        if let Some(seg) = out.last_mut() {
            seg.push((p.optimum.power_w, m_to_um(p.optimum.objective_m)));
        }
        last = Some(b);
    }
    out.retain(|s| !s.is_empty());
    out
}

/// Each fold: a dotted vertical at its budget between the objectives of
/// the two branches there.
fn fold_marks<DB: DrawingBackend>(
    chart: &mut ChartContext<DB, LogXCart>,
    o: &crate::study::Optimisation,
) -> Res {
    for (i, r) in o.folds.iter().enumerate() {
        let w = r.fold.budget_w();
        let (a, b) = (
            m_to_um(r.fold.from.objective_m),
            m_to_um(r.fold.to.objective_m),
        );
        let series = chart
            .draw_series(DashedLineSeries::new(
                vec![(w, a), (w, b)],
                4,
                4,
                BLACK.stroke_width(2),
            ))
            .map_err(err)?;
        if i == 0 {
            series
                .label("fold: the optimum jumps between branches")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 14, y)], BLACK.stroke_width(2))
                });
        }
    }
    Ok(())
}

type LogXCart = Cartesian2d<
    plotters::coord::combinators::LogCoord<f64>,
    plotters::coord::types::RangedCoordf64,
>;

/// On the Pareto chart: budgets without a feasible design (at the
/// bottom, at their budget), points with a variable on a bound, and the
/// optimum at the problem's budget.
fn pareto_marks<DB: DrawingBackend>(
    chart: &mut ChartContext<DB, LogXCart>,
    study: &Study,
    o: &crate::study::Optimisation,
    x_left: f64,
) -> Res {
    let f = &study.findings;
    let infeasible: Vec<(f64, f64)> = o
        .pareto
        .iter()
        .chain(&o.pareto_without_rules)
        .filter(|p| !p.optimum.feasible && p.power_budget_w >= x_left)
        .map(|p| (p.power_budget_w, 0.0))
        .collect();
    if !infeasible.is_empty() {
        chart
            .draw_series(
                infeasible
                    .into_iter()
                    .map(|xy| TriangleMarker::new(xy, 6, BLACK.filled())),
            )
            .map_err(err)?
            .label("budget with no feasible design")
            .legend(|(x, y)| TriangleMarker::new((x + 7, y), 5, BLACK.filled()));
    }
    let bounded: Vec<(f64, f64)> = [
        (&o.pareto, &f.pareto_on_bounds),
        (&o.pareto_without_rules, &f.pareto_free_on_bounds),
    ]
    .into_iter()
    .flat_map(|(front, bounds)| {
        front
            .iter()
            .zip(bounds.iter())
            .filter(|(p, b)| p.optimum.feasible && !b.is_empty())
            .map(|(p, _)| (p.optimum.power_w, m_to_um(p.optimum.objective_m)))
    })
    .collect();
    if !bounded.is_empty() {
        chart
            .draw_series(
                bounded
                    .into_iter()
                    .map(|xy| Circle::new(xy, 8, BLACK.stroke_width(1))),
            )
            .map_err(err)?
            .label("a variable on its bound (table below)")
            .legend(|(x, y)| Circle::new((x + 7, y), 6, BLACK.stroke_width(1)));
    }
    if o.optimum.feasible {
        let c = design_colour(DesignKind::Optimised);
        chart
            .draw_series(std::iter::once(Circle::new(
                (o.optimum.power_w, m_to_um(o.optimum.objective_m)),
                11,
                c.stroke_width(3),
            )))
            .map_err(err)?
            .label("the optimum at the problem's budget")
            .legend(move |(x, y)| Circle::new((x + 7, y), 6, c.stroke_width(2)));
    }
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
    // headroom for the legend above the largest excursion
    let y1 = series
        .iter()
        .flat_map(|s| s.1.iter())
        .fold(0.0f64, |a, v| a.max(*v))
        .max(1e-9)
        * 1.4;
    let names = disk_names(r);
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
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .label_style((FONT, 13))
        .draw()
        .map_err(err)?;
    let stride = (h.len() / 4000).max(1);
    for (name, v) in &series {
        let c = element_colour(&names, name);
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
    legend(&mut chart, SeriesLabelPosition::UpperRight, 12)
}

/// The disks' names in model order: the colours of every panel follow them.
fn disk_names(r: &TransientReport) -> Vec<String> {
    let h = &r.result.history;
    (0..r.disk_static_m.len())
        .filter_map(|i| {
            h.channels
                .iter()
                .find(|c| c.quantity == Quantity::Disk(i))
                .map(|c| c.element.clone())
        })
        .collect()
}

/// The speed range (rpm) of history instants `k0..`, as text.
fn rpm_range(r: &TransientReport, k0: usize) -> String {
    let h = &r.result.history;
    let (a, b) = (
        rad_s_to_rpm(h.speed_rad_s[k0.min(h.len() - 1)]),
        rad_s_to_rpm(h.speed_rad_s[h.len() - 1]),
    );
    if (a - b).abs() < 0.5 {
        format!("{b:.0} rpm")
    } else {
        format!("{a:.0}-{b:.0} rpm")
    }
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
        .x_desc(format!(
            "frequency (Hz): first disk x, second half of the run ({})",
            rpm_range(r, r.result.history.len() / 2)
        ))
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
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
    let names = disk_names(r);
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
        .caption(
            format!(
                "disk orbits about their means, last 0.2 s ({})",
                rpm_range(r, k0)
            ),
            (FONT, 13),
        )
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
        let c = element_colour(&names, names.get(i).map_or("", String::as_str));
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(1)))
            .map_err(err)?;
    }
    Ok(())
}

/// The magnitude of the damper forces on the supports (the paper's
/// Fig. 7), or of the bearing contact forces without dampers, each
/// element in the colour of the disk it is named after.
fn forces<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, r: &TransientReport) -> Res {
    let h = &r.result.history;
    let dampers = h
        .channels
        .iter()
        .any(|c| matches!(c.quantity, Quantity::Damper(_)));
    let kind = |q: Quantity| {
        if dampers {
            matches!(q, Quantity::Damper(_))
        } else {
            matches!(q, Quantity::Contact(_))
        }
    };
    // (element, x channel, y channel)
    let pairs: Vec<(String, usize, usize)> = h
        .channels
        .iter()
        .enumerate()
        .filter(|(_, c)| c.axis == Axis::X && kind(c.quantity))
        .filter_map(|(i, c)| {
            let j = h
                .channels
                .iter()
                .position(|d| d.quantity == c.quantity && d.axis == Axis::Y)?;
            Some((c.element.clone(), i, j))
        })
        .collect();
    let mag = |i: usize, j: usize, k: usize| h.values[i][k].hypot(h.values[j][k]);
    let lim = pairs
        .iter()
        .flat_map(|&(_, i, j)| (0..h.len()).map(move |k| mag(i, j, k)))
        .fold(1e-12f64, f64::max)
        * 1.35;
    let (t0, t1) = (h.t[0], h.t[h.len() - 1].max(h.t[0] + 1e-9));
    let title = if dampers {
        "damper force magnitude on the supports"
    } else {
        "bearing contact force magnitude"
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 13))
        .margin(8)
        .margin_right(20)
        .x_label_area_size(30)
        .y_label_area_size(55)
        .build_cartesian_2d(t0..t1, 0.0..lim)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("|F| (N)")
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .label_style((FONT, 11))
        .draw()
        .map_err(err)?;
    let names = disk_names(r);
    let stride = (h.len() / 3000).max(1);
    for (name, i, j) in &pairs {
        let col = element_colour(&names, name);
        let pts: Vec<(f64, f64)> = (0..h.len())
            .step_by(stride)
            .map(|k| (h.t[k], mag(*i, *j, k)))
            .collect();
        chart
            .draw_series(LineSeries::new(pts, col.mix(0.8).stroke_width(1)))
            .map_err(err)?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], col.stroke_width(2)));
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight, 11)
}

/// The waterfall's colour of amplitude `a` against the largest `top`:
/// three decades from white to dark red.
fn heat(a: f64, top: f64) -> RGBColor {
    let level = ((a / top).log10() / 3.0 + 1.0).clamp(0.0, 1.0);
    RGBColor(
        255 - (90.0 * level) as u8,
        (255.0 * (1.0 - level)) as u8,
        (255.0 * (1.0 - level).powi(2)) as u8,
    )
}

/// Waterfall of a run-up: the study's spectrogram of the first disk's x
/// against speed and frequency, with the 1x line and a colour bar.
pub fn waterfall<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, r: &TransientReport) -> Res {
    let Some(sg) = &r.spectrogram else {
        return Ok(());
    };
    let cells = &sg.cells;
    if cells.is_empty() {
        return Ok(());
    }
    let f_max = cells.iter().fold(0.0f64, |m, c| m.max(c.1));
    let top = cells.iter().fold(1e-12f64, |m, c| m.max(c.2));
    let (r0, r1) = cells
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, c| {
            (a.0.min(c.0), a.1.max(c.0))
        });
    let dr = ((r1 - r0) / sg.columns as f64).max(1.0);
    let df = sg.df_hz;
    let width = root.dim_in_pixel().0;
    let (main, bar) = root.split_horizontally(width.saturating_sub(110));
    let mut chart = ChartBuilder::on(&main)
        .caption(
            format!(
                "Run-up waterfall, {} design, first disk x ({:.2} s windows, {:.1} Hz lines)",
                r.design,
                1.0 / df,
                df
            ),
            (FONT, 17),
        )
        .margin(12)
        .margin_right(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(r0 - dr / 2.0..r1 + dr / 2.0, 0.0..f_max)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("shaft speed at the window's middle (rpm)")
        .y_desc("frequency (Hz)")
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .label_style((FONT, 13))
        .draw()
        .map_err(err)?;
    chart
        .draw_series(cells.iter().map(|&(rpm, f, a)| {
            Rectangle::new(
                [
                    (rpm - dr / 2.0, f - df / 2.0),
                    (rpm + dr / 2.0, f + df / 2.0),
                ],
                heat(a, top).filled(),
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
    legend(&mut chart, SeriesLabelPosition::UpperLeft, 12)?;
    colour_bar(&bar, top)
}

/// The waterfall's colour bar: amplitude (um) on a log scale.
fn colour_bar<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, top: f64) -> Res {
    let lo = top * 1e-3;
    let mut chart = ChartBuilder::on(area)
        .margin_top(40)
        .margin_bottom(52)
        .margin_right(10)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..1.0, (lo..top).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .disable_x_axis()
        .y_desc("amplitude (um)")
        .y_label_formatter(&tick)
        .label_style((FONT, 11))
        .draw()
        .map_err(err)?;
    let n = 60;
    chart
        .draw_series((0..n).map(|k| {
            let (a, b) = (
                lo * 1e3f64.powf(k as f64 / n as f64),
                lo * 1e3f64.powf((k + 1) as f64 / n as f64),
            );
            Rectangle::new([(0.0, a), (1.0, b)], heat(b, top).filled())
        }))
        .map_err(err)?;
    Ok(())
}
