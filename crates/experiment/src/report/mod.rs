//! The demo's report: the paper's four tables side by side with the paper's numbers
//! (Markdown and HTML), a strip of annotated example frames per scenario and method, and the
//! timings. In three files: `tables` (the tables, the gap check, the seeds page), `plots` (the
//! bar and line charts) and `pages` (the Markdown and HTML pages); the pictures of frames are
//! [`crate::frames`]'.

use std::fmt::Write as _;
use std::path::Path;

use image::RgbImage;

use crate::demo::{DemoResults, METHODS, SIZES, TRAIN_SCENARIOS, TRUTH_BOXES, TRUTH_BOXES_STILL};
use crate::frames::save_png;
use crate::{ExperimentError, Result};
use socialteach_pipeline::teach::Method;

mod pages;
mod plots;
mod tables;

pub use pages::*;
pub use plots::*;
pub use tables::*;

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
