//! `socialteach run --yarp` (the loop live over YARP) and `socialteach replay --yarp` (a
//! session played as camera + yarpOpenPose + face embeddings).

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use clap::Args;
use socialteach_formats::session::Session;
use socialteach_pipeline::live::{self, LiveConfig};
use socialteach_pipeline::replay::{self, ReplayConfig};
use socialteach_pipeline::teach::Method;

use crate::args::{stop_on_ctrl_c, CueArgs, YarpArgs};
use crate::{bad, Failure};

#[derive(Args)]
pub struct RunArgs {
    #[command(flatten)]
    yarp: YarpArgs,
    /// Port name prefix.
    #[arg(long, default_value = "/socialteach")]
    prefix: String,
    #[command(flatten)]
    cues: CueArgs,
    /// `ours` (the object in the hand the teacher looks at) or `distance` (closest blob).
    #[arg(long, default_value = "ours")]
    method: String,
    /// Subscribe inputs to these ports: KIND=PORT with KIND in rgb, depth, skeleton, faces,
    /// speech (e.g. rgb=/depthCamera/rgbImage:o skeleton=/yarpOpenPose/target:o), and audio: a
    /// microphone's Sound (audio=/microphone/audio:o, YARP's AudioRecorderWrapper), heard here
    /// with pocketsphinx under the command grammar.
    #[arg(long = "from", value_name = "KIND=PORT")]
    sources: Vec<String>,
    /// Hear the sound card's microphone (ALSA's capture device DEVICE, `default` when not
    /// named: routed through PulseAudio or PipeWire where they run; --list-mics names them),
    /// with pocketsphinx under the command grammar.
    #[arg(long, value_name = "DEVICE", num_args = 0..=1, default_missing_value = "default")]
    mic: Option<String>,
    /// Silence that ends an utterance heard from audio, milliseconds: shorter answers sooner,
    /// longer keeps a command whole in a noisy room (docs/hearing.md measures both).
    #[arg(long, value_name = "MS", default_value_t = socialteach_speech::listen::VadParams::default().hangover_ms)]
    vad_hangover: u32,
    /// List the sound card's capture devices (names for --mic) and stop.
    #[arg(long)]
    list_mics: bool,
    /// The words heard from audio (objects and names; JSON as `socialteach speech
    /// --vocabulary`); default: the YCB objects and the household ones.
    #[arg(long, value_name = "FILE")]
    vocabulary: Option<PathBuf>,
    /// Send outputs to these ports: KIND=PORT with KIND in detections, annotations,
    /// gaze/angles, gaze/mono, speech (e.g. gaze/angles=/iKinGazeCtrl/angles:i speech=/iSpeak).
    #[arg(long = "to", value_name = "KIND=PORT")]
    sinks: Vec<String>,
    /// Stop after this many frames.
    #[arg(long)]
    max_frames: Option<usize>,
    /// Stop when no frame came for this many seconds (after the first) while the loop was free
    /// to take one.
    #[arg(long)]
    idle_stop: Option<f64>,
    /// How long an image waits for the depth, skeletons and faces of its Stamp, seconds; with
    /// people from a perception module (`perceive --yarp`), longer than it takes per image.
    #[arg(long, value_name = "SECONDS", default_value_t = live::PAIRING_WAIT_S)]
    pairing_wait: f64,
    /// Folder for events.jsonl (written as it goes), trace.json, annotations.json,
    /// summary.json and model.json (at the end).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Detector model to start from, and the default of the rpc `save` / `load`.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Perceive the people (skeletons, face-70, face embeddings) in each camera image with the
    /// perception models instead of reading skeleton:i and faces:i.
    #[arg(long)]
    perceive: bool,
    /// With --perceive: where the person detector looks, `auto` or 1 to 4 (see `socialteach
    /// perceive --tiles`).
    #[arg(long, default_value = "auto")]
    tiles: crate::args::Tiles,
    /// With --perceive: a folder of converted models (default: $SOCIALTEACH_MODELS, else the
    /// models built into the binary).
    #[arg(long)]
    models: Option<PathBuf>,
    /// With --perceive: the body landmark model (see `socialteach perceive --body-model`).
    #[arg(long, value_enum, default_value_t = crate::args::BodyModelArg::Full)]
    body_model: crate::args::BodyModelArg,
    /// With --perceive: perceive each image on its own, from scratch, instead of following the
    /// people from frame to frame (the default; see `socialteach perceive --track`).
    #[arg(long)]
    no_track: bool,
    /// The people from a perception module with this prefix (`socialteach perceive --yarp`,
    /// e.g. /socialteach/perception) on this or another machine: the same as --from
    /// skeleton=PREFIX/target:o --from faces=PREFIX/faces:o.
    #[arg(long, value_name = "PREFIX", conflicts_with = "perceive")]
    perception: Option<String>,
    /// The detector of a detection module with this prefix (`socialteach detect --yarp`, e.g.
    /// /socialteach/detection) instead of the one in process: the annotations go to it, it
    /// trains on rpc, its detections come back and go out on detections:o.
    #[arg(long, value_name = "PREFIX", conflicts_with = "model")]
    detector: Option<String>,
    /// Run over ROS 2 topics (DDS, no ROS installation needed) instead of YARP: colour, aligned
    /// depth and camera info from the camera's topics (--color, --depth, --camera-info), the
    /// people perceived here (as --perceive), outputs on PREFIX/... topics (see docs/ros2.md);
    /// the DDS domain is $ROS_DOMAIN_ID (0 by default).
    #[arg(long, conflicts_with_all = ["sources", "sinks", "perception", "detector", "name_server", "host"])]
    ros2: bool,
    /// With --ros2: also publish the annotated view, PREFIX/view/compressed
    /// (`sensor_msgs/CompressedImage`, JPEG: the people, the teacher's box, the collected box,
    /// the detections), encoded beside the loop (a frame is skipped while the last is encoding).
    #[arg(long, requires = "ros2")]
    ros2_view: bool,
    /// With --ros2: hear a microphone's topic (`audio_common_msgs/AudioData`, e.g. /audio from
    /// audio_common's audio_capture_node with format:=wave), its format from TOPIC_info
    /// (`AudioInfo`; 16 kHz mono S16LE until one comes), with pocketsphinx under the command
    /// grammar.
    #[arg(long, value_name = "TOPIC", requires = "ros2")]
    ros2_audio: Option<String>,
    #[command(flatten)]
    topics: crate::ros2::TopicArgs,
    /// Serve a live view of what the robot sees and decides to a browser at ADDR (IP:PORT;
    /// default 127.0.0.1 and a free port, printed at start; only that address listens).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:0")]
    view: Option<String>,
    /// With --view: the page's buttons and field send commands (train, forget, save, status)
    /// to the loop, as the rpc port does. Off unless given: anyone who reaches the address
    /// could send them.
    #[arg(long, requires = "view")]
    view_commands: bool,
}

