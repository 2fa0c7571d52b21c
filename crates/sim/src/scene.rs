//! Scenarios, the teacher's behaviour, and the per-frame loop that writes a session.

use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;
use serde_json::json;
use socialteach_formats::coco::{CocoAnnotation, CocoCategory, CocoGroundTruth, CocoImage};
use socialteach_formats::session::SessionWriter;
use socialteach_types::{BBox, DepthImage, Frame, Intrinsics, Mask, Rgb8Image, Skeleton};

use crate::geom::{v3, Rot, V3};
use crate::objects::{self, ObjectModel};
use crate::people::{observe, DetectorModel, Joints, Person, Pose};
use crate::render::{
    background, background_into, render_into, Buffers, Environment, Primitive, SurfaceId,
};
use crate::{faces, Result, SimError};

/// Frames per second of simulated time (the paper's acquisition rate).
pub const FPS: f64 = 7.0;
/// Camera height above the floor, metres.
pub const CAMERA_HEIGHT: f64 = 1.35;
const ID_OBJECT: SurfaceId = 1;
const ID_PROP: SurfaceId = 2;
const ID_TEACHER: SurfaceId = 10;

/// The simulated scenarios (the paper's three, and the two test sets).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scenario {
    /// Teacher alone, object at 0.5-0.65 m and the closest thing.
    Constrained,
    /// Teacher at about 2 m, object still the closest thing.
    FromAfar,
    /// Teacher at about 2 m with people and props between the camera and the teacher, and
    /// behind.
    WithDistractors,
    /// The constrained conditions, for detector evaluation.
    Test,
    /// Another background, lighting and distance: a second, shifted test set.
    TestShifted,
}

impl std::str::FromStr for Scenario {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self> {
        Ok(match s {
            "constrained" => Scenario::Constrained,
            "from-afar" => Scenario::FromAfar,
            "with-distractors" => Scenario::WithDistractors,
            "test" => Scenario::Test,
            "test-shifted" => Scenario::TestShifted,
            other => return Err(SimError::Scenario(other.into())),
        })
    }
}

impl Scenario {
    /// The scenario's name on the command line and in reports.
    pub fn name(&self) -> &'static str {
        match self {
            Scenario::Constrained => "constrained",
            Scenario::FromAfar => "from-afar",
            Scenario::WithDistractors => "with-distractors",
            Scenario::Test => "test",
            Scenario::TestShifted => "test-shifted",
        }
    }

    /// Frames per sequence in the paper's protocol.
    pub fn default_frames(&self) -> usize {
        match self {
            Scenario::Test | Scenario::TestShifted => 100,
            _ => 300,
        }
    }

    /// Teacher distance range (metres, body).
    fn teacher_distance(&self) -> (f64, f64) {
        match self {
            Scenario::Constrained | Scenario::Test => (0.9, 1.05),
            Scenario::FromAfar | Scenario::WithDistractors => (2.0, 2.3),
            Scenario::TestShifted => (1.2, 1.4),
        }
    }
}

/// One sequence to simulate.
#[derive(Clone, Debug)]
pub struct SimConfig {
    /// Its scenario.
    pub scenario: Scenario,
    /// The object the teacher holds.
    pub object: ObjectModel,
    /// Frames.
    pub frames: usize,
    /// Seed.
    pub seed: u64,
}

