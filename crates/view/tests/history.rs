#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! The strip charts' history in the view's snapshots: the last HISTORY_S seconds, at most
//! HISTORY_FRAMES frames, started again when the frames' time goes back, with each frame's
//! eye contact and best detection.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use socialteach_types::{BBox, DepthImage, Detection, Frame, Intrinsics, Label, Rgb8Image};
use socialteach_view::{ViewServer, HISTORY_FRAMES, HISTORY_S};

mod common;
use common::step_with;

fn frame_at(id: u64, t: f64) -> Frame {
    let rgb = Rgb8Image::new(64, 48);
    let depth = DepthImage::from_metres(64, 48, vec![1.0; 64 * 48]).unwrap();
    let k = Intrinsics {
        width: 64,
        height: 48,
        cx: 32.0,
        cy: 24.0,
        ..Intrinsics::default()
    };
    Frame::new(id, t, rgb, depth, k).unwrap()
}

/// `/state.json` once it is frame `id`'s.
fn state_of(addr: std::net::SocketAddr, id: u64) -> serde_json::Value {
    let start = Instant::now();
    loop {
        let mut s = TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        s.write_all(b"GET /state.json HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
            .unwrap();
        let mut out = Vec::new();
        let _ = s.read_to_end(&mut out);
        let text = String::from_utf8_lossy(&out).into_owned();
        let body = text.split("\r\n\r\n").nth(1).unwrap_or_default();
        if let Ok(v) = serde_json::from_str::<serde_json::Value>(body) {
            if v["frame"] == id {
                return v;
            }
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "no snapshot of frame {id}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn det(label: &str, score: f64) -> Detection {
    Detection {
        bbox: BBox::new(1.0, 1.0, 10.0, 10.0).unwrap(),
        label: Label::new(label).unwrap(),
        score,
    }
}

#[test]
fn the_strip_charts_hold_the_last_seconds_and_start_again_with_a_new_sequence() {
    let view = ViewServer::start("127.0.0.1:0", false, 1.5).unwrap();
    let sink = view.sink();
    // 10 frames a second for 30 s: the last 20 s are kept (201 frames, t from 9.9 to 29.9).
    for i in 0..300u64 {
        let dets = if i % 2 == 0 {
            vec![det("mug", 0.2), det("ball", 0.5 + i as f64 / 1000.0)]
        } else {
            vec![]
        };
        // Snapshots are made at most MAX_SNAPSHOTS_PER_S times a second; the charts' points
        // of every frame, and the last frame's snapshot once that time has passed.
        if i == 299 {
            std::thread::sleep(Duration::from_millis(100));
        }
        step_with(sink, &frame_at(i, i as f64 / 10.0), &dets);
    }
    let s = state_of(view.addr(), 299);
    assert_eq!(s["history"]["span_s"], HISTORY_S);
    let points = s["history"]["points"].as_array().unwrap();
    assert_eq!(points.len(), 201, "{}", points.len());
    let t0 = points[0][0].as_f64().unwrap();
    assert!((t0 - 9.9).abs() < 1e-9, "{t0}");
    // No cues: no eye-contact probability or timer; the best of each frame's detections.
    let last = &points[points.len() - 1];
    assert!(last[1].is_null() && last[2].is_null());
    assert!(
        last[3].is_null() && last[4].is_null(),
        "frame 299 had no detection"
    );
    let before = &points[points.len() - 2];
    assert_eq!(before[3], "ball");
    assert!(
        (before[4].as_f64().unwrap() - 0.798).abs() < 1e-6,
        "{before}"
    );

    // 100 frames a second: HISTORY_FRAMES bounds the points before HISTORY_S does.
    for i in 0..(2 * HISTORY_FRAMES as u64) {
        if i + 1 == 2 * HISTORY_FRAMES as u64 {
            std::thread::sleep(Duration::from_millis(100));
        }
        step_with(sink, &frame_at(1000 + i, 30.0 + i as f64 / 100.0), &[]);
    }
    let id = 1000 + 2 * HISTORY_FRAMES as u64 - 1;
    let s = state_of(view.addr(), id);
    assert_eq!(
        s["history"]["points"].as_array().unwrap().len(),
        HISTORY_FRAMES
    );

    // The next sequence (its frames numbered from 0 again, its time from 0) starts the charts
    // again, and its first frame's snapshot is made at once.
    step_with(sink, &frame_at(0, 0.0), &[det("mug", 0.9)]);
    let s = state_of(view.addr(), 0);
    let points = s["history"]["points"].as_array().unwrap();
    assert_eq!(points.len(), 1);
    assert_eq!(points[0][3], "mug");
}