fn pairs(v: &[String], what: &str) -> Result<Vec<(String, String)>, Failure> {
    v.iter()
        .map(|s| {
            s.split_once('=')
                .map(|(k, p)| (k.to_string(), p.to_string()))
                .ok_or_else(|| bad(format!("--{what} {s:?} should be KIND=PORT")))
        })
        .collect()
}

/// How the loop hears audio: the vocabulary from `--vocabulary`; when audio will be heard,
/// pocketsphinx must be here (else the reason and what to install, before anything starts).
fn hearing_params(
    vocabulary: Option<&std::path::Path>,
    audio: bool,
) -> Result<live::HearingParams, Failure> {
    let mut p = live::HearingParams::default();
    if let Some(v) = vocabulary {
        p.vocabulary = socialteach_speech::Vocabulary::load(v)?;
    }
    if audio {
        socialteach_speech::audio_support()?;
    }
    Ok(p)
}

pub fn run(mut a: RunArgs) -> Result<(), Failure> {
    if a.list_mics {
        let mics = socialteach_speech::mic::list()?;
        for m in &mics {
            outln!("{}\t{}", m.name, m.description);
        }
        if mics.is_empty() {
            eprintln!("socialteach: ALSA knows no capture device here");
        }
        return Ok(());
    }
    // ROS 2 carries no skeletons: the people are perceived here.
    a.perceive |= a.ros2;
    let method: Method = a.method.parse().map_err(bad)?;
    // People perceived here or by a perception module (ours) are real faces: the face
    // landmarker's head pose and blend shapes judge their eye contact by default (the
    // module's bottles carry the face look as a `FaceLook` part).
    let ours = a.perceive || a.perception.is_some();
    let default = if ours {
        crate::args::EyeContactBy::Look
    } else {
        crate::args::EyeContactBy::Svm
    };
    let (mut cues, _) = a.cues.load_with(default)?;
    if ours && cues.recognizer.embedder() != Some(socialteach_perception::FACE_EMBEDDER) {
        log::warn!(
            "the teacher was enrolled from faces by {}, but our perception (--perceive, --perception) embeds faces by {}: the two embedding spaces differ and the teacher will not be recognised; enrol from a session perceived by `socialteach perceive --session`",
            cues.recognizer.embedder().unwrap_or("an unnamed embedder"),
            socialteach_perception::FACE_EMBEDDER
        );
    }
    if ours {
        crate::args::warn_keypoints(&cues, socialteach_perception::KEYPOINTS);
    }
    let mut sources = pairs(&a.sources, "from")?;
    if let Some(p) = &a.perception {
        sources.push(("skeleton".into(), format!("{p}/target:o")));
        sources.push(("faces".into(), format!("{p}/faces:o")));
    }
    let audio =
        a.mic.is_some() || a.ros2_audio.is_some() || sources.iter().any(|(k, _)| k == "audio");
    let mut hearing = hearing_params(a.vocabulary.as_deref(), audio)?;
    hearing.listen.vad.hangover_ms = a.vad_hangover;
    if let Some(m) = &a.mic {
        // Refused before anything starts when the device cannot capture.
        drop(socialteach_speech::mic::Mic::open(
            m,
            socialteach_speech::listen::RATE,
            1,
        )?);
        hearing.microphone = Some(m.clone());
    }
    let config = LiveConfig {
        hearing,
        prefix: a.prefix,
        method,
        sources,
        detector_module: a.detector,
        sinks: pairs(&a.sinks, "to")?,
        max_frames: a.max_frames,
        idle_stop_s: a.idle_stop,
        pairing_wait_s: a.pairing_wait,
        // Teachers enrolled on line are kept in --teachers, else beside the run's outputs.
        teachers: a
            .cues
            .teachers
            .clone()
            .or_else(|| a.out.as_ref().map(|d| d.join("teachers.json"))),
        out: a.out,
        model: a.model,
        ..LiveConfig::default()
    };
    socialteach_types::params::ParamGuard::check(&config)?;
    let stop = stop_on_ctrl_c();
    #[cfg(feature = "perception")]
    let mut perceiver = if a.perceive {
        Some(crate::perceive::perceiver(
            crate::perceive::pipeline(a.models.clone(), 0.5, a.tiles, a.body_model)?,
            !a.no_track,
        )?)
    } else {
        None
    };
    #[cfg(not(feature = "perception"))]
    if a.perceive {
        return Err(Failure::other(
            "--perceive (and --ros2, which perceives) needs the perception runtime, which this build was made without (--no-default-features): build the default binary, `cargo build --release -p socialteach`".into(),
        ));
    }
    #[cfg(feature = "perception")]
    let perceiver_ref = perceiver
        .as_mut()
        .map(|p| p as &mut dyn live::PeoplePerceiver);
    #[cfg(not(feature = "perception"))]
    let perceiver_ref: Option<&mut dyn live::PeoplePerceiver> = None;
    let view = a
        .view
        .as_deref()
        .map(|addr| start_view(addr, a.view_commands))
        .transpose()?;
    let beside = view.as_ref().map(|v| live::Beside {
        sink: v.sink(),
        requests: v.requests(),
    });
    let sum = if a.ros2 {
        run_ros2(
            Ros2Args {
                topics: &a.topics,
                audio: a.ros2_audio.clone(),
                view: a.ros2_view,
            },
            &mut cues,
            &config,
            stop,
            perceiver_ref,
            beside,
        )?
    } else {
        let ns = a.yarp.name_server("run")?;
        eprintln!(
            "socialteach: listening on {}/rgb:i, depth:i, skeleton:i, faces:i, speech:i; rpc {}/rpc; ports on {} registered with the name server at {} (Ctrl-C stops)",
        config.prefix,
        config.prefix,
        ns.host.map_or_else(|| "?".to_string(), |h| h.to_string()),
            ns.addr
        );
        live::run_with_view(&ns, &mut cues, &config, &stop, perceiver_ref, beside)?
    };
    let text = serde_json::to_string_pretty(&sum).map_err(|e| Failure::other(e.to_string()))?;
    outln!("{text}");
    Ok(())
}