/// What a written sequence contains.
#[derive(Clone, Debug, Serialize)]
pub struct SimSummary {
    /// Its scenario.
    pub scenario: Scenario,
    /// The object.
    pub object: String,
    /// Frames.
    pub frames: usize,
    /// Frames where the object is in view.
    pub frames_with_object: usize,
    /// Frames where the teacher looks at the camera.
    pub eye_contact_frames: usize,
    /// Frames where something other than the teacher is nearer than the object.
    pub frames_distractor_closer: usize,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
enum Gaze {
    Camera,
    Object,
    Away,
}

/// The teacher's gaze phases, in frames. Eye-contact phases last 0.5-4 s.
fn gaze_timeline(frames: usize, rng: &mut impl Rng) -> Vec<Gaze> {
    let secs = |rng: &mut dyn rand::RngCore, lo: f64, hi: f64| {
        ((rng.random_range(lo..hi) * FPS).round() as usize).max(1)
    };
    let mut out = Vec::with_capacity(frames);
    // Approach looking around, then the eye contact that engages the robot.
    let first_away = secs(rng, 0.8, 1.5);
    out.extend(std::iter::repeat_n(Gaze::Away, first_away));
    // A teacher who wants the robot's attention holds eye contact until it reacts (the robot
    // engages after ~1.5 s): 2.2-3.2 s.
    out.extend(std::iter::repeat_n(Gaze::Camera, secs(rng, 2.2, 3.2)));
    continue_timeline(&mut out, frames, Gaze::Camera, rng);
    out
}

/// Extends `out` to `frames` phases from `last` (a Markov chain over the phases).
fn continue_timeline(out: &mut Vec<Gaze>, frames: usize, mut last: Gaze, rng: &mut impl Rng) {
    let secs = |rng: &mut dyn rand::RngCore, lo: f64, hi: f64| {
        ((rng.random_range(lo..hi) * FPS).round() as usize).max(1)
    };
    while out.len() < frames {
        let r: f64 = rng.random();
        let next = match last {
            Gaze::Camera => {
                if r < 0.8 {
                    Gaze::Object
                } else {
                    Gaze::Away
                }
            }
            Gaze::Object => {
                if r < 0.55 {
                    Gaze::Camera
                } else {
                    Gaze::Away
                }
            }
            Gaze::Away => {
                if r < 0.6 {
                    Gaze::Object
                } else {
                    Gaze::Camera
                }
            }
        };
        let n = match next {
            Gaze::Camera => secs(rng, 0.5, 4.0).max(4),
            Gaze::Object => secs(rng, 1.5, 5.0),
            Gaze::Away => secs(rng, 0.5, 2.0),
        };
        out.extend(std::iter::repeat_n(next, n));
        last = next;
    }
    out.truncate(frames);
}

fn environment(s: Scenario) -> Environment {
    match s {
        Scenario::TestShifted => Environment {
            wall_z: 3.6,
            wall_colour: [0.55, 0.62, 0.5],
            floor_y: CAMERA_HEIGHT,
            floor_colour: [0.35, 0.33, 0.4],
            light: v3(0.5, 0.6, 0.62).normalized(),
            ambient: 0.5,
            brightness: 0.75,
        },
        _ => Environment {
            wall_z: 4.5,
            wall_colour: [0.82, 0.8, 0.74],
            floor_y: CAMERA_HEIGHT,
            floor_colour: [0.55, 0.45, 0.35],
            light: v3(-0.3, 0.8, 0.52).normalized(),
            ambient: 0.4,
            brightness: 1.0,
        },
    }
}

fn people_for(s: Scenario) -> Vec<Person> {
    let mut v = vec![Person {
        name: "teacher".into(),
        surface: ID_TEACHER,
        scale: 1.0,
        skin: [0.86, 0.66, 0.55],
        hair: [0.25, 0.15, 0.08],
        shirt: [0.2, 0.35, 0.65],
        trousers: [0.18, 0.18, 0.22],
    }];
    if s == Scenario::WithDistractors {
        v.push(Person {
            name: "distractor-1".into(),
            surface: ID_TEACHER + 1,
            scale: 0.97,
            skin: [0.6, 0.45, 0.35],
            hair: [0.08, 0.06, 0.05],
            shirt: [0.7, 0.2, 0.2],
            trousers: [0.3, 0.3, 0.35],
        });
        v.push(Person {
            name: "distractor-2".into(),
            surface: ID_TEACHER + 2,
            scale: 1.03,
            skin: [0.92, 0.76, 0.66],
            hair: [0.6, 0.45, 0.2],
            shirt: [0.25, 0.55, 0.3],
            trousers: [0.35, 0.25, 0.2],
        });
    }
    v
}

/// Towards `target` from `from`.
fn dir(from: V3, target: V3) -> V3 {
    (target - from).normalized()
}

fn smooth(prev: V3, target: V3, alpha: f64) -> V3 {
    (prev * (1.0 - alpha) + target * alpha).normalized()
}

/// RealSense-like depth: per-pixel noise `sigma = 0.004 z^2` (the stereo relation
/// `sigma = z^2 * subpixel / (f B)` with 0.08 px subpixel, f = 385 px, B = 50 mm), holes at
/// depth edges and grazing surfaces, nothing nearer than 0.2 m or beyond 6 m.
pub(crate) fn sensor_depth(b: &Buffers, rng: &mut impl Rng) -> Vec<f32> {
    let (w, h) = (b.width as usize, b.height as usize);
    let mut out = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let z = b.depth[i];
            if !(0.2..=6.0).contains(&z) || b.incidence[i] < 0.12 {
                continue;
            }
            let mut edge = 0.0f32;
            for j in [i.wrapping_sub(1), i + 1, i.wrapping_sub(w), i + w] {
                if let Some(&zn) = b.depth.get(j) {
                    edge = edge.max((zn - z).abs());
                }
            }
            if edge > 0.05 + 0.02 * z && rng.random::<f32>() < 0.6 {
                continue;
            }
            let g: f32 = StandardNormal.sample(rng);
            out[i] = (z + 0.004 * z * z * g).max(0.0);
        }
    }
    out
}

