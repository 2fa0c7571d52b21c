//! `socialteach sim`: write simulated teaching sessions.

use std::path::PathBuf;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use socialteach_sim::objects::{self, ObjectModel};
use socialteach_sim::{simulate, Scenario, SimConfig};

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

fn parse_objects(list: &str) -> Result<Vec<ObjectModel>, Failure> {
    if list == "all" {
        return Ok(objects::OBJECTS.to_vec());
    }
    list.split(',')
        .map(|n| {
            objects::by_name(n.trim()).ok_or_else(|| {
                Failure::bad_input(socialteach_sim::SimError::Object(n.into()).to_string())
            })
        })
        .collect()
}

pub fn run(a: SimArgs) -> Result<(), Failure> {
    let scenario: Scenario = a
        .scenario
        .parse()
        .map_err(|e: socialteach_sim::SimError| Failure::bad_input(e.to_string()))?;
    let objs = parse_objects(&a.objects)?;
    let frames = a.frames.unwrap_or_else(|| scenario.default_frames());
    if frames == 0 {
        return Err(Failure::bad_input("--frames must be at least 1".into()));
    }
    std::fs::create_dir_all(&a.out)
        .map_err(|e| Failure::other(format!("{}: {e}", a.out.display())))?;
    let bar = ProgressBar::new((frames * objs.len()) as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix:>24} [{bar:30}] {pos}/{len} frames, {elapsed} (eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let mut summaries = Vec::new();
    for (i, obj) in objs.iter().enumerate() {
        bar.set_prefix(obj.name);
        let cfg = SimConfig {
            scenario,
            object: *obj,
            frames,
            seed: a.seed.wrapping_add(i as u64),
        };
        let dir = a.out.join(obj.name);
        let done = (i * frames) as u64;
        let s =
            simulate(&cfg, &dir, &mut |n| bar.set_position(done + n as u64)).map_err(
                |e| match e {
                    socialteach_sim::SimError::Write(w) => Failure::other(w.to_string()),
                    other => Failure::bad_input(other.to_string()),
                },
            )?;
        summaries.push(s);
    }
    bar.finish_and_clear();
    if a.preview {
        let first = a.out.join(objs[0].name);
        let session = socialteach_formats::session::Session::open(&first)?;
        let n = session.len();
        let picks: Vec<usize> = (0..4).map(|k| (k * (n - 1)) / 3).collect();
        let sheet = socialteach_sim::preview::sheet(&session, &picks)?;
        let path = a.out.join("preview.png");
        socialteach_formats::images::write_rgb_png(&path, &sheet)?;
        eprintln!("preview: {}", path.display());
    }
    outln!(
        "{}",
        serde_json::to_string_pretty(&summaries).unwrap_or_default()
    );
    Ok(())
}