/// Where `run --ros2` meets ROS 2: the camera's topics, the microphone's, the view.
#[cfg_attr(not(feature = "ros2"), allow(dead_code))]
struct Ros2Args<'a> {
    topics: &'a crate::ros2::TopicArgs,
    audio: Option<String>,
    view: bool,
}

/// The loop over ROS 2 topics.
#[cfg(feature = "ros2")]
fn run_ros2(
    Ros2Args {
        topics,
        audio,
        view,
    }: Ros2Args<'_>,
    cues: &mut socialteach_social::SocialCues,
    config: &LiveConfig,
    stop: Arc<AtomicBool>,
    perceiver: Option<&mut dyn live::PeoplePerceiver>,
    beside: Option<live::Beside<'_>>,
) -> Result<live::LiveSummary, Failure> {
    use socialteach_ros2::dds::{Ros2Config, Ros2Node};
    let domain = match std::env::var("ROS_DOMAIN_ID") {
        Ok(d) if !d.trim().is_empty() => d
            .trim()
            .parse::<u16>()
            .ok()
            .filter(|&d| d <= 232)
            .ok_or_else(|| {
                bad(format!(
                    "ROS_DOMAIN_ID {d:?}: give a domain number, 0 to 232"
                ))
            })?,
        _ => 0,
    };
    let rc = Ros2Config {
        domain,
        prefix: config.prefix.clone(),
        topics: topics.topics(),
        view,
        audio,
        ..Ros2Config::default()
    };
    let node = Ros2Node::open(&rc)?;
    let requests = node.requests(stop.clone())?;
    let p = config.prefix.trim_end_matches('/');
    eprintln!(
        "socialteach: ROS 2 domain {domain}, node /{}: colour {}, depth {}, camera info {}, speech {p}/heard, commands {p}/command; out {p}/detections, annotations, people, gaze_target, said, state, reply{} (Ctrl-C stops)",
        rc.node,
        rc.topics.color,
        rc.topics.depth,
        rc.topics.camera_info,
        if view { ", view/compressed" } else { "" }
    );
    if let Some(a) = &rc.audio {
        eprintln!("socialteach: hearing {a} (audio_common_msgs/AudioData; format from {a}_info)");
    }
    let inputs = node.inputs(&config.hearing)?;
    live::run_on(
        live::Transport {
            inputs: &inputs,
            outputs: node.sink(),
            requests: &requests,
        },
        cues,
        config,
        &stop,
        perceiver,
        beside,
    )
    .map_err(Failure::from)
}

