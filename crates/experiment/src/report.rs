//! The demo's report: the paper's four tables side by side with the paper's numbers
//! (Markdown and HTML), a strip of annotated example frames per scenario and method, and the
//! timings.

use std::fmt::Write as _;
use std::path::Path;

use image::{imageops, Rgb, RgbImage};
use socialteach_formats::coco::CocoGroundTruth;
use socialteach_types::{BBox, Mask, Rgb8Image};

use crate::demo::{DemoResults, METHODS, SIZES, TRAIN_SCENARIOS, TRUTH_BOXES, TRUTH_BOXES_STILL};
use crate::{ExperimentError, Result};
use socialteach_pipeline::teach::Method;

/// The paper's Table I: scenario -> (distance-based, ours).
pub const PAPER_TABLE_I: [(&str, f64, f64); 3] = [
    ("constrained", 73.0, 84.4),
    ("from-afar", 51.2, 70.5),
    ("with-distractors", 19.3, 68.0),
];

/// Tables II-IV of the paper: (test set, training scenario, method, [small, medium, big]).
/// Table IV in the paper is on Ho3D; here `test-shifted` stands in for it.
pub const PAPER_DETECTION: [(&str, &str, Method, [f64; 3]); 10] = [
    ("test", "constrained", Method::Distance, [73.2, 63.4, 58.5]),
    ("test", "constrained", Method::Ours, [72.4, 65.4, 80.7]),
    ("test", "from-afar", Method::Distance, [43.0, 55.3, 24.0]),
    ("test", "from-afar", Method::Ours, [47.3, 63.9, 74.6]),
    (
        "test",
        "with-distractors",
        Method::Distance,
        [29.0, 37.0, 32.0],
    ),
    ("test", "with-distractors", Method::Ours, [52.9, 59.4, 66.8]),
    (
        "test-shifted",
        "from-afar",
        Method::Distance,
        [30.8, 58.3, 25.0],
    ),
    (
        "test-shifted",
        "from-afar",
        Method::Ours,
        [42.5, 72.2, 74.8],
    ),
    (
        "test-shifted",
        "with-distractors",
        Method::Distance,
        [26.3, 47.0, 25.0],
    ),
    (
        "test-shifted",
        "with-distractors",
        Method::Ours,
        [58.2, 56.4, 43.9],
    ),
];

fn paper_detection(test: &str, scenario: &str, m: Method) -> Option<[f64; 3]> {
    PAPER_DETECTION
        .iter()
        .find(|p| p.0 == test && p.1 == scenario && p.2 == m)
        .map(|p| p.3)
}

/// How far apart two mAPs must be, in points, for one method to count as ahead of the other;
/// nearer is a tie. The paper's gaps that are checked are all over this.
pub const GAP_MARGIN: f64 = 5.0;

/// What a run shows in a cell where the paper has ours ahead.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Ours ahead by at least [`GAP_MARGIN`] points.
    Ahead,
    /// Within [`GAP_MARGIN`] points of each other.
    Tie,
    /// The baseline ahead by at least [`GAP_MARGIN`] points.
    Behind,
    /// The run has no such cell.
    Missing,
}

/// A cell where the paper shows ours ahead of the baseline by more than 5 points, and this
/// run's two values.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct GapCell {
    /// e.g. `Table I, constrained` or `test, from-afar, big`.
    pub cell: String,
    /// (distance-based, ours) in the paper.
    pub paper: (f64, f64),
    /// (distance-based, ours) this run; `None` where the run has no such cell.
    pub run: Option<(f64, f64)>,
}

impl GapCell {
    /// What this run shows: ours ahead, a tie, ours behind (by [`GAP_MARGIN`] points).
    pub fn verdict(&self) -> Verdict {
        verdict_over(self.run.as_slice())
    }

    /// Whether this run has ours ahead too, by at least [`GAP_MARGIN`] points.
    pub fn ours_ahead(&self) -> bool {
        self.verdict() == Verdict::Ahead
    }
}

/// The paper's claims to check: every cell where its gap (ours minus baseline) is over 5.
pub fn gap_cells(r: &DemoResults) -> Vec<GapCell> {
    let mut out = Vec::new();
    for (scenario, d, o) in PAPER_TABLE_I {
        if o - d > 5.0 {
            let m = r.annotation_map.get(scenario);
            let run = m.and_then(|m| {
                Some((
                    *m.get(Method::Distance.name())?,
                    *m.get(Method::Ours.name())?,
                ))
            });
            out.push(GapCell {
                cell: format!("Table I, {scenario}"),
                paper: (d, o),
                run,
            });
        }
    }
    for (test, scenario, m, _) in PAPER_DETECTION {
        if m != Method::Ours {
            continue;
        }
        let (Some(pd), Some(po)) = (
            paper_detection(test, scenario, Method::Distance),
            paper_detection(test, scenario, Method::Ours),
        ) else {
            continue;
        };
        for (k, z) in SIZES.iter().enumerate() {
            if po[k] - pd[k] <= 5.0 {
                continue;
            }
            let size = crate::demo::size_name(*z);
            let get = |m: Method| {
                r.detection_map
                    .get(test)?
                    .get(scenario)?
                    .get(m.name())?
                    .get(size)
                    .copied()
            };
            out.push(GapCell {
                cell: format!("{test}, {scenario}, {size}"),
                paper: (pd[k], po[k]),
                run: get(Method::Distance).zip(get(Method::Ours)),
            });
        }
    }
    out
}

/// The sizes a run had, for its report's first sentence (empty for results written before
/// they were recorded).
fn sizes(r: &DemoResults) -> String {
    let c = &r.config;
    if c.train_frames == 0 {
        return String::new();
    }
    format!(
        ": {}-frame training sequences collecting {} frames each, {} test frames per object",
        c.train_frames, c.target_frames, c.test_frames
    )
}

/// The gap check in one sentence.
pub fn gap_summary(cells: &[GapCell]) -> String {
    let n = |v: Verdict| cells.iter().filter(|c| c.verdict() == v).count();
    format!(
        "Ours is ahead of the baseline by at least {GAP_MARGIN:.0} points in {} of the {} cells where the paper shows it ahead by more than 5 points; {} ties (within {GAP_MARGIN:.0} points), {} behind{}.",
        n(Verdict::Ahead),
        cells.len(),
        n(Verdict::Tie),
        n(Verdict::Behind),
        match n(Verdict::Missing) {
            0 => String::new(),
            k => format!(", {k} without a result"),
        }
    )
}

