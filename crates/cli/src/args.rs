//! Argument groups that several commands share (YARP, the social cues, perception's models),
//! and the small helpers that go with them; each command's own arguments stay in its module.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use clap::Args;
use serde_json::json;
use socialteach_experiment::cues::{load_cues, Bank, CueSetup};
use socialteach_formats::session::Session;
use socialteach_social::{EyeContactParams, MutualGaze, SocialCues};
use socialteach_yarp::NameServer;

use crate::{bad, Failure};

#[derive(Args)]
pub struct YarpArgs {
    /// Talk over YARP (`run` and `replay` always do; `perceive --yarp` and `detect --yarp`
    /// serve perception and the detector as modules).
    #[arg(long)]
    yarp: bool,
    /// The name server as IP:PORT; default: from yarp.conf ($YARP_CONFIG_HOME, then
    /// ~/.config/yarp), as every YARP tool finds it.
    #[arg(long, value_name = "IP:PORT")]
    name_server: Option<std::net::SocketAddr>,
    /// The address this process's ports listen on and register with the name server, for
    /// peers on other machines; default: $YARP_IP, else loopback when the name server is on
    /// loopback, else the address of the interface that routes to the name server.
    #[arg(long, value_name = "IP")]
    host: Option<std::net::IpAddr>,
}

impl YarpArgs {
    /// Whether `--yarp` was given.
    pub(crate) fn enabled(&self) -> bool {
        self.yarp
    }

    pub(crate) fn name_server(&self, cmd: &str) -> Result<NameServer, Failure> {
        if !self.yarp {
            return Err(bad(format!(
                "`socialteach {cmd}` talks to the robot over YARP: add --yarp (and start yarpserver)"
            )));
        }
        let ns = match self.name_server {
            Some(a) => NameServer::at(a),
            None => NameServer::from_conf()?,
        };
        let ns = ns.with_host(self.host);
        // Chosen once here, so that a bad $YARP_IP or a missing route stops the command
        // before any port opens.
        let host = ns.local_host()?;
        Ok(ns.with_host(Some(host)))
    }
}

pub(crate) fn stop_on_ctrl_c() -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    // Without a handler Ctrl-C would kill the process before the trace and model are saved.
    if let Err(e) = ctrlc::set_handler(move || s.store(true, Ordering::SeqCst)) {
        eprintln!("note: Ctrl-C will not stop cleanly ({e})");
    }
    stop
}

/// The teacher's enrolment and the cue models, as every command running the cues takes them.
#[derive(Args)]
pub struct CueArgs {
    /// A session of the teacher alone in front of the robot: their visible faces enrol them
    /// (as "teacher").
    #[arg(long)]
    pub enrol: Option<PathBuf>,
    /// A teachers file (written by `socialteach run` as teachers enrol on line): the teachers
    /// it holds are known from the start; `run` rewrites it after each enrolment.
    #[arg(long, value_name = "FILE")]
    pub teachers: Option<PathBuf>,
    /// The negatives of teacher recognition: `real` (dlib embeddings of real people, for faces
    /// by `socialteach perceive`) or `simulator` (for simulated sessions). Default: the
    /// embedding space of the --enrol session, else of the --teachers file, else `real`.
    #[arg(long, value_enum)]
    pub face_bank: Option<BankKind>,
    /// Mutual-gaze model (`socialteach train-social mutual-gaze`; default: the shipped
    /// models/mutual-gaze.json, built into the binary).
    #[arg(long)]
    pub mutual_gaze: Option<PathBuf>,
    /// Hand-selection model (default: the shipped models/hand-selection.json).
    #[arg(long)]
    pub hand_selection: Option<PathBuf>,
    /// What judges eye contact: `svm`, the paper's classifier on the 19 face keypoints (the
    /// `--mutual-gaze` model; the shipped one is trained on the simulator's keypoints), `look`,
    /// the face landmarker's head pose and eye blend shapes (FaceMesh V2; people our perception
    /// measured, here or in a perception module), or `ray`, the geometric gaze ray on face-70
    /// with pupils (head pose and pupils; OpenPose's faces). Default: `svm` when
    /// `--mutual-gaze` is given, else `look` with `run --perceive` and `run --perception`, and
    /// `svm` otherwise.
    #[arg(long, value_enum)]
    pub eye_contact: Option<EyeContactBy>,
}

/// The negative face banks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BankKind {
    Real,
    Simulator,
}

/// The eye-contact estimators a command can use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum EyeContactBy {
    Svm,
    Ray,
    Look,
}