/// Linear colour to 8-bit (gamma 2.2) with a little sensor noise.
fn sensor_rgb(b: &Buffers, rng: &mut impl Rng) -> Vec<u8> {
    let table = rgb_table();
    let mut out = vec![0u8; b.colour.len() * 3];
    for (o, c) in out.chunks_exact_mut(3).zip(&b.colour) {
        // One noise draw per pixel, split over the channels.
        let n = rng.random::<u32>();
        for k in 0..3 {
            let level = (c[k].clamp(0.0, 1.0) * RGB_STEPS as f32) as usize;
            o[k] = table[(level << 8) | ((n >> (k * 8)) & 0xff) as usize];
        }
    }
    out
}

/// Levels of linear colour the gamma curve is tabulated at.
const RGB_STEPS: usize = 4096;

/// The 8-bit value of each (level of linear colour, noise byte): gamma 2.2 plus the noise the
/// byte gives, in [-2.5, 2.5] sensor steps, rounded and clamped. A table (1 MB, made once) in
/// place of a lookup, a sum, a clamp and a conversion per channel; the same bytes.
fn rgb_table() -> &'static [u8] {
    static TABLE: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut t = Vec::with_capacity((RGB_STEPS + 1) << 8);
        for i in 0..=RGB_STEPS {
            let v = (i as f32 / RGB_STEPS as f32).powf(1.0 / 2.2) * 255.0;
            for b in 0..256u32 {
                let noise = b as f32 / 51.0 - 2.5;
                t.push((v + noise + 0.5).clamp(0.0, 255.0) as u8);
            }
        }
        t
    })
}

/// Where the simulated camera looks, degrees: azimuth positive to the image left, elevation
/// positive up (the gaze controller's convention). The camera turns about its optical centre.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Look {
    /// Azimuth.
    pub azimuth_deg: f64,
    /// Elevation.
    pub elevation_deg: f64,
}

impl Look {
    /// Camera-to-world rotation.
    pub fn rotation(&self) -> Rot {
        if *self == Look::default() {
            return Rot::IDENTITY;
        }
        Rot::yaw_pitch(
            -self.azimuth_deg.to_radians(),
            -self.elevation_deg.to_radians(),
        )
    }
}

/// One simulated frame: what the camera saw, the OpenPose view of it, and the exact truth.
#[derive(Clone, Debug)]
pub struct SimFrame {
    /// The camera frame.
    pub frame: Frame,
    /// The people as OpenPose would give them.
    pub skeletons: Vec<Skeleton>,
    /// The truth file's JSON (gaze phase, holding hand, people, face embeddings, object box).
    pub truth: serde_json::Value,
    /// The object's pixels.
    pub mask: Mask,
    /// The object's box and pixel area, when at least 30 pixels of it are in view.
    pub object: Option<(socialteach_types::BBox, usize)>,
}

/// A teaching sequence run frame by frame, so that a robot can take part: the camera looks
/// where it is told each frame, and the teacher looks at the object once they have named it.
/// [`simulate`] runs one with a still camera and writes it.
pub struct Teaching {
    scenario: Scenario,
    label: &'static str,
    frames: usize,
    k: Intrinsics,
    rng: rand::rngs::SmallRng,
    env: Environment,
    people: Vec<Person>,
    means: Vec<Vec<f64>>,
    teacher_x: f64,
    teacher_z: f64,
    right_hand: bool,
    gaze: Vec<Gaze>,
    model: DetectorModel,
    head: Vec<V3>,
    walk_phase: f64,
    away_side: f64,
    prims: Vec<Primitive>,
    /// The wall and floor seen from `backdrop_look`.
    backdrop: Buffers,
    backdrop_look: Look,
    /// The previous frame's look.
    last_look: Look,
    /// The frame being rendered (its memory reused frame after frame).
    canvas: Buffers,
    next: usize,
    named_at: Option<usize>,
    summary: SimSummary,
}