#[cfg(not(feature = "ros2"))]
fn run_ros2(
    _: Ros2Args<'_>,
    _: &mut socialteach_social::SocialCues,
    _: &LiveConfig,
    _: Arc<AtomicBool>,
    _: Option<&mut dyn live::PeoplePerceiver>,
    _: Option<live::Beside<'_>>,
) -> Result<live::LiveSummary, Failure> {
    Err(Failure::other(
        "--ros2 needs the ROS 2 transport, which this build was made without (--no-default-features): build the default binary, `cargo build --release -p socialteach`".into(),
    ))
}

#[derive(Args)]
pub struct ReplayArgs {
    #[command(flatten)]
    yarp: YarpArgs,
    /// The session to play.
    #[arg(long)]
    session: PathBuf,
    /// Port name prefix.
    #[arg(long, default_value = "/replay")]
    prefix: String,
    /// Playback speed (1 = recorded rate).
    #[arg(long, default_value_t = 1.0)]
    rate: f64,
    /// Connect to a live loop with this prefix (e.g. /socialteach).
    #[arg(long)]
    connect: Option<String>,
    /// What the scripted teacher says after the robot greets them; default "this is the
    /// LABEL" when the session's ground truth has one category, else silent (as with
    /// `--say ""`).
    #[arg(long)]
    say: Option<String>,
    /// Seconds between the greeting and the teacher's words.
    #[arg(long, default_value_t = 1.0)]
    say_delay: f64,
    /// Send each frame only when the loop (--connect) has reported the one before done on its
    /// state:o, waiting at most SECONDS per frame: no frame is dropped however loaded the
    /// machines, the same session gives the same run, and --rate is ignored (as fast as the
    /// loop goes). The teacher's words then come --say-delay seconds of recorded time after the
    /// greeting.
    #[arg(long, value_name = "SECONDS", num_args = 0..=1, default_missing_value = "60", requires = "connect")]
    lockstep: Option<f64>,
    /// Show the frames being played in a browser at ADDR (IP:PORT; default 127.0.0.1 and a
    /// free port, printed at start): each frame with its people, what the teacher said and
    /// the robot answered, and (with --lockstep) the loop's state as it reported it.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:0")]
    view: Option<String>,
}