/// The gap check in words: the summary sentence, and one line per cell that is not ahead.
fn gap_text(cells: &[GapCell]) -> (String, Vec<String>) {
    let behind = cells
        .iter()
        .filter(|c| !c.ours_ahead())
        .map(|c| {
            let run = c.run.map_or("no result".to_string(), |(d, o)| {
                format!("baseline {d:.1}, ours {o:.1}")
            });
            let what = match c.verdict() {
                Verdict::Tie => "tie: ",
                Verdict::Behind => "behind: ",
                _ => "",
            };
            format!(
                "{}: {what}{run} (paper {:.1} and {:.1})",
                c.cell, c.paper.0, c.paper.1
            )
        })
        .collect();
    (gap_summary(cells), behind)
}

/// The gap check as a markdown paragraph and list.
fn gap_markdown(cells: &[GapCell]) -> String {
    let (summary, behind) = gap_text(cells);
    let mut md = format!("**Gap check.** {summary}");
    if behind.is_empty() {
        md.push_str("\n\n");
    } else {
        md.push_str(" Not ahead:\n\n");
        for b in behind {
            let _ = writeln!(md, "- {b}");
        }
        md.push('\n');
    }
    md
}

fn fmt(v: Option<f64>) -> String {
    v.map_or("–".into(), |v| format!("{v:.1}"))
}

/// A table: header and rows of cells.
#[derive(Clone, Debug)]
pub struct Table {
    /// The caption.
    pub title: String,
    /// Column names.
    pub header: Vec<String>,
    /// The rows.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// The table as Markdown (for terminals too).
    pub fn markdown_text(&self) -> String {
        self.markdown()
    }

    fn markdown(&self) -> String {
        let mut s = format!("**{}**\n\n| {} |\n|", self.title, self.header.join(" | "));
        for _ in &self.header {
            s.push_str("---|");
        }
        s.push('\n');
        for r in &self.rows {
            let _ = writeln!(s, "| {} |", r.join(" | "));
        }
        s
    }