impl std::fmt::Debug for Teaching {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Teaching")
            .field("scenario", &self.scenario)
            .field("object", &self.label)
            .field("next", &self.next)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl Teaching {
    /// A teaching sequence of `config` (checked).
    pub fn new(config: &SimConfig) -> Result<Self> {
        if config.frames == 0 {
            return Err(SimError::NoFrames);
        }
        let k = Intrinsics::default();
        let s = config.scenario;
        let mut rng = rand::rngs::SmallRng::seed_from_u64(
            config.seed ^ (s as u64) << 32 ^ fnv(config.object.name),
        );
        let env = environment(s);
        let people = people_for(s);
        let means: Vec<Vec<f64>> = people
            .iter()
            .map(|p| faces::identity_mean(&p.name))
            .collect();
        let (dmin, dmax) = s.teacher_distance();
        let teacher_z = rng.random_range(dmin..dmax);
        let teacher_x = rng.random_range(-0.12..0.12);
        let right_hand = rng.random::<bool>();
        // People showing an object to someone stand a little to the side of the holding hand,
        // so the object comes in front of the onlooker (here about 0.13 m: the held object ends
        // up near the middle of the view while the body is off-centre).
        let teacher_x = 0.5 * teacher_x + if right_hand { 0.13 } else { -0.13 };
        let gaze = gaze_timeline(config.frames, &mut rng);
        let head = vec![v3(0.0, 0.0, -1.0); people.len()];
        let walk_phase = rng.random_range(0.0..std::f64::consts::TAU);
        let away_side = if rng.random::<bool>() { 1.0 } else { -1.0 };
        let backdrop = background(&k, &env);
        Ok(Teaching {
            scenario: s,
            label: config.object.name,
            frames: config.frames,
            k,
            rng,
            env,
            people,
            means,
            teacher_x,
            teacher_z,
            right_hand,
            gaze,
            model: DetectorModel::default(),
            head,
            walk_phase,
            away_side,
            prims: Vec::new(),
            backdrop,
            backdrop_look: Look::default(),
            last_look: Look::default(),
            canvas: Buffers::empty(),
            next: 0,
            named_at: None,
            summary: SimSummary {
                scenario: s,
                object: config.object.name.into(),
                frames: config.frames,
                frames_with_object: 0,
                eye_contact_frames: 0,
                frames_distractor_closer: 0,
            },
        })
    }

    /// Frames.
    pub fn len(&self) -> usize {
        self.frames
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.frames == 0
    }

    /// The camera.
    pub fn intrinsics(&self) -> Intrinsics {
        self.k
    }

    /// Which hand holds the object.
    pub fn holding_hand(&self) -> &'static str {
        if self.right_hand {
            "right"
        } else {
            "left"
        }
    }

    /// What the sequence holds (counted as the frames are made).
    pub fn summary(&self) -> &SimSummary {
        &self.summary
    }

    /// The teacher has just said the object's name: from the next frame they look at the
    /// object they hold for 1.5-3 s (what people do when they show something), then go on
    /// as before. Only the first call counts.
    pub fn named(&mut self) {
        if self.named_at.is_some() || self.next >= self.frames {
            return;
        }
        self.named_at = Some(self.next);
        self.gaze.truncate(self.next);
        let n = ((self.rng.random_range(1.5..3.0) * FPS).round() as usize).max(1);
        self.gaze.extend(std::iter::repeat_n(Gaze::Object, n));
        continue_timeline(&mut self.gaze, self.frames, Gaze::Object, &mut self.rng);
    }