/// The live view at `addr` (`--view` of `run`, `replay` and `demo`), its address printed.
pub(crate) fn start_view(
    addr: &str,
    commands: bool,
) -> Result<socialteach_view::ViewServer, Failure> {
    let server = socialteach_view::ViewServer::start(
        addr,
        commands,
        socialteach_social::EyeContactParams::default().window_s,
    )?;
    eprintln!(
        "socialteach: view at http://{}/{}",
        server.addr(),
        match server.token() {
            Some(t) => format!(" (commands on; the page's token: {t})"),
            None => String::new(),
        }
    );
    Ok(server)
}

pub fn replay(a: ReplayArgs) -> Result<(), Failure> {
    let ns = a.yarp.name_server("replay")?;
    let session = Session::open(&a.session)?;
    let say = match a.say {
        Some(s) if s.trim().is_empty() => None,
        Some(s) => Some(s),
        None => session.read_ground_truth()?.and_then(|gt| {
            (gt.categories.len() == 1).then(|| format!("this is the {}", gt.categories[0].name))
        }),
    };
    let config = ReplayConfig {
        prefix: a.prefix,
        rate: a.rate,
        connect: a.connect,
        say,
        say_delay_s: a.say_delay,
        lockstep: a.lockstep,
        ..ReplayConfig::default()
    };
    socialteach_types::params::ParamGuard::check(&config)?;
    let view = a
        .view
        .as_deref()
        .map(|addr| start_view(addr, false))
        .transpose()?;
    let stop = stop_on_ctrl_c();
    let sum = replay::replay_shown(
        &ns,
        &session,
        &config,
        &stop,
        view.as_ref().map(|v| v.sink() as _),
    )?;
    let text = serde_json::to_string_pretty(&sum).map_err(|e| Failure::other(e.to_string()))?;
    outln!("{text}");
    Ok(())
}