impl CueArgs {
    /// The cues with the teacher enrolled, and the enrolment's rounds; eye contact by
    /// `--eye-contact`, else by `default`.
    pub fn load_with(
        &self,
        default: EyeContactBy,
    ) -> Result<(SocialCues, serde_json::Value), Failure> {
        let (mut cues, rounds) = load_cues(&CueSetup {
            name: "teacher",
            enrol_session: self.enrol.as_deref(),
            teachers: self.teachers.as_deref(),
            bank: self.face_bank.map(|b| match b {
                BankKind::Real => Bank::Real,
                BankKind::Simulator => Bank::Simulator,
            }),
            mutual_gaze: self.mutual_gaze.as_deref(),
            hand_selection: self.hand_selection.as_deref(),
        })?;
        let rounds = json!(rounds);
        // A model given by path asks for the SVM; the default applies when neither is given.
        let by = self.eye_contact.unwrap_or(if self.mutual_gaze.is_some() {
            EyeContactBy::Svm
        } else {
            default
        });
        if by != EyeContactBy::Svm && self.mutual_gaze.is_some() {
            return Err(Failure::bad_input(
                "--mutual-gaze is a model for --eye-contact svm; `ray` and `look` take none".into(),
            ));
        }
        match by {
            EyeContactBy::Svm => {}
            EyeContactBy::Ray => {
                cues.gaze = MutualGaze::with_ray(Default::default(), EyeContactParams::default())?;
            }
            EyeContactBy::Look => {
                cues.gaze = MutualGaze::with_look(Default::default(), EyeContactParams::default())?;
            }
        }
        Ok((cues, rounds))
    }

    /// [`CueArgs::load_with`] with the SVM by default, for commands that need a teacher known
    /// from the start (`--enrol` or `--teachers`).
    pub fn load(&self) -> Result<(SocialCues, serde_json::Value), Failure> {
        if self.enrol.is_none() && self.teachers.is_none() {
            return Err(bad(
                "no teacher: give --enrol SESSION (a recording of the teacher alone) or --teachers FILE",
            ));
        }
        self.load_with(EyeContactBy::Svm)
    }
}

/// The keypoint source of a session: our perception's when its faces are by our embedder
/// (a session perceived by `socialteach perceive --session`), else the simulator's.
pub fn session_keypoints(s: &Session) -> Result<&'static str, Failure> {
    let perceived = match s.manifest.frames.first() {
        Some(f) if f.faces.is_some() => s
            .faces_embedder(0)?
            .is_some_and(|e| e == socialteach_perception::FACE_EMBEDDER),
        _ => false,
    };
    Ok(if perceived {
        socialteach_perception::KEYPOINTS
    } else {
        socialteach_social::cue_model::SIMULATOR_KEYPOINTS
    })
}

/// Warns (once per model) when a cue model runs on keypoints of another source than the one it
/// was trained on, and when the face look judges eye contact on keypoints without one.
pub fn warn_keypoints(cues: &SocialCues, source: &str) {
    if matches!(
        cues.gaze.estimator(),
        socialteach_social::GazeEstimator::Look(_)
    ) && source != socialteach_perception::KEYPOINTS
    {
        log::warn!(
            "--eye-contact look needs people our perception measured (a face look per person); these keypoints come from {source}, which has none: no eye contact will be seen (use --eye-contact ray or svm)"
        );
    }
    let models = [
        match cues.gaze.estimator() {
            socialteach_social::GazeEstimator::Svm(m) => Some(&**m),
            socialteach_social::GazeEstimator::Ray(_)
            | socialteach_social::GazeEstimator::Look(_) => None,
        },
        Some(cues.hands.model()),
    ];
    for m in models.into_iter().flatten() {
        if let Some(w) = m.keypoint_mismatch(source) {
            log::warn!("{w}");
        }
    }
}

/// `--body-model`: BlazePose's full or lite landmark model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
#[cfg_attr(not(feature = "perception"), allow(dead_code))]
pub enum BodyModelArg {
    /// `pose_landmark_full` (MediaPipe's default).
    #[default]
    Full,
    /// `pose_landmark_lite`: a third of full's time; the same face-70 and face look, body
    /// keypoints about twice as far from full's (docs/perception.md).
    Lite,
}

/// `--tiles`: `auto` or a grid of 1 to 4.
#[derive(Clone, Copy, Debug)]
// Read by the perception pipeline only, which the lean build lacks.
#[cfg_attr(not(feature = "perception"), allow(dead_code))]
pub struct Tiles(pub Option<u32>);

impl std::str::FromStr for Tiles {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        if s == "auto" {
            return Ok(Tiles(None));
        }
        match s.parse::<u32>() {
            Ok(n @ 1..=4) => Ok(Tiles(Some(n))),
            _ => Err(format!("{s:?}: give auto or 1 to 4")),
        }
    }
}