    /// The next frame, seen with the camera turned to `look`; `None` after the last.
    pub fn step(&mut self, look: Look) -> Result<Option<SimFrame>> {
        let f = self.next;
        let Some(&phase) = self.gaze.get(f) else {
            return Ok(None);
        };
        self.next += 1;
        let (s, k, label) = (self.scenario, self.k, self.label);
        let cam = look.rotation();
        let hand_name = self.holding_hand();
        let turned = cam != Rot::IDENTITY;
        let (people, means, rng) = (&self.people, &self.means, &mut self.rng);
        let (right_hand, head, prims) = (self.right_hand, &mut self.head, &mut self.prims);
        let t = f as f64 / FPS;
        prims.clear();
        // Teacher.
        let feet = v3(
            self.teacher_x + 0.03 * (0.4 * t).sin(),
            CAMERA_HEIGHT,
            self.teacher_z + 0.03 * (0.3 * t).cos(),
        );
        let facing = dir(feet, v3(0.0, CAMERA_HEIGHT, 0.0));
        let teacher = &people[0];
        // Pose the body once with a guess of the head direction to place the hand.
        let reach = if s == Scenario::Constrained || s == Scenario::Test {
            0.42
        } else {
            0.36
        };
        let side = if right_hand { 1.0 } else { -1.0 };
        let right_vec = v3(0.0, 1.0, 0.0).cross(facing);
        let chest = v3(feet.x, CAMERA_HEIGHT - 1.25, feet.z);
        let wrist_target = chest
            + facing * (reach + 0.05 * (0.9 * t).sin())
            + right_vec * (side * (0.22 + 0.04 * (0.6 * t).cos()))
            + v3(0.0, 0.06 * (0.7 * t).sin(), 0.0);
        let mut pose = Pose {
            feet,
            facing,
            head_dir: head[0],
            gaze_dir: head[0],
            right_wrist: right_hand.then_some(wrist_target),
            left_wrist: (!right_hand).then_some(wrist_target),
            stride: 0.0,
        };
        let j0 = teacher.joints(&pose, CAMERA_HEIGHT);
        let (hand, wrist, elbow) = if right_hand {
            (j0.right_hand, j0.body[4], j0.body[3])
        } else {
            (j0.left_hand, j0.body[7], j0.body[6])
        };
        let fore = (wrist - elbow).normalized();
        let obj_c = hand + fore * 0.05 + v3(0.0, -0.04, 0.0);
        let obj_rot =
            Rot::yaw_pitch_roll(0.5 * t + 1.0, 0.3 * (0.7 * t).sin(), 0.25 * (0.5 * t).sin());
        // Gaze and head.
        let eyes = (j0.body[15] + j0.body[16]) * 0.5;
        let target = match phase {
            Gaze::Camera => v3(0.0, 0.0, 0.0),
            Gaze::Object => obj_c,
            Gaze::Away => v3(self.away_side * 1.8, CAMERA_HEIGHT - 1.5, feet.z * 0.5),
        };
        let gaze_dir = dir(eyes, target);
        // People turn the head most of the way to what they look at, the eyes do the rest.
        let head_goal = (facing * 0.15 + gaze_dir * 0.85).normalized();
        head[0] = smooth(head[0], head_goal, 1.0 - (-1.0 / (FPS * 0.25)).exp());
        pose.head_dir = head[0];
        pose.gaze_dir = gaze_dir;
        let mut joints = vec![teacher.joints(&pose, CAMERA_HEIGHT)];
        let mut poses = vec![pose];
        // Distractors.
        if s == Scenario::WithDistractors {
            // A walker crossing between the camera and the teacher.
            let walk = (0.25 * t + self.walk_phase).sin();
            let x = 1.7 * walk;
            let vx = (0.25 * t + self.walk_phase).cos();
            let walker_feet = v3(x, CAMERA_HEIGHT, 1.25);
            let walk_dir = v3(vx.signum(), 0.0, 0.0);
            let look = if (t * 0.4).sin() > 0.7 {
                dir(walker_feet + v3(0.0, -1.6, 0.0), v3(0.0, 0.0, 0.0))
            } else {
                walk_dir
            };
            head[1] = smooth(head[1], look, 0.4);
            let p1 = Pose {
                feet: walker_feet,
                facing: walk_dir,
                head_dir: head[1],
                gaze_dir: head[1],
                right_wrist: None,
                left_wrist: None,
                stride: t * 5.0,
            };
            joints.push(people[1].joints(&p1, CAMERA_HEIGHT));
            poses.push(p1);
            // A bystander behind the teacher who looks around, sometimes at the robot.
            let by_feet = v3(-0.95, CAMERA_HEIGHT, 3.1);
            let look = if (t * 0.3 + 1.0).sin() > 0.5 {
                dir(by_feet + v3(0.0, -1.6, 0.0), v3(0.0, 0.0, 0.0))
            } else {
                v3((0.5 * t).sin(), 0.0, -0.4).normalized()
            };
            head[2] = smooth(head[2], look, 0.3);
            let p2 = Pose {
                feet: by_feet,
                facing: v3(0.3, 0.0, -1.0).normalized(),
                head_dir: head[2],
                gaze_dir: head[2],
                right_wrist: None,
                left_wrist: None,
                stride: 0.0,
            };
            joints.push(people[2].joints(&p2, CAMERA_HEIGHT));
            poses.push(p2);
            // A crate on a stand, nearer than the held object.
            objects::primitives(
                "crate",
                v3(-0.36, 0.22, 1.05),
                &Rot::yaw_pitch(0.3, 0.0),
                ID_PROP,
                prims,
            );
        }
        for (p, j) in people.iter().zip(&joints) {
            p.primitives(j, prims);
        }
        objects::primitives(label, obj_c, &obj_rot, ID_OBJECT, prims);
        // The renderer and the keypoint detector work in the camera's frame.
        // The wall and floor: the backdrop kept for a look that lasts (a still camera), cast
        // straight into the frame for one that changes every frame (a turning camera).
        let canvas = &mut self.canvas;
        if look == self.backdrop_look {
            canvas.copy_from(&self.backdrop);
        } else if look == self.last_look {
            background_into(&k, &self.env, &cam, &mut self.backdrop);
            self.backdrop_look = look;
            canvas.copy_from(&self.backdrop);
        } else {
            background_into(&k, &self.env, &cam, canvas);
        }
        self.last_look = look;
        if turned {
            let seen: Vec<Primitive> = prims.iter().map(|p| p.to_camera(&cam)).collect();
            render_into(&k, &self.env.seen_from(&cam), canvas, &seen);
        } else {
            render_into(&k, &self.env, canvas, prims);
        }
        let buffers = &self.canvas;
        let seen_joints: Vec<Joints> = if turned {
            joints.iter().map(|j| j.to_camera(&cam)).collect()
        } else {
            joints.clone()
        };
        let obj_z = cam.apply_inv(obj_c).z;

        // Ground truth from the render.
        let mut mask = Mask::new(k.width, k.height);
        let mut obj_depths = Vec::new();
        let mut nearest_other = f32::INFINITY;
        // The mask's box as it is filled (what `Mask::bbox` would find, without a second scan).
        let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0u32, 0u32);
        for (i, (&id, &z)) in buffers.id.iter().zip(&buffers.depth).enumerate() {
            if id == ID_OBJECT {
                let (x, y) = ((i as u32) % k.width, (i as u32) / k.width);
                mask.set(x, y, true);
                (x0, y0) = (x0.min(x), y0.min(y));
                (x1, y1) = (x1.max(x + 1), y1.max(y + 1));
                obj_depths.push(z);
            } else if id != ID_TEACHER && id != 0 {
                nearest_other = nearest_other.min(z);
            }
        }
        let mid = obj_depths.len() / 2;
        let area = obj_depths.len();
        let obj_depth = (!obj_depths.is_empty())
            .then(|| *obj_depths.select_nth_unstable_by(mid, f32::total_cmp).1);
        let bbox = (area >= 30).then(|| BBox {
            x0: f64::from(x0),
            y0: f64::from(y0),
            x1: f64::from(x1),
            y1: f64::from(y1),
        });
        // Against the held object's true distance, so that a distractor hiding it counts.
        let distractor_closer = f64::from(nearest_other) < obj_z - 0.03;
        self.summary.frames_distractor_closer += usize::from(distractor_closer);