    fn html(&self) -> String {
        let mut s = format!("<h3>{}</h3>\n<table>\n<tr>", esc(&self.title));
        for h in &self.header {
            let _ = write!(s, "<th>{}</th>", esc(h));
        }
        s.push_str("</tr>\n");
        for r in &self.rows {
            s.push_str("<tr>");
            for c in r {
                let _ = write!(s, "<td>{}</td>", esc(c));
            }
            s.push_str("</tr>\n");
        }
        s.push_str("</table>\n");
        s
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// One number of the tables: an annotation mAP or a detection mAP.
#[derive(Clone, Copy, Debug)]
enum Key<'a> {
    Annotation {
        scenario: &'a str,
        method: &'a str,
    },
    Detection {
        test: &'a str,
        scenario: &'a str,
        method: &'a str,
        size: &'a str,
    },
}

fn lookup(r: &DemoResults, k: Key<'_>) -> Option<f64> {
    match k {
        Key::Annotation { scenario, method } => {
            r.annotation_map.get(scenario)?.get(method).copied()
        }
        Key::Detection {
            test,
            scenario,
            method,
            size,
        } => r
            .detection_map
            .get(test)?
            .get(scenario)?
            .get(method)?
            .get(size)
            .copied(),
    }
}

/// The four tables (ours and the paper's numbers side by side: `ours (paper)`).
pub fn tables(r: &DemoResults) -> Vec<Table> {
    tables_of(&|k| fmt(lookup(r, k)), r)
}

/// The four tables over several runs (seeds): each cell the mean ± standard deviation and the
/// range, beside the paper's number.
pub fn seed_tables(rs: &[DemoResults]) -> Vec<Table> {
    let Some(first) = rs.first() else {
        return Vec::new();
    };
    let mut ts = tables_of(
        &|k| {
            let v: Vec<f64> = rs.iter().filter_map(|r| lookup(r, k)).collect();
            mean_spread(&v)
        },
        first,
    );
    for t in &mut ts {
        t.title = t.title.replace(
            "this run (paper)",
            "mean ± sd [range] over the seeds (paper)",
        );
    }
    ts
}

/// `mean ± sd [min–max]` of `v` (`–` when empty).
fn mean_spread(v: &[f64]) -> String {
    if v.is_empty() {
        return "–".into();
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    format!("{mean:.1} ± {sd:.1} [{lo:.1}–{hi:.1}]")
}

/// The tables with each cell's value given by `value`; `shape` says which rows exist.
fn tables_of(value: &dyn Fn(Key<'_>) -> String, shape: &DemoResults) -> Vec<Table> {
    let mut out = Vec::new();
    let mut t1 = Table {
        title: "Table I — annotation mAP@0.5 (%) per training scenario: this run (paper)".into(),
        header: vec!["method".into()],
        rows: Vec::new(),
    };
    for s in TRAIN_SCENARIOS {
        t1.header.push(s.name().into());
    }
    for (mi, m) in METHODS.iter().enumerate() {
        let mut row = vec![m.name().to_string()];
        for s in TRAIN_SCENARIOS {
            let ours = value(Key::Annotation {
                scenario: s.name(),
                method: m.name(),
            });
            let paper =
                PAPER_TABLE_I
                    .iter()
                    .find(|p| p.0 == s.name())
                    .map(|p| if mi == 0 { p.1 } else { p.2 });
            row.push(format!("{ours} ({})", fmt(paper)));
        }
        t1.rows.push(row);
    }
    out.push(t1);
    let det = |test: &str, scenarios: &[&str], title: &str| {
        let mut t = Table {
            title: title.into(),
            header: vec!["training".into(), "method".into()],
            rows: Vec::new(),
        };
        for z in SIZES {
            t.header.push(crate::demo::size_name(z).into());
        }
        for s in scenarios {
            for m in METHODS {
                let mut row = vec![s.to_string(), m.name().to_string()];
                let paper = paper_detection(test, s, m);
                for (zi, z) in SIZES.iter().enumerate() {
                    let ours = value(Key::Detection {
                        test,
                        scenario: s,
                        method: m.name(),
                        size: crate::demo::size_name(*z),
                    });
                    row.push(format!("{ours} ({})", fmt(paper.map(|p| p[zi]))));
                }
                t.rows.push(row);
            }
            // The ceiling: the same frames as ours, the simulator's true boxes; and (the camera
            // experiment) the same moments seen by a still camera.
            for (name, label) in [
                (TRUTH_BOXES, "truth boxes (ceiling)"),
                (TRUTH_BOXES_STILL, "truth boxes, still camera"),
            ] {
                let present = shape
                    .detection_map
                    .get(test)
                    .and_then(|x| x.get(*s))
                    .is_some_and(|x| x.contains_key(name));
                if !present {
                    continue;
                }
                let mut row = vec![s.to_string(), label.to_string()];
                for z in SIZES {
                    let v = value(Key::Detection {
                        test,
                        scenario: s,
                        method: name,
                        size: crate::demo::size_name(z),
                    });
                    row.push(format!("{v} (–)"));
                }
                t.rows.push(row);
            }
        }
        t
    };
    out.push(det(
        "test",
        &["constrained"],
        "Table II — detection mAP@0.5 (%) on `test`, trained on constrained: this run (paper)",
    ));
    out.push(det(
        "test",
        &["from-afar", "with-distractors"],
        "Table III — detection mAP@0.5 (%) on `test`: this run (paper)",
    ));
    out.push(det(
        "test-shifted",
        &["constrained", "from-afar", "with-distractors"],
        "Table IV — detection mAP@0.5 (%) on `test-shifted` (the paper's column: Ho3D): this run (paper)",
    ));
    out
}

/// How far below the paper a cell of ours must be for the report to look into it, points.
pub const BELOW_PAPER: f64 = 10.0;

/// Ours' detection cells more than [`BELOW_PAPER`] points under the paper's, each with what
/// the run measured about it: the truth-box ceiling on the same frames (where there is one:
/// near ours, the annotation is not what is short) and the proposal recall of that test set and
/// size (the most any detector on these proposals finds).
pub fn below_paper(r: &DemoResults) -> Vec<String> {
    let mut out = Vec::new();
    for (test, scenario, m, paper) in PAPER_DETECTION {
        if m != Method::Ours {
            continue;
        }
        for (k, z) in SIZES.iter().enumerate() {
            let size = crate::demo::size_name(*z);
            let key = |method| Key::Detection {
                test,
                scenario,
                method,
                size,
            };
            let Some(ours) = lookup(r, key(Method::Ours.name())) else {
                continue;
            };
            if paper[k] - ours <= BELOW_PAPER {
                continue;
            }
            let mut why = Vec::new();
            if let Some(c) = lookup(r, key(TRUTH_BOXES)) {
                why.push(format!(
                    "with the true boxes of the same frames {c:.1} ({})",
                    if c - ours < GAP_MARGIN {
                        "the annotation is not what is short: the detector is"
                    } else {
                        "better annotation would close part of it"
                    }
                ));
            }
            if let Some(c) = lookup(r, key(TRUTH_BOXES_STILL)) {
                let follow = lookup(r, key(TRUTH_BOXES)).unwrap_or(ours);
                why.push(format!(
                    "with the true boxes of the same moments seen by a still camera {c:.1} ({})",
                    if c - follow >= GAP_MARGIN {
                        "the camera that follows the object is part of what is short"
                    } else {
                        "the following camera is not what is short"
                    }
                ));
            }
            if let Some(rc) = r.proposal_recall.get(test).and_then(|x| x.get(size)) {
                why.push(format!("proposal recall {rc:.1} %"));
            }
            out.push(format!(
                "{test}, {scenario}, {size}: ours {ours:.1}, the paper {:.1}{}",
                paper[k],
                if why.is_empty() {
                    String::new()
                } else {
                    format!("; {}", why.join("; "))
                }
            ));
        }
    }
    out
}

/// The proposals' recall per test set and object size, when the run measured it.
pub fn recall_table(r: &DemoResults) -> Option<Table> {
    if r.proposal_recall.is_empty() {
        return None;
    }
    let mut t = Table {
        title: "Proposal recall (%): test frames with the object in view that have a proposal on its true box (IoU >= 0.5), the most any detector on these proposals finds".into(),
        header: vec!["test set".into()],
        rows: Vec::new(),
    };
    for z in SIZES {
        t.header.push(crate::demo::size_name(z).into());
    }
    for (test, by_size) in &r.proposal_recall {
        let mut row = vec![test.clone()];
        for z in SIZES {
            row.push(fmt(by_size.get(crate::demo::size_name(z)).copied()));
        }
        t.rows.push(row);
    }
    Some(t)
}

/// A cell of the gap check over several seeds: each seed's (baseline, ours).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SeedGap {
    /// The cell, as in [`GapCell`].
    pub cell: String,
    /// (distance-based, ours) in the paper.
    pub paper: (f64, f64),
    /// (distance-based, ours) per seed that has the cell.
    pub runs: Vec<(f64, f64)>,
}

impl SeedGap {
    /// Ours ahead when it is ahead by at least [`GAP_MARGIN`] points in every seed (so the
    /// gap is beyond the seeds' spread), behind when the baseline is in every seed, a tie
    /// otherwise.
    pub fn verdict(&self) -> Verdict {
        verdict_over(&self.runs)
    }
}

/// The verdict over runs of (baseline, ours): ahead when ours is ahead by at least
/// [`GAP_MARGIN`] points in every run, behind when the baseline is in every run, a tie
/// otherwise; missing without a run. One run is one seed's gap check.
fn verdict_over(runs: &[(f64, f64)]) -> Verdict {
    if runs.is_empty() {
        return Verdict::Missing;
    }
    let (lo, hi) = runs
        .iter()
        .map(|(d, o)| o - d)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if lo >= GAP_MARGIN {
        Verdict::Ahead
    } else if hi <= -GAP_MARGIN {
        Verdict::Behind
    } else {
        Verdict::Tie
    }
}

/// The gap check over runs of several seeds, cell by cell.
pub fn seed_gaps(rs: &[DemoResults]) -> Vec<SeedGap> {
    let per: Vec<Vec<GapCell>> = rs.iter().map(gap_cells).collect();
    let Some(first) = per.first() else {
        return Vec::new();
    };
    first
        .iter()
        .map(|c| SeedGap {
            cell: c.cell.clone(),
            paper: c.paper,
            runs: per
                .iter()
                .filter_map(|cells| cells.iter().find(|x| x.cell == c.cell)?.run)
                .collect(),
        })
        .collect()
}

/// The gap check over seeds in one sentence, and one line per cell not ahead in every seed.
pub fn seed_gap_text(cells: &[SeedGap]) -> (String, Vec<String>) {
    let n = |v: Verdict| cells.iter().filter(|c| c.verdict() == v).count();
    let summary = format!(
        "Ours is ahead of the baseline by at least {GAP_MARGIN:.0} points in every seed in {} of the {} cells where the paper shows it ahead by more than 5 points; {} ties (not ahead by {GAP_MARGIN:.0} in every seed), {} behind in every seed{}.",
        n(Verdict::Ahead),
        cells.len(),
        n(Verdict::Tie),
        n(Verdict::Behind),
        match n(Verdict::Missing) {
            0 => String::new(),
            k => format!(", {k} without a result"),
        }
    );
    let lines = cells
        .iter()
        .filter(|c| c.verdict() != Verdict::Ahead)
        .map(|c| {
            let runs: Vec<String> = c
                .runs
                .iter()
                .map(|(d, o)| format!("{d:.1} / {o:.1}"))
                .collect();
            format!(
                "{}: {} (baseline / ours per seed: {}; paper {:.1} / {:.1})",
                c.cell,
                match c.verdict() {
                    Verdict::Tie => "tie",
                    Verdict::Behind => "behind",
                    _ => "no result",
                },
                runs.join(", "),
                c.paper.0,
                c.paper.1
            )
        })
        .collect();
    (summary, lines)
}

/// Writes `seeds.md` into `dir`: the tables over the seeds (mean ± sd [range]) and the gap
/// check over all of them; `runs` are (seed, its report's folder relative to `dir`).
pub fn write_seeds(dir: &Path, rs: &[DemoResults], runs: &[(u64, String)]) -> Result<()> {
    let mut md = String::from(
        "# socialteach demo over several seeds

",
    );
    let seeds: Vec<String> = runs.iter().map(|(s, _)| s.to_string()).collect();
    let _ = writeln!(
        md,
        "Seeds {}{}; each cell: mean ± standard deviation [lowest–highest] over the seeds, and in parentheses the paper's number. Each seed's own report: {}.\n",
        seeds.join(", "),
        rs.first().map(sizes).unwrap_or_default(),
        runs.iter()
            .map(|(s, d)| format!("[seed {s}]({d}/report.md)"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    for t in seed_tables(rs) {
        md.push_str(&t.markdown());
        md.push('\n');
    }
    let (summary, lines) = seed_gap_text(&seed_gaps(rs));
    let _ = writeln!(md, "**Gap check over the seeds.** {summary}\n");
    for l in lines {
        let _ = writeln!(md, "- {l}");
    }
    let p = dir.join("seeds.md");
    socialteach_types::fs::write_atomic(&p, md.as_bytes()).map_err(|e| ExperimentError::io(&p, e))
}

fn draw_box(img: &mut RgbImage, b: &BBox, c: [u8; 3], thick: u32) {
    let (w, h) = img.dimensions();
    let x0 = (b.x0.max(0.0) as u32).min(w - 1);
    let y0 = (b.y0.max(0.0) as u32).min(h - 1);
    let x1 = (b.x1.max(0.0) as u32).min(w - 1);
    let y1 = (b.y1.max(0.0) as u32).min(h - 1);
    for t in 0..thick {
        for x in x0..=x1 {
            for y in [y0.saturating_add(t).min(h - 1), y1.saturating_sub(t)] {
                img.put_pixel(x, y, Rgb(c));
            }
        }
        for y in y0..=y1 {
            for x in [x0.saturating_add(t).min(w - 1), x1.saturating_sub(t)] {
                img.put_pixel(x, y, Rgb(c));
            }
        }
    }
}

/// One frame drawn for inspection: the ground-truth boxes green, `mask` tinted red, `bbox` red.
pub fn annotated_frame(
    rgb: &Rgb8Image,
    gt: &[BBox],
    bbox: Option<&BBox>,
    mask: Option<&Mask>,
) -> RgbImage {
    let (w, h) = (rgb.width(), rgb.height());
    let mut img = RgbImage::from_fn(w, h, |x, y| Rgb(rgb.get(x, y).unwrap_or([0, 0, 0])));
    if let Some(m) = mask {
        for y in 0..h.min(m.height()) {
            for x in 0..w.min(m.width()) {
                if m.get(x, y) {
                    let p = img.get_pixel_mut(x, y);
                    p.0 = [
                        ((u16::from(p.0[0]) + 255) / 2) as u8,
                        p.0[1] / 2,
                        p.0[2] / 2,
                    ];
                }
            }
        }
    }
    for g in gt {
        draw_box(&mut img, g, [0, 200, 0], 2);
    }
    if let Some(b) = bbox {
        draw_box(&mut img, b, [230, 0, 0], 2);
    }
    img
}

/// Size of the thumbnails in the strips.
pub const THUMB: (u32, u32) = (213, 160);

/// A collected frame, small, for the strips: its thumbnail, the scale from the frame to it,
/// and the box the robot collected.
#[derive(Clone, Debug)]
pub struct Thumb {
    /// The frame's id.
    pub frame_id: u64,
    /// The frame, [`THUMB`] in size.
    pub image: RgbImage,
    /// Thumbnail pixels per frame pixel, across and down.
    pub scale: (f64, f64),
    /// The collected box, in the frame's pixels.
    pub annotation: BBox,
}

impl Thumb {
    /// The thumbnail of frame `frame_id` (`rgb`) with its collected box.
    pub fn of(rgb: &Rgb8Image, frame_id: u64, annotation: BBox) -> Option<Self> {
        let (w, h) = (rgb.width(), rgb.height());
        let img = RgbImage::from_raw(w, h, rgb.as_raw().to_vec())?;
        let image = imageops::resize(&img, THUMB.0, THUMB.1, imageops::FilterType::Triangle);
        Some(Self {
            frame_id,
            image,
            scale: (
                f64::from(THUMB.0) / f64::from(w),
                f64::from(THUMB.1) / f64::from(h),
            ),
            annotation,
        })
    }
}

fn scaled(b: &BBox, (sx, sy): (f64, f64)) -> Option<BBox> {
    BBox::new(b.x0 * sx, b.y0 * sy, b.x1 * sx, b.y1 * sy).ok()
}

/// A strip of up to `n` of `thumbs`, evenly spaced: the ground truth (`gt`, by frame id)
/// green, the collected box red.
pub fn strip(out: &Path, thumbs: &[Thumb], gt: &CocoGroundTruth, n: usize) -> Result<()> {
    let picks: Vec<&Thumb> = if thumbs.len() <= n {
        thumbs.iter().collect()
    } else {
        (0..n).map(|i| &thumbs[i * thumbs.len() / n]).collect()
    };
    let (tw, th) = THUMB;
    let mut sheet = RgbImage::from_pixel(tw * n as u32, th, Rgb([255, 255, 255]));
    for (k, t) in picks.iter().enumerate() {
        let mut img = t.image.clone();
        for a in gt.annotations.iter().filter(|a| a.image_id == t.frame_id) {
            if let Ok(g) = BBox::from_xywh(a.bbox[0], a.bbox[1], a.bbox[2], a.bbox[3]) {
                if let Some(g) = scaled(&g, t.scale) {
                    draw_box(&mut img, &g, [0, 200, 0], 1);
                }
            }
        }
        if let Some(b) = scaled(&t.annotation, t.scale) {
            draw_box(&mut img, &b, [230, 0, 0], 1);
        }
        imageops::overlay(&mut sheet, &img, i64::from(k as u32 * tw), 0);
    }
    if let Some(d) = out.parent() {
        std::fs::create_dir_all(d).map_err(|e| ExperimentError::io(d, e))?;
    }
    save_png(sheet, out)
}

/// An image of the report written as PNG through the formats crate (atomically).
pub fn save_png(img: RgbImage, path: &Path) -> Result<()> {
    let (w, h) = img.dimensions();
    let rgb = socialteach_types::Rgb8Image::from_raw(w, h, img.into_raw())?;
    socialteach_formats::images::write_rgb_png(path, &rgb)?;
    Ok(())
}

/// The report's sentence on the camera experiment's row, when the run has it.
fn still_note(r: &DemoResults) -> &'static str {
    if r.config.demo.still_ceiling {
        " The row \"truth boxes, still camera\" (`--still-ceiling`, the camera experiment) is the same with the frames of the same moments seen by a still camera instead of the one that follows the object."
    } else {
        ""
    }
}

/// Writes `report.md` and `report.html` into `dir`. `strips` are (scenario, method, png path
/// relative to `dir`); `plots` the PNG bar charts relative to `dir`.
pub fn write(
    dir: &Path,
    r: &DemoResults,
    strips: &[(String, String, String)],
    plots: &[String],
    traces: &[(String, String)],
) -> Result<()> {
    let tables = tables(r);
    let mut md = String::from("# socialteach demo report\n\n");
    let _ = writeln!(
        md,
        "The paper's experiment on the built-in simulator ({} mode, seed {}{}). Each cell: this run, and in parentheses the paper's number. Detection uses the classical features (HOG + colour + size), not the paper's Mask R-CNN features. The row \"truth boxes (ceiling)\" is a detector trained on the frames ours collected in the constrained scenario with the simulator's true boxes: what either robot could reach with perfect annotation.{}\n",
        if r.config.demo.quick { "quick" } else { "full" },
        r.config.demo.seed,
        sizes(r),
        still_note(r)
    );
    for t in &tables {
        md.push_str(&t.markdown());
        md.push('\n');
    }
    if let Some(t) = recall_table(r) {
        md.push_str(&t.markdown());
        md.push('\n');
    }
    let gaps = gap_markdown(&gap_cells(r));
    md.push_str(&gaps);
    let below = below_paper(r);
    if !below.is_empty() {
        let _ = writeln!(
            md,
            "**More than {BELOW_PAPER:.0} points below the paper** (ours):\n"
        );
        for b in &below {
            let _ = writeln!(md, "- {b}");
        }
        md.push('\n');
    }
    for p in plots {
        let _ = writeln!(md, "![plot]({p})\n");
    }
    md.push_str("## Example annotations (green: truth, red: collected)\n\n");
    for (s, m, p) in strips {
        let _ = writeln!(md, "{s}, {m}:\n\n![{s} {m}]({p})\n");
    }
    md.push_str("## Sequences\n\n| scenario | object | method | engaged at (s) | acquiring from (s) | annotations | rejected |\n|---|---|---|---|---|---|---|\n");
    for s in &r.sequences {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} |",
            s.scenario,
            s.object,
            s.method,
            fmt(s.engaged_at_s),
            fmt(s.acquiring_from_s),
            s.annotations,
            serde_json::to_string(&s.rejected).unwrap_or_default()
        );
    }
    md.push_str("\n## State traces (one sequence per scenario, ours)\n\n");
    for (name, text) in traces {
        let _ = writeln!(md, "{name}:\n\n```\n{text}```\n");
    }
    md.push_str("## Timings (s)\n\n| stage | seconds |\n|---|---|\n");
    for (k, v) in &r.timings_s {
        let _ = writeln!(md, "| {k} | {v:.2} |");
    }
    let (prof_total, prof_rows) = profile_rows(r);
    if !prof_rows.is_empty() {
        let _ = writeln!(
            md,
            "\n## Where the time goes\n\nSeconds of work per part, summed over the worker threads ({prof_total:.1} s in all):\n\n| part | seconds | share |\n|---|---:|---:|"
        );
        for (k, v, share) in &prof_rows {
            let _ = writeln!(md, "| {k} | {v:.1} | {share:.1} % |");
        }
    }
    md.push_str("\nFiles: `results.json` (all numbers), `datasets/` (collected annotations as COCO), `annotation-quality/` and `detection/` (the COCO files each number was computed from), `models/` (the detectors), `sequences/*/*/*/{trace.json,events.jsonl}` (state trace and millisecond event log of every sequence).\n");
    let p = dir.join("report.md");
    socialteach_types::fs::write_atomic(&p, md.as_bytes())
        .map_err(|e| ExperimentError::io(&p, e))?;

    let mut html = String::from("<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>socialteach demo report</title><style>body{font-family:sans-serif;max-width:1100px;margin:2em auto}table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #999;padding:4px 8px;text-align:right}th{background:#eee}img{max-width:100%}pre{background:#f6f6f6;padding:8px;overflow:auto}</style></head><body>\n<h1>socialteach demo report</h1>\n");
    let _ = writeln!(
        html,
        "<p>The paper's experiment on the built-in simulator ({} mode, seed {}{}). Each cell: this run, and in parentheses the paper's number. Detection uses the classical features (HOG + colour + size), not the paper's Mask R-CNN features. The row \"truth boxes (ceiling)\" is a detector trained on the frames ours collected in the constrained scenario with the simulator's true boxes: what either robot could reach with perfect annotation.{}</p>",
        if r.config.demo.quick { "quick" } else { "full" },
        r.config.demo.seed,
        sizes(r),
        still_note(r)
    );
    for t in &tables {
        html.push_str(&t.html());
    }
    if let Some(t) = recall_table(r) {
        html.push_str(&t.html());
    }
    let (summary, behind) = gap_text(&gap_cells(r));
    let _ = writeln!(html, "<p><b>Gap check.</b> {}</p>", esc(&summary));
    if !behind.is_empty() {
        html.push_str("<p>Not in:</p><ul>\n");
        for b in behind {
            let _ = writeln!(html, "<li>{}</li>", esc(&b));
        }
        html.push_str("</ul>\n");
    }
    let below = below_paper(r);
    if !below.is_empty() {
        let _ = writeln!(
            html,
            "<p><b>More than {BELOW_PAPER:.0} points below the paper</b> (ours):</p><ul>"
        );
        for b in &below {
            let _ = writeln!(html, "<li>{}</li>", esc(b));
        }
        html.push_str("</ul>\n");
    }
    for p in plots {
        let _ = writeln!(html, "<p><img src=\"{}\" alt=\"plot\"></p>", esc(p));
    }
    html.push_str("<h2>Example annotations (green: truth, red: collected)</h2>\n");
    for (s, m, p) in strips {
        let _ = writeln!(
            html,
            "<p>{} — {}<br><img src=\"{}\" alt=\"{} {}\"></p>",
            esc(s),
            esc(m),
            esc(p),
            esc(s),
            esc(m)
        );
    }
    html.push_str("<h2>State traces (one sequence per scenario, ours)</h2>\n");
    for (name, text) in traces {
        let _ = writeln!(html, "<h3>{}</h3><pre>{}</pre>", esc(name), esc(text));
    }
    html.push_str("<h2>Timings (s)</h2><table><tr><th>stage</th><th>seconds</th></tr>\n");
    for (k, v) in &r.timings_s {
        let _ = writeln!(html, "<tr><td>{}</td><td>{v:.2}</td></tr>", esc(k));
    }
    html.push_str("</table>\n");
    if !prof_rows.is_empty() {
        let _ = writeln!(
            html,
            "<h2>Where the time goes</h2><p>Seconds of work per part, summed over the worker threads ({prof_total:.1} s in all).</p><table><tr><th>part</th><th>seconds</th><th>share</th></tr>"
        );
        for (k, v, share) in &prof_rows {
            let _ = writeln!(
                html,
                "<tr><td>{}</td><td>{v:.1}</td><td>{share:.1} %</td></tr>",
                esc(k)
            );
        }
        html.push_str("</table>\n");
    }
    html.push_str("</body></html>\n");
    let p = dir.join("report.html");
    socialteach_types::fs::write_atomic(&p, html.as_bytes()).map_err(|e| ExperimentError::io(&p, e))
}

/// The profile's parts, most time first: (part, seconds, share %), and the total.
fn profile_rows(r: &DemoResults) -> (f64, Vec<(String, f64, f64)>) {
    let total: f64 = r.profile_s.values().sum();
    let mut rows: Vec<(String, f64, f64)> = r
        .profile_s
        .iter()
        .map(|(k, v)| (k.clone(), *v, 100.0 * v / total.max(1e-12)))
        .collect();
    rows.sort_by(|a, b| b.1.total_cmp(&a.1));
    (total, rows)
}

/// One grouped bar chart: per group, one bar per series, and the paper's value of that series
/// (where it has one) as a black tick across the bar.
struct Bars {
    title: String,
    groups: Vec<String>,
    /// (legend, colour, per group: this run's value and the paper's).
    series: Vec<(String, [u8; 3], Vec<Cell>)>,
}

/// One bar: this run's value and the paper's.
type Cell = (Option<f64>, Option<f64>);

const BASELINE_RGB: [u8; 3] = [150, 150, 160];
const OURS_RGB: [u8; 3] = [40, 110, 200];

fn series_colour(m: Method) -> [u8; 3] {
    match m {
        Method::Distance => BASELINE_RGB,
        Method::Ours => OURS_RGB,
    }
}

/// The fonts the charts use, from the `dejavu` crate (no system fonts needed).
fn register_fonts() -> Result<()> {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE.get_or_init(|| {
        plotters::style::register_font(
            "sans-serif",
            plotters::style::FontStyle::Normal,
            dejavu::sans::regular(),
        )
        .is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(ExperimentError::Font)
    }
}

fn plot_err(path: &Path, e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Drawing {
        path: path.display().to_string(),
        problem: e.to_string(),
    }
}

/// One line of a [`line_chart`]: its legend, colour and points.
pub type Line = (String, [u8; 3], Vec<(f64, f64)>);

/// Draws `lines` (x, y points) into the PNG `path`, with dots on the points; `y_max` the top
/// of the y axis.
pub fn line_chart(
    path: &Path,
    title: &str,
    (x_desc, y_desc): (&str, &str),
    y_max: f64,
    lines: &[Line],
) -> Result<()> {
    use plotters::prelude::*;
    register_fonts()?;
    let (w, h) = (640u32, 420u32);
    let x_max = lines
        .iter()
        .flat_map(|l| l.2.iter().map(|p| p.0))
        .fold(1.0, f64::max);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 17))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(56)
            .build_cartesian_2d(0f64..x_max * 1.04, 0f64..y_max)
            .map_err(|e| plot_err(path, e))?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        for (legend, rgb, pts) in lines {
            let colour = RGBColor(rgb[0], rgb[1], rgb[2]);
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), colour.stroke_width(2)))
                .map_err(|e| plot_err(path, e))?
                .label(legend.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 14, y)], colour.stroke_width(2))
                });
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 3, colour.filled())))
                .map_err(|e| plot_err(path, e))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        root.present().map_err(|e| plot_err(path, e))?;
    }
    let img = RgbImage::from_raw(w, h, buf)
        .ok_or_else(|| plot_err(path, "the chart's buffer has another size"))?;
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(|e| ExperimentError::io(d, e))?;
    }
    save_png(img, path)
}

