//! `socialteach demo`: the paper's experiment on the simulator, with its report.

use std::path::PathBuf;
use std::sync::Mutex;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use socialteach_experiment::demo::{self, DemoConfig, Progress, TRAIN_SCENARIOS};
use socialteach_pipeline::machine::Transition;

use crate::Failure;

#[derive(Args)]
pub struct DemoArgs {
    /// A reduced run (3 objects, shorter sequences) for a quick check; under a minute.
    #[arg(long)]
    quick: bool,
    /// Output folder (sessions, report, datasets, models).
    #[arg(long, default_value = "demo-out")]
    out: PathBuf,
    #[arg(long, default_value_t = 0, conflicts_with = "seeds")]
    seed: u64,
    /// Several seeds one after the other (e.g. 0,1,2), each into OUT/seed-N with its own
    /// report; OUT/seeds.md holds the tables' mean and spread and the gap check over all.
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    seeds: Option<Vec<u64>>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Mutual-gaze model (default: the shipped models/mutual-gaze.json, built into the binary).
    #[arg(long)]
    mutual_gaze: Option<PathBuf>,
    /// Hand-selection model (default: the shipped models/hand-selection.json).
    #[arg(long)]
    hand_selection: Option<PathBuf>,
    /// Sense-of-agency mode: every robot reaction (speech, looking at or away from the
    /// teacher) comes this many seconds after its cause; the event logs record when.
    #[arg(long, default_value_t = 0.0)]
    reaction_delay: f64,
    /// Break eye contact for 1 s after this many seconds of it while engaged (3-4 s is usual).
    #[arg(long)]
    gaze_aversion: Option<f64>,
    /// Write every frame the robots saw, and the test sets, as sessions under OUT/sessions
    /// (PNG colour, depth and mask: about 0.8 MB a frame, 15 GB at the paper's scale).
    /// Without it the truth of every frame is kept, the frames are not.
    #[arg(long)]
    keep_frames: bool,
    /// Other sizes than the paper's, for experiments on the number of frames:
    /// SEQUENCE,COLLECT,TEST frames (the paper's: 300,250,100).
    #[arg(long, value_parser = demo::DemoSizes::parse)]
    sizes: Option<demo::DemoSizes>,
    /// The camera experiment: a second ceiling in Tables II and IV, the true boxes of the same
    /// constrained frames seen by a still camera instead of the one that follows the object
    /// (renders those sequences once more: about a sixth more time).
    #[arg(long)]
    still_ceiling: bool,
    /// Show the run live in a browser at ADDR (IP:PORT; default 127.0.0.1 and a free port,
    /// printed at start; only that address listens): one sequence at a time, the enrolment,
    /// each lesson with its state machine, eye contact and collected boxes, then the test
    /// frames with a detector's boxes. The page is served while the demo runs.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:0")]
    view: Option<String>,
}

/// The progress bars, and the view the run is shown on.
struct Bars<'a>(
    Mutex<Option<ProgressBar>>,
    Option<&'a (dyn socialteach_pipeline::live::transport::Sink + Send + Sync)>,
);

impl Progress for Bars<'_> {
    fn stage(&self, name: &str, len: usize) {
        let pb = ProgressBar::new(len as u64);
        if let Ok(s) = ProgressStyle::with_template("{msg:>16} [{bar:30}] {pos}/{len} {elapsed}") {
            pb.set_style(s.progress_chars("=> "));
        }
        pb.set_message(name.to_string());
        if let Ok(mut b) = self.0.lock() {
            *b = Some(pb);
        }
    }
    fn tick(&self) {
        if let Ok(b) = self.0.lock() {
            if let Some(b) = b.as_ref() {
                b.inc(1);
            }
        }
    }
    fn done(&self) {
        if let Ok(mut b) = self.0.lock() {
            if let Some(b) = b.take() {
                b.finish();
            }
        }
    }
    fn view(&self) -> Option<&(dyn socialteach_pipeline::live::transport::Sink + Sync)> {
        self.1.map(|s| s as _)
    }
}

fn trace_text(t: &[Transition]) -> String {
    t.iter()
        .map(|x| {
            format!(
                "{:7.2} s  {:>14} -> {:<14} {}\n",
                x.t_s, x.from, x.to, x.why
            )
        })
        .collect()
}

