//! The gaze controller: a target pixel and its depth become azimuth / elevation of the gaze,
//! reached through first-order neck and eye dynamics (iKinGazeCtrl's time constants, 0.70 s
//! and 0.20 s): the eyes move fast, the neck follows and the eyes re-centre, the sum being the
//! gaze. Targets are emitted as iKinGazeCtrl `angles:i` bottles `(abs azi ele ver)` in degrees.

use serde::{Deserialize, Serialize};
use socialteach_types::Intrinsics;
use socialteach_yarp::Value;

/// The controller's time constants.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GazeParams {
    /// Neck time constant, seconds.
    pub neck_tau_s: f64,
    /// Eyes time constant, seconds.
    pub eyes_tau_s: f64,
}

impl socialteach_types::params::ParamGuard for GazeParams {
    type Checked = ();

    /// Both time constants finite and > 0.
    fn check(&self) -> std::result::Result<(), socialteach_types::params::ParamError> {
        use socialteach_types::params::positive;
        positive("neck_tau_s", self.neck_tau_s)?;
        positive("eyes_tau_s", self.eyes_tau_s)?;
        Ok(())
    }
}

impl Default for GazeParams {
    fn default() -> Self {
        Self {
            neck_tau_s: 0.70,
            eyes_tau_s: 0.20,
        }
    }
}

/// Head-and-eyes state, degrees; azimuth positive to the robot's left (image left), elevation
/// positive up.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GazeState {
    /// Neck azimuth.
    pub neck_azi: f64,
    /// Neck elevation.
    pub neck_ele: f64,
    /// Eyes azimuth (relative to the neck).
    pub eyes_azi: f64,
    /// Eyes elevation (relative to the neck).
    pub eyes_ele: f64,
}

impl GazeState {
    /// Where the eyes point: neck plus eyes.
    pub fn gaze(&self) -> (f64, f64) {
        (self.neck_azi + self.eyes_azi, self.neck_ele + self.eyes_ele)
    }
}

/// The gaze controller: where the robot looks, moving towards its last target.
#[derive(Clone, Debug)]
pub struct GazeController {
    /// The time constants.
    pub params: GazeParams,
    /// Where the head and eyes are now.
    pub state: GazeState,
    target: Option<(f64, f64)>,
}

impl GazeController {
    /// A controller looking straight ahead with no target.
    pub fn new(params: GazeParams) -> Self {
        Self {
            params,
            state: GazeState::default(),
            target: None,
        }
    }

    /// The absolute gaze angles of pixel (u, v) at depth `z_m` seen with the current gaze.
    pub fn angles_of(&self, k: &Intrinsics, u: f64, v: f64, z_m: f64) -> Option<(f64, f64)> {
        let p = k.deproject(u, v, z_m)?;
        let azi = (-p.x).atan2(p.z).to_degrees();
        let ele = (-p.y).atan2(p.x.hypot(p.z)).to_degrees();
        let (ga, ge) = self.state.gaze();
        Some((ga + azi, ge + ele))
    }

    /// Sets the target to pixel (u, v) at `z_m`; returns the `angles:i` bottle.
    pub fn look_at(&mut self, k: &Intrinsics, u: f64, v: f64, z_m: f64) -> Option<Value> {
        let (azi, ele) = self.angles_of(k, u, v, z_m)?;
        self.target = Some((azi, ele));
        Some(Value::List(vec![
            Value::Str("abs".into()),
            Value::Float(azi),
            Value::Float(ele),
            Value::Float(0.0),
        ]))
    }

    /// Advances the dynamics by `dt_s`.
    pub fn advance(&mut self, dt_s: f64) {
        let Some((ta, te)) = self.target else { return };
        let s = &mut self.state;
        let a_eyes = 1.0 - (-dt_s / self.params.eyes_tau_s).exp();
        let a_neck = 1.0 - (-dt_s / self.params.neck_tau_s).exp();
        // The neck moves towards the target; the eyes cover the remaining error.
        s.neck_azi += a_neck * (ta - s.neck_azi);
        s.neck_ele += a_neck * (te - s.neck_ele);
        let (ea, ee) = (ta - s.neck_azi, te - s.neck_ele);
        s.eyes_azi += a_eyes * (ea - s.eyes_azi);
        s.eyes_ele += a_eyes * (ee - s.eyes_ele);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reaches_the_target_with_the_eyes_first() {
        let k = Intrinsics::default();
        let mut g = GazeController::new(GazeParams::default());
        // A point 0.5 m to the image right at 1 m: azimuth -26.6 degrees.
        let u = k.cx + k.fx * 0.5;
        g.look_at(&k, u, k.cy, 1.0).unwrap();
        g.advance(0.2);
        let (a, _) = g.state.gaze();
        assert!(
            g.state.eyes_azi.abs() > g.state.neck_azi.abs(),
            "{:?}",
            g.state
        );
        assert!(a < -10.0 && a > -26.6, "{a}");
        for _ in 0..50 {
            g.advance(0.1);
        }
        let (a, e) = g.state.gaze();
        assert!((a + 26.565).abs() < 0.05 && e.abs() < 1e-6, "{a} {e}");
        assert!(
            g.state.eyes_azi.abs() < 0.1,
            "eyes re-centred: {:?}",
            g.state
        );
    }
}