/// Draws `b` into the PNG `path`.
fn bar_chart(path: &Path, b: &Bars) -> Result<()> {
    use plotters::prelude::*;
    register_fonts()?;
    let (w, h) = (160 + 110 * b.groups.len() as u32, 480u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
        let n = b.groups.len() as f64;
        let mut chart = ChartBuilder::on(&root)
            .caption(&b.title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(56)
            .y_label_area_size(48)
            // Headroom above 100 for the legend.
            .build_cartesian_2d(0f64..n, 0f64..122f64)
            .map_err(|e| plot_err(path, e))?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .disable_x_axis()
            .y_desc("mAP@0.5 (%)")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        let k = b.series.len().max(1) as f64;
        let width = 0.8 / k;
        for (si, (legend, rgb, values)) in b.series.iter().enumerate() {
            let colour = RGBColor(rgb[0], rgb[1], rgb[2]);
            let bars = values.iter().enumerate().filter_map(|(g, (v, _))| {
                let x0 = g as f64 + 0.1 + si as f64 * width;
                v.map(|v| Rectangle::new([(x0, 0.0), (x0 + width * 0.92, v)], colour.filled()))
            });
            chart
                .draw_series(bars)
                .map_err(|e| plot_err(path, e))?
                .label(legend.as_str())
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 14, y + 5)], colour.filled())
                });
            let ticks = values.iter().enumerate().filter_map(|(g, (_, paper))| {
                let x0 = g as f64 + 0.1 + si as f64 * width;
                paper.map(|p| {
                    PathElement::new(vec![(x0, p), (x0 + width * 0.92, p)], BLACK.stroke_width(3))
                })
            });
            chart.draw_series(ticks).map_err(|e| plot_err(path, e))?;
        }
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(0.0, -10.0), (0.0, -10.0)],
                BLACK.stroke_width(3),
            )))
            .map_err(|e| plot_err(path, e))?
            .label("the paper")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], BLACK.stroke_width(3)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        // Group names under the axis, centred on their groups.
        for (g, name) in b.groups.iter().enumerate() {
            let (px, py) = chart.backend_coord(&(g as f64 + 0.5, 0.0));
            for (line, text) in name.split('\n').enumerate() {
                root.draw(&Text::new(
                    text.to_string(),
                    (
                        px - 4 * text.chars().count() as i32 + 4,
                        py + 8 + 16 * line as i32,
                    ),
                    ("sans-serif", 13),
                ))
                .map_err(|e| plot_err(path, e))?;
            }
        }
        root.present().map_err(|e| plot_err(path, e))?;
    }
    let img = RgbImage::from_raw(w, h, buf)
        .ok_or_else(|| plot_err(path, "the chart's buffer has another size"))?;
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(|e| ExperimentError::io(d, e))?;
    }
    save_png(img, path)
}