        // Observations: skeletons (in a shuffled order, as OpenPose does not keep identities)
        // and face embeddings.
        let mut observed: Vec<(usize, Skeleton)> = Vec::new();
        for (pi, (p, j)) in people.iter().zip(&seen_joints).enumerate() {
            if let Some(sk) = observe(p, j, &k, buffers, &self.model, rng) {
                observed.push((pi, sk));
            }
        }
        let n_obs = observed.len();
        for i in (1..n_obs).rev() {
            observed.swap(i, rng.random_range(0..=i));
        }
        let mut people_json = Vec::new();
        for (pi, p) in people.iter().enumerate() {
            let idx = observed.iter().position(|(q, _)| *q == pi);
            let j = &joints[pi];
            let head_fwd = j.head_rot.apply(v3(0.0, 0.0, 1.0));
            let angle = head_fwd
                .dot(dir(j.head_centre, v3(0.0, 0.0, 0.0)))
                .clamp(-1.0, 1.0)
                .acos();
            let face_seen = idx.is_some_and(|i| observed[i].1.face.is_some()) && angle < 1.3;
            let embedding =
                face_seen.then(|| faces::observe(&means[pi], j.head_centre.z, angle, rng));
            people_json.push(json!({
                "name": p.name,
                "skeleton_index": idx,
                "distance_m": poses[pi].feet.z,
                "head_angle_to_camera_rad": angle,
                "face_embedding": embedding,
            }));
        }
        let skeletons: Vec<Skeleton> = observed.into_iter().map(|(_, s)| s).collect();
        let eye_contact = phase == Gaze::Camera;
        self.summary.eye_contact_frames += usize::from(eye_contact);
        self.summary.frames_with_object += usize::from(bbox.is_some());
        let mut truth = json!({
            "frame": f,
            "timestamp_s": t,
            "scenario": s.name(),
            "object": label,
            "teacher_skeleton_index": people_json[0]["skeleton_index"],
            "eye_contact": eye_contact,
            "gaze_target": phase,
            "holding_hand": hand_name,
            "looked_at_hand": (phase == Gaze::Object).then_some(hand_name),
            "object_box_xywh": bbox.map(|b| b.to_xywh()),
            "object_area_px": area,
            "object_depth_m": obj_depth,
            "distractor_closer_than_object": distractor_closer,
            "people": people_json,
        });
        if turned || self.named_at.is_some() {
            truth["camera"] = json!(look);
        }
        if let Some(n) = self.named_at {
            truth["named_at_frame"] = json!(n);
        }

