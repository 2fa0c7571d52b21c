//! The tables: the paper's beside this run's, the gap check, over seeds, and the seeds page.

use super::*;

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

pub(super) fn paper_detection(test: &str, scenario: &str, m: Method) -> Option<[f64; 3]> {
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
pub(super) fn sizes(r: &DemoResults) -> String {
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
pub(super) fn gap_text(cells: &[GapCell]) -> (String, Vec<String>) {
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
pub(super) fn gap_markdown(cells: &[GapCell]) -> String {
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

pub(super) fn fmt(v: Option<f64>) -> String {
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

    pub(super) fn markdown(&self) -> String {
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

    pub(super) fn html(&self) -> String {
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

pub(super) fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// One number of the tables: an annotation mAP or a detection mAP.
#[derive(Clone, Copy, Debug)]
pub(super) enum Key<'a> {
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

pub(super) fn lookup(r: &DemoResults, k: Key<'_>) -> Option<f64> {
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
pub(super) fn mean_spread(v: &[f64]) -> String {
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
pub(super) fn tables_of(value: &dyn Fn(Key<'_>) -> String, shape: &DemoResults) -> Vec<Table> {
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
pub(super) fn verdict_over(runs: &[(f64, f64)]) -> Verdict {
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
