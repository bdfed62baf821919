//! The report's files made as pieces of work taken in turn by every
//! thread, the longest first, so that no core idles while one thread
//! finishes a long chart: each piece is a file (or a few small ones) made
//! from the study alone, and report.html is made by the thread that
//! finishes the last piece it shows while the others go on with tables.
//! Which thread makes what changes nothing in the bytes.

use super::charts::{render, Chart, Formats};
use super::html::{self, Drawn, Planned};
use super::summary::{to_json, Fronts, Summary};
use super::{campbell_table, history_csv, pareto_table, response_csv, robust, run_up};
use super::{transient_stem, WriteOptions};
use crate::files::Batch;
use crate::study::{DesignKind, Study};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};

/// One piece of the report.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Piece {
    /// The Monte Carlo table and chart (the chart also inline on the page).
    MonteCarlo,
    /// A chart of the page, by its index in [`html::plan`].
    Chart(usize),
    /// A case's response table.
    Response(usize),
    /// summary.json.
    Summary,
    /// The Campbell tables, the fronts' and the run-up's.
    Small,
    /// A transient's history, by index, written under its own name and
    /// those of the later runs with the same history.
    History(usize),
}

/// The relative work of a chart (about its SVG's length): only the order
/// of the pieces depends on it, never their bytes.
fn chart_weight(c: &Chart) -> f64 {
    match c {
        Chart::Waterfall(_) => 5.0,
        Chart::Transient(_) | Chart::Response(..) => 2.4,
        Chart::SupportOrbits(_) | Chart::Damper(..) => 1.2,
        Chart::Modes(_) => 0.8,
        Chart::Campbell(..) | Chart::Pareto(_) | Chart::RunUpRates(_) => 0.4,
    }
}

/// The pieces in the order they are taken: those the page shows first
/// (the Monte Carlo's, then the charts, longest first), then the tables,
/// the histories last, longest first: the last pieces are short.
fn order(study: &Study, charts: &[Planned]) -> Vec<Piece> {
    let mut shown: Vec<(f64, Piece)> = charts
        .iter()
        .enumerate()
        .map(|(i, c)| (chart_weight(&c.figure), Piece::Chart(i)))
        .collect();
    shown.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut out = vec![Piece::MonteCarlo];
    out.extend(shown.into_iter().map(|p| p.1));
    if study.plan.ran.sweeps() {
        out.extend((0..study.problem.cases.len()).map(Piece::Response));
    }
    out.extend([Piece::Summary, Piece::Small]);
    let mut histories: Vec<(usize, usize)> = (0..study.transients.len())
        .map(|i| {
            let h = &study.transients[i].result.history;
            (h.len() * (h.channels.len() + 2), i)
        })
        .collect();
    histories.sort_by_key(|h| std::cmp::Reverse(h.0));
    out.extend(histories.into_iter().map(|h| Piece::History(h.1)));
    out
}

/// What the workers share.
struct Shared<'a> {
    study: &'a Study,
    batch: &'a Batch,
    options: &'a WriteOptions<'a>,
    charts: Vec<Planned<'a>>,
    pieces: Vec<Piece>,
    next: AtomicUsize,
    /// Pieces the page shows not yet made.
    unshown: AtomicUsize,
    drawn: Vec<OnceLock<Drawn>>,
    cdf: OnceLock<Option<String>>,
    failed: AtomicBool,
    error: Mutex<Option<std::io::Error>>,
}

