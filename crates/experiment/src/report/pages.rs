//! The report's pages: `report.md` and `report.html`.

use super::*;

/// The report's sentence on the camera experiment's row, when the run has it.
pub(super) fn still_note(r: &DemoResults) -> &'static str {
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
pub(super) fn profile_rows(r: &DemoResults) -> (f64, Vec<(String, f64, f64)>) {
    let total: f64 = r.profile_s.values().sum();
    let mut rows: Vec<(String, f64, f64)> = r
        .profile_s
        .iter()
        .map(|(k, v)| (k.clone(), *v, 100.0 * v / total.max(1e-12)))
        .collect();
    rows.sort_by(|a, b| b.1.total_cmp(&a.1));
    (total, rows)
}
