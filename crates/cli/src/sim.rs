//! `socialteach sim`: write simulated teaching sessions.

use std::path::PathBuf;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use socialteach_experiment::sessions::{write_sim_sessions, SimSessions};

use crate::Failure;

#[derive(Args)]
pub struct SimArgs {
    /// constrained, from-afar, with-distractors, test or test-shifted.
    #[arg(long)]
    scenario: String,
    /// `all` or a comma-separated list of YCB names (025_mug,011_banana,...).
    #[arg(long, default_value = "all")]
    objects: String,
    /// Frames per sequence (default: 300, or 100 for the test scenarios).
    #[arg(long)]
    frames: Option<usize>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder; one session per object is written in OUT/OBJECT.
    #[arg(long)]
    out: PathBuf,
    /// Also write OUT/preview.png, a picture sheet of the first sequence.
    #[arg(long)]
    preview: bool,
}

pub fn run(a: SimArgs) -> Result<(), Failure> {
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix:>24} [{bar:30}] {pos}/{len} frames, {elapsed} (eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let written = write_sim_sessions(
        &SimSessions {
            scenario: &a.scenario,
            objects: &a.objects,
            frames: a.frames,
            seed: a.seed,
            out: &a.out,
            preview: a.preview,
        },
        &mut |object, done, total| {
            bar.set_length(total as u64);
            bar.set_prefix(object.to_string());
            bar.set_position(done as u64);
        },
    )?;
    bar.finish_and_clear();
    if let Some(path) = &written.preview {
        eprintln!("preview: {}", path.display());
    }
    outln!(
        "{}",
        serde_json::to_string_pretty(&written.sessions).unwrap_or_default()
    );
    Ok(())
}