/// Bar charts of the tables as PNG (plotters, DejaVu Sans from the `dejavu` crate): Table I,
/// and detection on `test` and on `test-shifted` by training scenario and object size. The
/// bars are this run; black ticks are the paper's numbers. Returns paths relative to `dir`.
pub fn plots(dir: &Path, r: &DemoResults) -> Result<Vec<String>> {
    let mut out = Vec::new();
    let table1 =
        Bars {
            title: "Table I: annotation mAP@0.5 per training scenario".into(),
            groups: TRAIN_SCENARIOS
                .iter()
                .map(|s| s.name().to_string())
                .collect(),
            series: METHODS
                .iter()
                .enumerate()
                .map(|(mi, m)| {
                    let values =
                        TRAIN_SCENARIOS
                            .iter()
                            .map(|s| {
                                let ours = r
                                    .annotation_map
                                    .get(s.name())
                                    .and_then(|x| x.get(m.name()))
                                    .copied();
                                let paper = PAPER_TABLE_I
                                    .iter()
                                    .find(|p| p.0 == s.name())
                                    .map(|p| if mi == 0 { p.1 } else { p.2 });
                                (ours, paper)
                            })
                            .collect();
                    (m.name().to_string(), series_colour(*m), values)
                })
                .collect(),
        };
    let rel = "plots/table-1-annotation.png".to_string();
    bar_chart(&dir.join(&rel), &table1)?;
    out.push(rel);
    for (test, title) in [
        ("test", "Tables II-III: detection mAP@0.5 on test"),
        (
            "test-shifted",
            "Table IV: detection mAP@0.5 on test-shifted",
        ),
    ] {
        let mut groups = Vec::new();
        let mut cells: Vec<Vec<Cell>> = vec![Vec::new(); METHODS.len()];
        for s in TRAIN_SCENARIOS {
            for (zi, z) in SIZES.iter().enumerate() {
                groups.push(format!("{}\n{}", s.name(), crate::demo::size_name(*z)));
                for (mi, m) in METHODS.iter().enumerate() {
                    let ours = r
                        .detection_map
                        .get(test)
                        .and_then(|x| x.get(s.name()))
                        .and_then(|x| x.get(m.name()))
                        .and_then(|x| x.get(crate::demo::size_name(*z)))
                        .copied();
                    let paper = paper_detection(test, s.name(), *m).map(|p| p[zi]);
                    cells[mi].push((ours, paper));
                }
            }
        }
        let bars = Bars {
            title: title.into(),
            groups,
            series: METHODS
                .iter()
                .zip(cells)
                .map(|(m, v)| (m.name().to_string(), series_colour(*m), v))
                .collect(),
        };
        let rel = format!("plots/detection-{test}.png");
        bar_chart(&dir.join(&rel), &bars)?;
        out.push(rel);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn results(ours_big_constrained: f64) -> DemoResults {
        let det = |d: f64, o: f64| {
            serde_json::json!({
                "distance-based": {"small": d, "medium": d, "big": d},
                "ours": {"small": o, "medium": o, "big": o},
            })
        };
        let mut test = serde_json::json!({
            "constrained": det(40.0, 50.0),
            "from-afar": det(40.0, 50.0),
            "with-distractors": det(10.0, 50.0),
        });
        test["constrained"]["ours"]["big"] = ours_big_constrained.into();
        serde_json::from_value(serde_json::json!({
            "config": {
                "out": "x", "quick": true, "seed": 0, "threads": 1,
                "mutual_gaze_model": "m", "hand_selection_model": "h",
            },
            "annotation_map": {
                "constrained": {"distance-based": 80.0, "ours": 90.0},
                "from-afar": {"distance-based": 60.0, "ours": 90.0},
                "with-distractors": {"distance-based": 0.0, "ours": 90.0},
            },
            "detection_map": {
                "test": test,
                "test-shifted": {
                    "from-afar": det(40.0, 50.0),
                    "with-distractors": det(10.0, 50.0),
                },
            },
            "sequences": [],
            "timings_s": {},
        }))
        .unwrap()
    }

    #[test]
    fn the_gap_check_lists_the_papers_claims_and_the_cells_that_miss() {
        // The paper's cells with a gap over 5: the three of Table I, big objects from the
        // constrained set, medium and big from afar, all three sizes with distractors, and on
        // the shifted set all sizes from afar and with distractors.
        let cells = gap_cells(&results(60.0));
        assert_eq!(cells.len(), 15, "{cells:?}");
        assert!(cells.iter().all(GapCell::ours_ahead));
        assert!(!cells.iter().any(|c| c.cell == "test, from-afar, small"));
        // Ahead by less than the margin is a tie, not agreement.
        let cells = gap_cells(&results(39.0));
        let behind: Vec<&str> = cells
            .iter()
            .filter(|c| !c.ours_ahead())
            .map(|c| c.cell.as_str())
            .collect();
        assert_eq!(behind, ["test, constrained, big"]);
        let md = gap_markdown(&cells);
        assert!(md.contains("in 14 of the 15 cells"), "{md}");
        assert!(md.contains("1 ties (within 5 points), 0 behind."), "{md}");
        assert!(
            md.contains(
                "- test, constrained, big: tie: baseline 40.0, ours 39.0 (paper 58.5 and 80.7)"
            ),
            "{md}"
        );
        let cells = gap_cells(&results(44.9));
        assert_eq!(cells.iter().filter(|c| c.ours_ahead()).count(), 14);
        let cells = gap_cells(&results(45.0));
        assert_eq!(cells.iter().filter(|c| c.ours_ahead()).count(), 15);
        // Ours at 50 (60 for big, constrained) against the paper's cells: those more than 10
        // under, with nothing measured about them in this fixture.
        let below = below_paper(&results(60.0));
        assert_eq!(
            below,
            [
                "test, constrained, small: ours 50.0, the paper 72.4",
                "test, constrained, medium: ours 50.0, the paper 65.4",
                "test, constrained, big: ours 60.0, the paper 80.7",
                "test, from-afar, medium: ours 50.0, the paper 63.9",
                "test, from-afar, big: ours 50.0, the paper 74.6",
                "test, with-distractors, big: ours 50.0, the paper 66.8",
                "test-shifted, from-afar, medium: ours 50.0, the paper 72.2",
                "test-shifted, from-afar, big: ours 50.0, the paper 74.8",
            ]
        );
        // With the ceiling and the recall measured, each line says what they show.
        let mut r = results(60.0);
        // A row of Table II (`test`, trained on constrained) per size.
        let set_row = |r: &mut DemoResults, name: &str, cells: [(&str, f64); 3]| {
            r.detection_map
                .get_mut("test")
                .unwrap()
                .get_mut("constrained")
                .unwrap()
                .insert(
                    name.into(),
                    cells.iter().map(|(k, v)| ((*k).to_string(), *v)).collect(),
                );
        };
        set_row(
            &mut r,
            TRUTH_BOXES,
            [("small", 80.0), ("medium", 52.0), ("big", 61.0)],
        );
        r.proposal_recall
            .entry("test".into())
            .or_default()
            .insert("big".into(), 97.5);
        let below = below_paper(&r);
        assert!(
            below[0].ends_with("with the true boxes of the same frames 80.0 (better annotation would close part of it)"),
            "{below:?}"
        );
        assert!(
            below[2].ends_with("with the true boxes of the same frames 61.0 (the annotation is not what is short: the detector is); proposal recall 97.5 %"),
            "{below:?}"
        );
        // The camera experiment: a still camera's ceiling well above the following camera's
        // says the camera is part of it, one near it says it is not; and it is a table row.
        set_row(
            &mut r,
            TRUTH_BOXES_STILL,
            [("small", 81.0), ("medium", 52.0), ("big", 85.0)],
        );
        let below = below_paper(&r);
        assert!(
            below[0].contains(
                "seen by a still camera 81.0 (the following camera is not what is short)"
            ),
            "{below:?}"
        );
        assert!(
            below[2].contains("seen by a still camera 85.0 (the camera that follows the object is part of what is short); proposal recall 97.5 %"),
            "{below:?}"
        );
        let rows: Vec<String> = tables(&r)
            .iter()
            .flat_map(|t| t.rows.iter().map(|row| row.join(" | ")))
            .collect();
        assert!(
            rows.iter().any(|row| row
                == "constrained | truth boxes, still camera | 81.0 (–) | 52.0 (–) | 85.0 (–)"),
            "{rows:?}"
        );
        let cells = gap_cells(&results(35.0));
        let md = gap_markdown(&cells);
        assert!(md.contains("0 ties (within 5 points), 1 behind."), "{md}");
        assert!(
            md.contains("- test, constrained, big: behind: baseline 40.0, ours 35.0"),
            "{md}"
        );
    }

    #[test]
    fn over_seeds_a_cell_is_ahead_only_when_every_seed_is_and_tables_give_the_spread() {
        // test, constrained, big: baseline 40; ours 60, 45 and 44 over three seeds.
        let rs = [results(60.0), results(45.0), results(44.0)];
        let gaps = seed_gaps(&rs);
        assert_eq!(gaps.len(), 15);
        let big = gaps
            .iter()
            .find(|c| c.cell == "test, constrained, big")
            .unwrap();
        assert_eq!(big.runs, vec![(40.0, 60.0), (40.0, 45.0), (40.0, 44.0)]);
        assert_eq!(big.verdict(), Verdict::Tie);
        assert_eq!(
            seed_gaps(&rs[..2])
                .iter()
                .filter(|c| c.verdict() == Verdict::Ahead)
                .count(),
            15
        );
        let (summary, lines) = seed_gap_text(&gaps);
        assert!(
            summary.contains("in every seed in 14 of the 15 cells"),
            "{summary}"
        );
        assert!(summary.contains("1 ties"), "{summary}");
        assert_eq!(lines.len(), 1);
        assert!(
            lines[0].contains("40.0 / 60.0, 40.0 / 45.0, 40.0 / 44.0"),
            "{lines:?}"
        );
        let behind = seed_gaps(&[results(30.0), results(35.0)]);
        let big = behind
            .iter()
            .find(|c| c.cell == "test, constrained, big")
            .unwrap();
        assert_eq!(big.verdict(), Verdict::Behind);
        // Mean, sample standard deviation and range: 60, 45, 44 -> 49.7 ± 9.0 [44.0-60.0].
        let t = seed_tables(&rs);
        let table2 = &t[1];
        assert!(table2.title.contains("over the seeds"), "{}", table2.title);
        let ours = table2.rows.iter().find(|r| r[1] == "ours").unwrap();
        assert_eq!(ours[4], "49.7 ± 9.0 [44.0–60.0] (80.7)");
        assert_eq!(mean_spread(&[]), "–");
    }
}