        let rgb = Rgb8Image::from_raw(k.width, k.height, sensor_rgb(buffers, rng))?;
        let depth = DepthImage::from_metres(k.width, k.height, sensor_depth(buffers, rng))?;
        let frame = Frame::new(f as u64, t, rgb, depth, k)?;
        Ok(Some(SimFrame {
            frame,
            skeletons,
            truth,
            mask,
            object: bbox.map(|b| (b, area)),
        }))
    }
}

/// Collects the COCO ground truth of a sequence's frames (category 1, the held object).
#[derive(Clone, Debug)]
pub struct GroundTruthBuilder {
    gt: CocoGroundTruth,
}

impl GroundTruthBuilder {
    /// A builder for one object, `label`.
    pub fn new(label: &str) -> Self {
        Self {
            gt: CocoGroundTruth {
                images: Vec::new(),
                annotations: Vec::new(),
                categories: vec![CocoCategory {
                    id: 1,
                    name: label.into(),
                }],
            },
        }
    }

    /// Adds a frame and its object box.
    pub fn add(&mut self, f: &SimFrame) {
        let id = f.frame.id;
        let k = f.frame.intrinsics;
        self.gt.images.push(CocoImage {
            id,
            file_name: format!("rgb/{id:06}.png"),
            width: k.width,
            height: k.height,
        });
        if let Some((b, area)) = f.object {
            let n = self.gt.annotations.len() as u64 + 1;
            self.gt.annotations.push(CocoAnnotation {
                id: n,
                image_id: id,
                category_id: 1,
                bbox: b.to_xywh(),
                area: Some(area as f64),
                iscrowd: 0,
            });
        }
    }

    /// The ground truth.
    pub fn finish(self) -> CocoGroundTruth {
        self.gt
    }
}

/// Writes one sequence as a session folder in `out`, seen by a still camera. `progress` is
/// called after each frame.
pub fn simulate(
    config: &SimConfig,
    out: &Path,
    progress: &mut dyn FnMut(usize),
) -> Result<SimSummary> {
    let mut teaching = Teaching::new(config)?;
    let s = config.scenario;
    let mut writer = SessionWriter::create(
        out,
        &format!(
            "{} / {} (simulated, seed {})",
            s.name(),
            config.object.name,
            config.seed
        ),
        Some("simulator"),
        teaching.intrinsics(),
    )?;
    let mut gt = GroundTruthBuilder::new(config.object.name);
    while let Some(f) = teaching.step(Look::default())? {
        writer.add_frame_with_truth(&f.frame, Some(&f.skeletons), Some(&f.truth), Some(&f.mask))?;
        gt.add(&f);
        progress(f.frame.id as usize + 1);
    }
    writer.set_ground_truth(&gt.finish())?;
    writer.finish()?;
    Ok(teaching.summary().clone())
}

