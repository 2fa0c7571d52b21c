#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The face look's head pose and gaze against their numpy reference
//! (`oracles/gaze/face_look.py`: Horn's quaternion method for the rotation, the same gaze
//! formulas) on 40 faces of the canonical face turned, scaled, shifted and noised.

use socialteach_social::face_look::{head_rotation, look_gaze};
use socialteach_social::FaceLookParams;
use socialteach_types::FaceLook;

#[test]
fn rotation_and_gaze_equal_the_numpy_reference() {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/face_look_oracle.json"),
    )
    .unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let params = FaceLookParams {
        eye_yaw_deg: v["params"]["eye_yaw_deg"].as_f64().unwrap(),
        eye_pitch_deg: v["params"]["eye_pitch_deg"].as_f64().unwrap(),
        pitch_offset_deg: v["params"]["pitch_offset_deg"].as_f64().unwrap(),
        ..FaceLookParams::default()
    };
    let cases = v["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 40);
    let num = |x: &serde_json::Value| x.as_f64().unwrap();
    for (n, c) in cases.iter().enumerate() {
        let mut mesh = vec![[f32::NAN; 3]; 478];
        for (i, p) in c["points"].as_object().unwrap() {
            let p = p.as_array().unwrap();
            mesh[i.parse::<usize>().unwrap()] = [0, 1, 2].map(|k| num(&p[k]) as f32);
        }
        let r = head_rotation(&mesh).unwrap_or_else(|| panic!("face {n}: no rotation"));
        for (i, row) in r.iter().enumerate() {
            for (j, &x) in row.iter().enumerate() {
                let want = num(&c["rotation"][i][j]);
                assert!(
                    (f64::from(x) - want).abs() < 1e-5,
                    "face {n}: R[{i}][{j}] {x} vs {want}"
                );
            }
        }
        let eyes = c["eyes"].as_array().unwrap();
        let eye = |e: usize| [0, 1, 2, 3].map(|k| num(&eyes[e][k]) as f32);
        // The gaze from the reference's rotation (as f32), so that the two parts are held
        // apart.
        let reference = [0, 1, 2].map(|i| [0, 1, 2].map(|j| num(&c["rotation"][i][j]) as f32));
        let g = look_gaze(
            &FaceLook {
                camera_from_head: reference,
                eyes: [eye(0), eye(1)],
            },
            &params,
        )
        .unwrap();
        let close = |a: f64, b: &serde_json::Value, what: &str| {
            assert!(
                (a - num(b)).abs() < 1e-4,
                "face {n}: {what} {a} vs {}",
                num(b)
            );
        };
        close(g.angle_deg, &c["angle_deg"], "angle");
        close(g.yaw_deg, &c["yaw_pitch"][0], "yaw");
        close(g.pitch_deg, &c["yaw_pitch"][1], "pitch");
        close(g.head_angle_deg, &c["head_angle_deg"], "head angle");
        close(g.head_yaw_deg, &c["head_yaw_pitch"][0], "head yaw");
        close(g.head_pitch_deg, &c["head_yaw_pitch"][1], "head pitch");
        for k in 0..3 {
            close(g.direction[k], &c["direction"][k], "direction");
        }
    }
}