/// Stage every file of the study but timings.json in `batch`: each table,
/// chart and summary.json, and report.html.
pub fn put_all(study: &Study, batch: &Batch, options: &WriteOptions) -> std::io::Result<()> {
    let charts = match options.charts {
        Formats::None => Vec::new(),
        _ => html::plan(study),
    };
    let pieces = order(study, &charts);
    let shared = Shared {
        study,
        batch,
        options,
        drawn: charts.iter().map(|_| OnceLock::new()).collect(),
        unshown: AtomicUsize::new(charts.len() + 1),
        charts,
        pieces,
        next: AtomicUsize::new(0),
        cdf: OnceLock::new(),
        failed: AtomicBool::new(false),
        error: Mutex::new(None),
    };
    use rayon::prelude::*;
    (0..rayon::current_num_threads())
        .into_par_iter()
        .for_each(|_| shared.work());
    let error = shared.error.into_inner();
    match error.unwrap_or_else(std::sync::PoisonError::into_inner) {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

impl Shared<'_> {
    /// Take pieces until none is left or one failed.
    fn work(&self) {
        while !self.failed.load(Ordering::Relaxed) {
            let i = self.next.fetch_add(1, Ordering::Relaxed);
            let Some(&piece) = self.pieces.get(i) else {
                return;
            };
            let made = self.make(piece).and_then(|()| match piece {
                Piece::MonteCarlo | Piece::Chart(_) => self.shown(),
                _ => Ok(()),
            });
            if let Err(e) = made {
                self.failed.store(true, Ordering::Relaxed);
                let mut first = self.error.lock().unwrap_or_else(|e| e.into_inner());
                first.get_or_insert(e);
                return;
            }
        }
    }

    /// One piece the page shows is made: the last one makes the page.
    fn shown(&self) -> std::io::Result<()> {
        if self.unshown.fetch_sub(1, Ordering::AcqRel) != 1 {
            return Ok(());
        }
        let drawn: Vec<&Drawn> = self.drawn.iter().filter_map(OnceLock::get).collect();
        let cdf = self.cdf.get().and_then(Option::as_deref);
        let page = html::page(self.study, &drawn, cdf, self.options);
        self.batch.put("report.html", page.as_bytes())
    }

    fn make(&self, piece: Piece) -> std::io::Result<()> {
        let (study, batch) = (self.study, self.batch);
        match piece {
            Piece::MonteCarlo => {
                let cdf = robust::cdf_svg(study);
                if let (Some(t), Some(svg)) = (robust::csv(study), &cdf) {
                    batch.put("monte_carlo.csv", &t)?;
                    batch.put("monte_carlo_cdf.svg", svg.as_bytes())?;
                }
                let _ = self.cdf.set(cdf);
            }
            Piece::Chart(i) => {
                let c = &self.charts[i];
                let svg = render(&c.figure, c.size, self.options.charts, batch, &c.name)
                    .map_err(|e| std::io::Error::other(format!("drawing chart {}: {e}", c.name)))?;
                let _ = self.drawn[i].set(Drawn {
                    name: c.name.clone(),
                    title: c.title.clone(),
                    svg,
                });
            }
            Piece::Response(k) => {
                let name = format!("response_{}.csv", study.problem.cases[k].name);
                batch.put(&name, &response_csv(study, k))?;
            }
            Piece::Summary => {
                let summary = Summary::new(study, self.options.provenance);
                batch.put("summary.json", to_json(&summary).as_bytes())?;
            }
            Piece::Small => small_tables(study, batch)?,
            Piece::History(i) => {
                let r = &study.transients[i];
                batch.put(&format!("{}.csv", transient_stem(r)), &history_csv(r, 10))?;
            }
        }
        Ok(())
    }
}

/// The Campbell tables, the fronts' and the run-up's.
fn small_tables(study: &Study, batch: &Batch) -> std::io::Result<()> {
    for d in &study.designs {
        let name = match d.kind {
            DesignKind::Baseline => "campbell.csv".to_string(),
            k => format!("campbell_{k}.csv"),
        };
        batch.put(&name, &campbell_table(d).to_csv())?;
    }
    if let Some(o) = &study.optimisation {
        if !o.pareto.is_empty() {
            batch.put("pareto.csv", &pareto_table(o).to_csv())?;
            batch.put("pareto.json", to_json(&Fronts::from(o)).as_bytes())?;
        }
    }
    if let (Some(d), Some(r)) = (run_up::design_table(study), run_up::rate_table(study)) {
        batch.put("run_up.csv", &d.to_csv())?;
        batch.put("run_up_rates.csv", &r.to_csv())?;
    }
    Ok(())
}