pub fn run(a: DemoArgs) -> Result<(), Failure> {
    let threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    for m in [&a.mutual_gaze, &a.hand_selection].into_iter().flatten() {
        if !m.is_file() {
            return Err(Failure::bad_input(format!(
                "{} not found: pass the path of a model file (scripts/train_social_models.sh makes them), or leave --mutual-gaze / --hand-selection out for the shipped ones",
                m.display()
            )));
        }
    }
    let config = DemoConfig {
        out: a.out.clone(),
        quick: a.quick,
        seed: a.seed,
        threads,
        mutual_gaze_model: a.mutual_gaze,
        hand_selection_model: a.hand_selection,
        reaction_delay_s: a.reaction_delay,
        gaze_aversion_s: a.gaze_aversion,
        keep_frames: a.keep_frames,
        sizes: a.sizes,
        still_ceiling: a.still_ceiling,
    };
    socialteach_types::params::ParamGuard::check(&config)?;
    let view = a
        .view
        .as_deref()
        .map(|addr| crate::live::start_view(addr, false))
        .transpose()?;
    let sink = view.as_ref().map(|v| v.sink());
    let Some(seeds) = a.seeds.clone() else {
        one(&config, sink)?;
        return Ok(());
    };
    let timer = std::time::Instant::now();
    let mut results = Vec::new();
    let mut runs = Vec::new();
    for &seed in &seeds {
        let dir = format!("seed-{seed}");
        outln!("seed {seed} -> {}", a.out.join(&dir).display());
        let c = DemoConfig {
            out: a.out.join(&dir),
            seed,
            ..config.clone()
        };
        results.push(one(&c, sink)?);
        runs.push((seed, dir));
    }
    socialteach_experiment::report::write_seeds(&a.out, &results, &runs)?;
    for t in socialteach_experiment::report::seed_tables(&results) {
        outln!("{}\n", t.markdown_text());
    }
    let (summary, lines) = socialteach_experiment::report::seed_gap_text(
        &socialteach_experiment::report::seed_gaps(&results),
    );
    outln!("gap check over the seeds: {summary}");
    for l in lines {
        outln!("  {l}");
    }
    outln!(
        "report: {} ({:.0} s; {} on disk)",
        a.out.join("seeds.md").display(),
        timer.elapsed().as_secs_f64(),
        human_bytes(dir_bytes(&a.out))
    );
    Ok(())
}

/// One seed's demo into `config.out`, with its report (and shown on `view`).
fn one(
    config: &DemoConfig,
    view: Option<&(dyn socialteach_pipeline::live::transport::Sink + Send + Sync)>,
) -> Result<demo::DemoResults, Failure> {
    let out = &config.out;
    let timer = std::time::Instant::now();
    let bars = Bars(Mutex::new(None), view);
    let r = demo::run(config, &bars)?;
    // Example traces: the first object of each scenario, ours.
    let mut traces = Vec::new();
    let first = r
        .sequences
        .first()
        .map(|s| s.object.clone())
        .unwrap_or_default();
    for s in TRAIN_SCENARIOS {
        let dir = out
            .join("sequences")
            .join(s.name())
            .join(&first)
            .join(socialteach_pipeline::teach::Method::Ours.name());
        let t = std::fs::read_to_string(dir.join("trace.json"))?;
        let tr: Vec<Transition> =
            serde_json::from_str(&t).map_err(|e| Failure::other(e.to_string()))?;
        traces.push((format!("{} / {first}", s.name()), trace_text(&tr)));
    }
    let strips: Vec<(String, String, String)> = r
        .strips
        .iter()
        .map(|s| (s.scenario.clone(), s.method.clone(), s.path.clone()))
        .collect();
    let plots = socialteach_experiment::report::plots(out, &r)?;
    socialteach_experiment::report::write(out, &r, &strips, &plots, &traces)?;
    for t in socialteach_experiment::report::tables(&r) {
        outln!("{}\n", t.markdown_text());
    }
    let cells = socialteach_experiment::report::gap_cells(&r);
    outln!(
        "gap check: {}",
        socialteach_experiment::report::gap_summary(&cells)
    );
    for c in cells.iter().filter(|c| !c.ours_ahead()) {
        let what = match c.verdict() {
            socialteach_experiment::report::Verdict::Tie => "tie",
            socialteach_experiment::report::Verdict::Behind => "behind",
            _ => "no result",
        };
        match c.run {
            Some((d, o)) => outln!("  {what} in {}: baseline {d:.1}, ours {o:.1}", c.cell),
            None => outln!("  {what} in {}", c.cell),
        }
    }
    outln!(
        "report: {} and {} ({:.0} s; {} on disk)",
        out.join("report.md").display(),
        out.join("report.html").display(),
        timer.elapsed().as_secs_f64(),
        human_bytes(dir_bytes(out))
    );
    Ok(r)
}

/// Bytes of the files under `dir`.
fn dir_bytes(dir: &std::path::Path) -> u64 {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    entries
        .flatten()
        .map(|e| match e.file_type() {
            Ok(t) if t.is_dir() => dir_bytes(&e.path()),
            Ok(t) if t.is_file() => e.metadata().map_or(0, |m| m.len()),
            _ => 0,
        })
        .sum()
}

fn human_bytes(b: u64) -> String {
    if b >= 1 << 30 {
        format!("{:.1} GB", b as f64 / f64::from(1u32 << 30))
    } else {
        format!("{:.0} MB", b as f64 / f64::from(1u32 << 20))
    }
}