fn fnv(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x1000_0000_01b3)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(z: f32) -> Buffers {
        let n = 200 * 100;
        Buffers {
            width: 200,
            height: 100,
            colour: vec![[0.5; 3]; n],
            depth: vec![z; n],
            id: vec![0; n],
            incidence: vec![1.0; n],
        }
    }

    fn noise_std(z: f32) -> f64 {
        let mut rng = rand::rngs::SmallRng::seed_from_u64(9);
        let d = sensor_depth(&flat(z), &mut rng);
        let e: Vec<f64> = d
            .iter()
            .filter(|&&v| v > 0.0)
            .map(|&v| f64::from(v - z))
            .collect();
        (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt()
    }

    #[test]
    fn depth_noise_grows_with_the_square_of_distance() {
        let (near, far) = (noise_std(0.7), noise_std(2.0));
        println!(
            "depth noise std: {:.2} mm at 0.7 m, {:.2} mm at 2 m",
            near * 1e3,
            far * 1e3
        );
        assert!(far >= 4.0 * near, "{far} vs {near}");
        // Out of range and grazing surfaces give holes.
        let mut rng = rand::rngs::SmallRng::seed_from_u64(1);
        assert!(sensor_depth(&flat(7.0), &mut rng).iter().all(|&v| v == 0.0));
        let mut grazing = flat(1.0);
        grazing.incidence.fill(0.05);
        assert!(sensor_depth(&grazing, &mut rng).iter().all(|&v| v == 0.0));
    }

    fn first_frame(look: Look) -> SimFrame {
        let config = SimConfig {
            scenario: Scenario::Constrained,
            object: objects::by_name("004_sugar_box").unwrap(),
            frames: 3,
            seed: 5,
        };
        Teaching::new(&config).unwrap().step(look).unwrap().unwrap()
    }

    /// Where a ray from the camera centre lands in a camera turned by `look`.
    fn pixel_of(look: Look, u: f64, v: f64) -> (f64, f64) {
        let k = Intrinsics::default();
        let world = v3((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
        let p = look.rotation().apply_inv(world);
        (k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy)
    }

    #[test]
    fn a_turned_camera_sees_the_scene_turned() {
        let still = first_frame(Look::default());
        let look = Look {
            azimuth_deg: -6.0,
            elevation_deg: -4.0,
        };
        let turned = first_frame(look);
        // Looking right and down moves everything left and up in the image, by the rotation
        // (the camera turns about its centre, so the same ray lands where the rotation says).
        let (b0, _) = still.object.unwrap();
        let (b1, _) = turned.object.unwrap();
        let (cx, cy) = b0.centre();
        let (ex, ey) = pixel_of(look, cx, cy);
        let (gx, gy) = b1.centre();
        assert!(cx - ex > 60.0 && cy - ey > 40.0, "{ex} {ey} from {cx} {cy}");
        assert!(
            (gx - ex).abs() < 4.0 && (gy - ey).abs() < 4.0,
            "{gx} {gy} vs {ex} {ey}"
        );
        // The same for the teacher's neck, observed with its noise.
        let n0 = still.skeletons[0].body_kp(1);
        let n1 = turned.skeletons[0].body_kp(1);
        assert!(n0.c > 0.0);
        let (ex, ey) = pixel_of(look, f64::from(n0.x), f64::from(n0.y));
        assert!(
            (f64::from(n1.x) - ex).abs() < 6.0 && (f64::from(n1.y) - ey).abs() < 6.0,
            "{n1:?} vs {ex} {ey}"
        );
        assert_eq!(turned.truth["camera"]["azimuth_deg"], -6.0);
        assert!(still.truth.get("camera").is_none());
    }

    #[test]
    fn naming_the_object_turns_the_teachers_gaze_to_it() {
        let config = SimConfig {
            scenario: Scenario::Constrained,
            object: objects::by_name("025_mug").unwrap(),
            frames: 80,
            seed: 1,
        };
        let mut t = Teaching::new(&config).unwrap();
        for _ in 0..30 {
            t.step(Look::default()).unwrap();
        }
        t.named();
        let next: Vec<String> = (0..10)
            .map(|_| {
                let f = t.step(Look::default()).unwrap().unwrap();
                assert_eq!(f.truth["named_at_frame"], 30);
                f.truth["gaze_target"].as_str().unwrap().to_string()
            })
            .collect();
        assert!(next.iter().all(|g| g == "object"), "{next:?}");
    }

    #[test]
    fn eye_contact_phases_have_the_stated_lengths() {
        let mut rng = rand::rngs::SmallRng::seed_from_u64(4);
        for _ in 0..20 {
            let g = gaze_timeline(300, &mut rng);
            assert_eq!(g.len(), 300);
            let mut run = 0;
            for (i, x) in g.iter().enumerate() {
                if *x == Gaze::Camera {
                    run += 1;
                }
                let ends = *x != Gaze::Camera || i == g.len() - 1;
                if ends && run > 0 {
                    let secs = run as f64 / FPS;
                    if i != g.len() - 1 {
                        assert!((0.5..=4.05).contains(&secs), "phase of {secs} s");
                    }
                    run = 0;
                }
            }
            assert!(g.contains(&Gaze::Object) && g.contains(&Gaze::Away));
        }
    }
}
