//! Tracking the range profile and detecting the edges of planar patches (paper section 3).
//!
//! A [`Tracker`] runs a [`PlaneModel`] (the paper's gamma-free EKF, [`GammaFree`]; the
//! known-angle EKF, [`KnownAngle`]; or the range-only EKF with tremor, [`RangeOnly`]) over the range samples and applies a decision rule to the
//! validation gate (the normalised innovation squared against a chi-square threshold):
//!
//! - [`DecisionRule::FirstFailure`] is the paper's: the first sample outside the gate is a
//!   feature, decided at once, and the model is re-initialised from it.
//! - [`DecisionRule::Confirm`] holds the first failing sample as a candidate and decides with the
//!   next sample: if that one fits the old surface again, the candidate was a one-sample glitch
//!   (a spurious return) and is dropped; if it fails too, or stays off the old surface on the
//!   candidate's side by most of a deviation more than a tenth of the range (`held_off`: a
//!   moving pivot's gate, widened while it coasted, may still take it), the candidate is the
//!   feature (decided one sample later) and the model restarts from the two new samples. A
//!   return the old surface cannot predict at all (with a pitch, beyond a floor's horizon, on
//!   a track of at least six samples) fails it without bound: it confirms a candidate before
//!   it, or becomes the candidate itself (`off_plane`). With a pitch, the old
//!   surface's model is kept for a short while ([`TrackerConfig::return_window_s`]): a beam
//!   that comes back across the edge before the new track is sure of its surface (a walking
//!   hand's wobble, a turnaround) is the edge crossed back, and the old track goes on.
//!
//! Samples without a return are reported and never filled in; the surface hypothesis survives a
//! gap of at most `max_gap_samples` (so that an edge hidden by a dropout is still found), and
//! a longer gap ends the track.
//!
//! Everything here is fixed-size and allocation-free.

mod gamma_free;
mod known_angle;
pub mod lag;
pub mod moving;
mod noise;
mod range_only;
pub mod stats;
pub mod tuned;

pub use gamma_free::{GammaFree, eq10, eq10_jacobian};
pub use known_angle::KnownAngle;
pub use moving::{GaitBank, MovingConfig, MovingPivot};
pub use noise::ObservationNoise;
pub use range_only::RangeOnly;

use crate::sample::RangeSample;

/// The prior prediction of the next observation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prediction {
    /// Predicted range, metres.
    pub range_m: f64,
    /// Variance of the prediction (without observation noise), square metres.
    pub variance_m2: f64,
    /// How the predicted range changes with the pitch, metres per radian (0 for a model that
    /// does not take the pitch).
    pub slope_m_rad: f64,
}

/// A model of the range profile of one planar patch (the filter of a [`Tracker`]).
pub trait PlaneModel {
    /// Forget the current patch.
    fn reset(&mut self);
    /// Whether the model has seen enough samples to predict.
    fn ready(&self) -> bool;
    /// Feed a sample while not [`PlaneModel::ready`].
    fn init(&mut self, pitch_rad: Option<f64>, z_m: f64, r_m2: f64);
    /// Predict the next sample (at `pitch_rad`, when the model uses it); `None` when the model
    /// cannot (e.g. the predicted beam misses the plane).
    fn predict(&mut self, pitch_rad: Option<f64>) -> Option<Prediction>;
    /// Correct the last prediction with its observation; returns the filtered range.
    fn correct(&mut self, z_m: f64, r_m2: f64) -> f64;
    /// Accept the last prediction without an observation (a rejected or missing sample).
    fn coast(&mut self);
    /// A sample passes that the model need not predict (a missing return, or the beam beyond
    /// an edge from a surface kept for the beam's return): the same as [`PlaneModel::predict`]
    /// then [`PlaneModel::coast`], for a model whose prediction moves its state on (in time);
    /// a model whose prediction changes nothing may skip the work.
    fn pass(&mut self, pitch_rad: Option<f64>) {
        let _ = self.predict(pitch_rad);
        self.coast();
    }
    /// The index, time and optical-centre acceleration (`[forward, up]`, m/s^2, when an IMU
    /// gives it) of the sample the next call of [`PlaneModel::init`] or [`PlaneModel::predict`]
    /// is about (for models that follow the hand's motion in time).
    fn at_sample(&mut self, _index: u64, _t_s: f64, _accel_m_s2: Option<[f64; 2]>) {}
    /// A sample without a return while no track runs: its time and acceleration, for models
    /// that follow the hand's motion between tracks (its speed must be integrated through every
    /// sample, not only those on a surface).
    fn idle(&mut self, _t_s: f64, _accel_m_s2: Option<[f64; 2]>) {}
    /// Whether this sample's innovation may teach the pitch's lag ([`lag`]): not while a gait
    /// moves the pivot in step with the pitch's wobble.
    fn teaches_lag(&self) -> bool {
        true
    }
}

/// Any model, chosen at run time.
// The range-only bank is the largest (about 1.5 KB): boxing it would need an allocator, which
// the core does without; that much stack is fine even on a microcontroller.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AnyModel {
    /// The paper's model.
    GammaFree(GammaFree),
    /// The known-angle model.
    KnownAngle(KnownAngle),
    /// The range-only model with tremor.
    RangeOnly(RangeOnly),
    /// The known-angle model over a moving pivot (a walking hand).
    Moving(MovingPivot),
    /// Pitch only: a still and a walking moving-pivot model, the more probable one deciding.
    GaitBank(GaitBank),
}

macro_rules! dispatch {
    ($self:ident, $m:ident => $e:expr) => {
        match $self {
            AnyModel::GammaFree($m) => $e,
            AnyModel::KnownAngle($m) => $e,
            AnyModel::RangeOnly($m) => $e,
            AnyModel::Moving($m) => $e,
            AnyModel::GaitBank($m) => $e,
        }
    };
}

impl PlaneModel for AnyModel {
    #[inline]
    fn reset(&mut self) {
        dispatch!(self, m => m.reset())
    }
    #[inline]
    fn ready(&self) -> bool {
        dispatch!(self, m => m.ready())
    }
    #[inline]
    fn init(&mut self, pitch_rad: Option<f64>, z_m: f64, r_m2: f64) {
        dispatch!(self, m => m.init(pitch_rad, z_m, r_m2))
    }
    #[inline]
    fn predict(&mut self, pitch_rad: Option<f64>) -> Option<Prediction> {
        dispatch!(self, m => m.predict(pitch_rad))
    }
    #[inline]
    fn correct(&mut self, z_m: f64, r_m2: f64) -> f64 {
        dispatch!(self, m => m.correct(z_m, r_m2))
    }
    #[inline]
    fn coast(&mut self) {
        dispatch!(self, m => m.coast())
    }
    #[inline]
    fn pass(&mut self, pitch_rad: Option<f64>) {
        dispatch!(self, m => m.pass(pitch_rad))
    }
    #[inline]
    fn at_sample(&mut self, index: u64, t_s: f64, accel_m_s2: Option<[f64; 2]>) {
        dispatch!(self, m => m.at_sample(index, t_s, accel_m_s2))
    }
    #[inline]
    fn idle(&mut self, t_s: f64, accel_m_s2: Option<[f64; 2]>) {
        dispatch!(self, m => m.idle(t_s, accel_m_s2))
    }
    #[inline]
    fn teaches_lag(&self) -> bool {
        dispatch!(self, m => m.teaches_lag())
    }
}

/// What kind of edge a feature is, from the local geometry.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FeatureKind {
    /// The range jumps nearer (a step up or an obstacle seen from above its edge, a drop-off's
    /// edge on a downward pivot).
    JumpNearer,
    /// The range jumps farther (the edge of a drop-off or a step down).
    JumpFarther,
    /// The range is continuous and its slope changes (the foot or top of a riser or a wall).
    Crease,
}

impl FeatureKind {
    /// The edge crossed the other way.
    pub fn reversed(self) -> FeatureKind {
        match self {
            FeatureKind::JumpNearer => FeatureKind::JumpFarther,
            FeatureKind::JumpFarther => FeatureKind::JumpNearer,
            FeatureKind::Crease => FeatureKind::Crease,
        }
    }

    /// Snake-case name, as in the JSON formats.
    pub fn name(self) -> &'static str {
        match self {
            FeatureKind::JumpNearer => "jump_nearer",
            FeatureKind::JumpFarther => "jump_farther",
            FeatureKind::Crease => "crease",
        }
    }
}

/// A detected feature: the edge of a planar patch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Feature {
    /// Index of the first sample on the new surface.
    pub index: u64,
    /// Index of the sample at which the detector decided (the user feels the cue here).
    pub decided_index: u64,
    /// Time of the feature sample, seconds.
    pub t_s: f64,
    /// Time of the deciding sample, seconds.
    pub decided_t_s: f64,
    /// Kind of edge.
    pub kind: FeatureKind,
    /// Range the old surface predicted at the feature sample, metres.
    pub range_before_m: f64,
    /// Range measured at the feature sample, metres.
    pub range_after_m: f64,
    /// Pitch at the feature sample, when known.
    pub pitch_rad: Option<f64>,
}

/// How gate failures become features.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DecisionRule {
    /// The paper's rule: the first failure is a feature.
    FirstFailure,
    /// Confirm with the next sample; a single failure followed by a fit is a glitch.
    Confirm,
}

/// What the tracker did with one sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// No return: reported, never filled in.
    NoReturn,
    /// The model is collecting samples to start a track.
    Initialising,
    /// The sample fits the tracked surface.
    Tracking,
    /// The sample failed the gate and waits for the next one to decide.
    Candidate,
    /// The sample decided a feature (see [`Step::feature`]).
    Decided,
}

/// The tracker's output for one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// Sample index (0-based, counting every sample pushed).
    pub index: u64,
    /// What happened.
    pub status: Status,
    /// Predicted range for this sample, when a track was running, metres.
    pub predicted_m: Option<f64>,
    /// Filtered range after the update, when the sample was accepted, metres.
    pub filtered_m: Option<f64>,
    /// Normalised innovation squared.
    pub nis: Option<f64>,
    /// A feature decided at this sample.
    pub feature: Option<Feature>,
    /// A previous candidate that this sample showed to be a one-sample glitch.
    pub glitch_index: Option<u64>,
}

/// Tracker settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerConfig {
    /// Observation noise (Eq 12 or a lidar's).
    pub noise: ObservationNoise,
    /// Probability that a sample on the tracked plane passes the gate (the paper's 0.99).
    pub gate_probability: f64,
    /// With [`DecisionRule::Confirm`], the gate the sample after a candidate must also fail for
    /// the candidate to become a feature (a stricter one keeps chance pairs out), unless it
    /// stays well off on the candidate's side (see the module doc).
    pub confirm_gate_probability: f64,
    /// Decision rule.
    pub rule: DecisionRule,
    /// Longest run of no-return samples the surface hypothesis survives.
    pub max_gap_samples: u32,
    /// Drift test for creases (with [`DecisionRule::Confirm`]): a two-sided CUSUM of the
    /// normalised innovations of accepted samples, `g = max(0, g + e - drift)`; a crease is
    /// declared when `g` exceeds `threshold`, at the sample where `g` last left zero.
    /// A threshold of 0 disables it.
    pub cusum: Cusum,
    /// Edges farther than this (both sides of them) are tracked across silently, not reported:
    /// beyond the cane's working range a range-only model sees the floor at a grazing angle, where
    /// tremor and noise swamp the profile's shape. `f64::INFINITY` reports everything.
    pub max_feature_range_m: f64,
    /// After a confirmed feature, how long the old surface's track is kept, seconds: a sample
    /// that fits it again while the new track is starting (or fails the new one) is the beam
    /// back on the old surface (a wobble or a turnaround across the edge), a feature of the
    /// opposite kind, and the old track goes on. 0 disables it.
    pub return_window_s: f64,
    /// Whether to learn the pitch's lag behind the range and advance the pitch by it
    /// ([`lag`]).
    pub learn_lag: bool,
}

/// How far back across the edge the beam must be to be back on the old surface, radians (a
/// standing hand's tremor dithers the beam across an edge by a few tenths of a degree).
const RETURN_MARGIN_RAD: f64 = 1.5 * (core::f64::consts::PI / 180.0);

/// A candidate whose next sample stays off the old surface by this share of its deviation is an
/// edge, though the confirmation gate took the next sample ([`held_off`]; `vcane eval --split
/// tune`: pitch only walking 84.6 / 84.5 % to 89.6 / 87.2 % recall at 0.28 / 0.24 to 0.27 / 0.27
/// false a sweep, with acceleration +0.6-0.8 points, standing as before; a share of 1.0 gained
/// half as much, 0.5 the same).
const HELD_OFF_SHARE: f64 = 0.7;

/// ... if the candidate's own deviation is more than this share of its range (the paper's jumps
/// are 5 %: at 0.05 or 0.08 pitch only walking gained a point more but 0.02-0.1 more false a
/// sweep; at 0.12 a point less).
const HELD_OFF_JUMP: f64 = 0.1;

/// Accepted samples a track needs before a return it cannot predict counts as another
/// surface's: a track just started on a spurious return predicts nonsense.
const OFF_PLANE_MIN_SAMPLES: usize = 6;

/// The old surface's track after a feature (see [`TrackerConfig::return_window_s`]).
#[derive(Clone, Copy, Debug)]
struct Previous<M> {
    model: M,
    /// The feature that left it.
    kind: FeatureKind,
    /// Until when it is kept, seconds.
    until_t_s: f64,
    /// Where the edge was crossed (pitch, or index when unknown) and on which side of it the
    /// old surface lies (the sign of the last position on it from the edge): only a beam
    /// back on that side is back on the old surface.
    edge_pos: f64,
    old_side: f64,
}

/// Parameters of the crease drift test.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cusum {
    /// Allowance per sample, in standard deviations.
    pub drift: f64,
    /// Decision threshold, in standard deviations (0 disables the test).
    pub threshold: f64,
    /// Largest contribution of one sample, in standard deviations (so that no single sample
    /// decides alone: that is the gate's job).
    pub clip: f64,
}

impl Cusum {
    /// No drift test.
    pub const OFF: Cusum = Cusum { drift: 0.0, threshold: 0.0, clip: 0.0 };
    /// The tuned test (`vcane eval`): allowance 1 sigma, threshold 4 sigma, at most 4 sigma a
    /// sample.
    pub const DEFAULT: Cusum = Cusum { drift: 1.0, threshold: 4.0, clip: 4.0 };
}

#[derive(Clone, Copy, Debug)]
struct Candidate {
    index: u64,
    t_s: f64,
    z_m: f64,
    r_m2: f64,
    pitch_rad: Option<f64>,
    accel_m_s2: Option<[f64; 2]>,
    predicted_m: f64,
    innovation_m: f64,
}

const HISTORY: usize = 32;

/// The accepted samples of the current track, newest last (fixed capacity).
#[derive(Clone, Copy, Debug)]
struct History {
    items: [Option<Candidate>; HISTORY],
    next: usize,
}

impl History {
    const EMPTY: History = History { items: [None; HISTORY], next: 0 };

    fn push(&mut self, c: Candidate) {
        self.items[self.next % HISTORY] = Some(c);
        self.next += 1;
    }

    fn clear(&mut self) {
        // Only the slots written since are read: the old ones need no wiping.
        self.next = 0;
    }

    /// The newest sample's range.
    fn last_z(&self) -> Option<f64> {
        self.next.checked_sub(1).and_then(|k| self.items[k % HISTORY]).map(|c| c.z_m)
    }

    /// Samples with index >= `from`, oldest first.
    fn since(&self, from: u64) -> impl Iterator<Item = Candidate> + '_ {
        let n = self.next.min(HISTORY);
        (0..n).filter_map(move |k| self.items[(self.next - n + k) % HISTORY]).filter(move |c| c.index >= from)
    }
}

#[derive(Clone, Copy, Debug, Default)]
struct Side {
    g: f64,
    start: Option<Candidate>,
}

impl Side {
    /// Add `e` (already signed for this side); returns the change point when over threshold.
    fn add(&mut self, e: f64, c: &Candidate, p: &Cusum) -> Option<Candidate> {
        let before = self.g;
        self.g = (self.g + e.clamp(-p.clip, p.clip) - p.drift).max(0.0);
        if self.g <= 0.0 {
            self.start = None;
        } else if before <= 0.0 {
            self.start = Some(*c);
        }
        if self.g > p.threshold { self.start } else { None }
    }
}

/// A range-profile tracker: a plane model plus a decision rule.
#[derive(Clone, Debug)]
pub struct Tracker<M: PlaneModel> {
    model: M,
    cfg: TrackerConfig,
    gate: f64,
    confirm_gate: f64,
    next_index: u64,
    gap: u32,
    pending: Option<Candidate>,
    /// Position (pitch, or index when unknown) of the last accepted sample.
    last_pos: Option<f64>,
    history: History,
    up: Side,
    down: Side,
    previous: Option<Previous<M>>,
    lag: lag::LagEstimate,
}

impl<M: PlaneModel + Clone> Tracker<M> {
    /// A tracker over `model`.
    pub fn new(model: M, cfg: TrackerConfig) -> Self {
        let gate = stats::chi2_1dof_threshold(cfg.gate_probability);
        let confirm_gate = stats::chi2_1dof_threshold(cfg.confirm_gate_probability);
        Tracker {
            model,
            cfg,
            gate,
            confirm_gate,
            next_index: 0,
            gap: 0,
            pending: None,
            last_pos: None,
            history: History::EMPTY,
            up: Side::default(),
            down: Side::default(),
            previous: None,
            lag: lag::LagEstimate::default(),
        }
    }

    /// The same tracker for segmenting surfaces rather than cueing edges: no returns to the old
    /// surface ([`TrackerConfig::return_window_s`]) and no learned lag
    /// ([`TrackerConfig::learn_lag`]).
    pub fn for_surfaces(mut self) -> Self {
        self.cfg.return_window_s = 0.0;
        self.cfg.learn_lag = false;
        self.previous = None;
        self
    }

    /// The pitch's lag behind the range the pitch is advanced by, seconds: learned so far, or
    /// 0 without [`TrackerConfig::learn_lag`].
    pub fn lag_s(&self) -> f64 {
        if self.cfg.learn_lag { self.lag.lag_s } else { 0.0 }
    }

    /// The settings.
    pub fn config(&self) -> &TrackerConfig {
        &self.cfg
    }

    /// The plane model (for diagnostics).
    pub fn model(&self) -> &M {
        &self.model
    }

    /// Start a new track from the given samples (oldest first).
    fn restart(&mut self, samples: impl IntoIterator<Item = Candidate>) {
        self.model.reset();
        self.history.clear();
        self.up = Side::default();
        self.down = Side::default();
        self.pending = None;
        self.previous = None;
        self.lag.new_track();
        for c in samples {
            self.feed(c);
        }
    }

    /// The old surface's prediction for this sample and its normalised innovation, while it
    /// is kept (see [`TrackerConfig::return_window_s`]).
    fn previous_fit(&mut self, this: &Candidate, s: &RangeSample) -> Option<(Prediction, f64)> {
        let prev = self.previous.as_mut()?;
        let pos = this.pitch_rad.unwrap_or(this.index as f64);
        if !(s.t_s <= prev.until_t_s) {
            self.previous = None;
            return None;
        }
        prev.model.at_sample(this.index, s.t_s, s.accel_m_s2);
        if !((pos - prev.edge_pos) * libm::copysign(1.0, prev.old_side) > RETURN_MARGIN_RAD) {
            prev.model.pass(s.pitch_rad);
            return None; // still beyond the edge: not back (the old track coasts on)
        }
        let Some(p) = prev.model.predict(s.pitch_rad) else {
            self.previous = None;
            return None;
        };
        let nu = this.z_m - p.range_m;
        Some((p, nu * nu / (p.variance_m2 + this.r_m2)))
    }

    /// Whether the sample is the beam back on the old surface: it fits the old track, and the
    /// new track is not ready or fits it worse (`nis_new`).
    fn is_return(&self, old: Option<(Prediction, f64)>, nis_new: Option<f64>) -> bool {
        old.is_some_and(|(_, nis_old)| nis_old <= self.gate && nis_new.is_none_or(|n| n > self.gate))
    }

    /// The beam is back on the old surface: the old track goes on from this sample, the new one
    /// is kept in its place, and the feature is the last one reversed.
    fn take_return(
        &mut self,
        this: &mut Candidate,
        old: Option<(Prediction, f64)>,
        new_pred_m: Option<f64>,
    ) -> Option<Feature> {
        let ((old, _), mut prev) = (old?, self.previous.take()?);
        prev.model.correct(this.z_m, this.r_m2);
        // A sample that failed the new track just before was already back over the edge.
        let first = self.pending.unwrap_or(*this);
        let kind = prev.kind.reversed();
        let before_m = new_pred_m.or(self.history.last_z()).unwrap_or(this.z_m);
        let mut newer = core::mem::replace(&mut self.model, prev.model);
        self.history.clear();
        self.up = Side::default();
        self.down = Side::default();
        self.pending = None;
        self.last_pos = Some(this.pitch_rad.unwrap_or(this.index as f64));
        this.predicted_m = old.range_m;
        this.innovation_m = this.z_m - old.range_m;
        self.history.push(*this);
        if newer.ready() {
            if new_pred_m.is_some() {
                newer.coast();
            }
            let pos = this.pitch_rad.unwrap_or(this.index as f64);
            // The new surface lies beyond the edge: the other side of it from here.
            self.previous = Some(Previous {
                model: newer,
                kind,
                until_t_s: this.t_s + self.cfg.return_window_s,
                edge_pos: prev.edge_pos,
                old_side: prev.edge_pos - pos,
            });
        }
        let f = Feature { range_before_m: before_m, ..feature(&first, this.index, this.t_s, kind) };
        self.reportable(this).then_some(f)
    }

    /// The step of a sample that is the beam back on the old surface ([`Tracker::take_return`]).
    fn returned(
        &mut self,
        mut step: Step,
        this: &mut Candidate,
        old: Option<(Prediction, f64)>,
        new_pred_m: Option<f64>,
    ) -> Step {
        step.feature = self.take_return(this, old, new_pred_m);
        step.status = if step.feature.is_some() { Status::Decided } else { Status::Tracking };
        step
    }

    /// The old surface's track follows a sample that was not a return to it.
    fn previous_coasts(&mut self) {
        if let Some(prev) = &mut self.previous {
            prev.model.coast();
        }
    }

    /// Feed an accepted sample to the model (initialising or correcting).
    fn feed(&mut self, c: Candidate) {
        self.model.at_sample(c.index, c.t_s, c.accel_m_s2);
        if self.model.ready() {
            if self.model.predict(c.pitch_rad).is_some() {
                self.model.correct(c.z_m, c.r_m2);
            } else {
                self.model.reset();
                self.model.init(c.pitch_rad, c.z_m, c.r_m2);
            }
        } else {
            self.model.init(c.pitch_rad, c.z_m, c.r_m2);
        }
        self.last_pos = Some(c.pitch_rad.unwrap_or(c.index as f64));
        self.history.push(c);
    }

    /// A return where the surface's model cannot predict one (the beam leaves its plane, as
    /// over a floor's horizon): the return comes from another surface. Under the confirmation
    /// rule a candidate before it is thereby confirmed, held off without bound; with none, this
    /// sample becomes the candidate, confirmed by the next one that the surface cannot take.
    fn off_plane(&mut self, mut step: Step, this: Candidate) -> Step {
        step.status = Status::Initialising;
        // Without a pitch there is no horizon: a range-only model fails to predict for want of
        // a fit.
        let horizon = this.pitch_rad.is_some() && self.history.next >= OFF_PLANE_MIN_SAMPLES;
        if self.cfg.rule != DecisionRule::Confirm || !horizon {
            self.restart([this]);
            return step;
        }
        let Some(c) = self.pending.take() else {
            self.model.coast();
            self.pending = Some(this);
            step.status = Status::Candidate;
            return step;
        };
        // Beyond the plane's horizon the old surface lies infinitely far: the new one is nearer.
        let kind = if c.innovation_m == 0.0 {
            FeatureKind::JumpNearer
        } else {
            kind_first_failure(c.innovation_m, c.predicted_m)
        };
        if self.reportable(&c) {
            step.feature = Some(feature(&c, this.index, this.t_s, kind));
            step.status = Status::Decided;
        }
        self.restart([c, this]);
        step
    }

    /// Whether an edge at this candidate is within the range where features are reported.
    fn reportable(&self, c: &Candidate) -> bool {
        c.z_m.min(c.predicted_m) <= self.cfg.max_feature_range_m
    }

    /// Process one sample (samples must come in time order).
    pub fn push(&mut self, s: &RangeSample) -> Step {
        let (rate, s) = if self.cfg.learn_lag {
            let (rate, pitch_rad) = self.lag.advance(s.t_s, s.pitch_rad);
            (rate, &RangeSample { pitch_rad, ..*s })
        } else {
            (None, s)
        };
        let index = self.next_index;
        self.next_index += 1;
        let mut step = Step {
            index,
            status: Status::NoReturn,
            predicted_m: None,
            filtered_m: None,
            nis: None,
            feature: None,
            glitch_index: None,
        };
        let z = match s.range_m {
            Some(z) if z.is_finite() && z > 0.0 => z,
            _ => {
                self.gap += 1;
                if self.gap > self.cfg.max_gap_samples {
                    self.restart([]);
                }
                if let Some(prev) = &mut self.previous {
                    prev.model.at_sample(index, s.t_s, s.accel_m_s2);
                    prev.model.pass(s.pitch_rad);
                }
                if self.model.ready() {
                    // Advance the time-indexed model across the missing sample.
                    self.model.at_sample(index, s.t_s, s.accel_m_s2);
                    self.model.pass(s.pitch_rad);
                } else {
                    self.model.idle(s.t_s, s.accel_m_s2);
                }
                return step;
            }
        };
        self.gap = 0;
        let pos = s.pitch_rad.unwrap_or(index as f64);
        let r = self.cfg.noise.variance_m2(z);
        let mut this = Candidate {
            index,
            t_s: s.t_s,
            z_m: z,
            r_m2: r,
            pitch_rad: s.pitch_rad,
            accel_m_s2: s.accel_m_s2,
            predicted_m: z,
            innovation_m: 0.0,
        };
        let old = self.previous_fit(&this, s);
        if !self.model.ready() {
            if self.is_return(old, None) {
                return self.returned(step, &mut this, old, None);
            }
            self.previous_coasts();
            self.pending = None;
            self.feed(this);
            step.status = Status::Initialising;
            return step;
        }
        self.model.at_sample(index, s.t_s, s.accel_m_s2);
        let Some(pred) = self.model.predict(s.pitch_rad) else {
            if self.is_return(old, None) {
                return self.returned(step, &mut this, old, None);
            }
            return self.off_plane(step, this);
        };
        let nu = z - pred.range_m;
        let r_lag = r + rate.map_or(0.0, |rate| self.lag.variance_m2(pred.slope_m_rad, rate));
        let s2 = pred.variance_m2 + r_lag;
        let nis = nu * nu / s2;
        step.predicted_m = Some(pred.range_m);
        step.nis = Some(nis);
        if self.is_return(old, Some(nis)) {
            return self.returned(step, &mut this, old, Some(pred.range_m));
        }
        self.previous_coasts();
        this.predicted_m = pred.range_m;
        this.innovation_m = nu;
        // Against the gate without the division (`nis` is only reported): the next sample's
        // state waits on this decision.
        let pass = nu * nu <= s2 * if self.pending.is_some() { self.confirm_gate } else { self.gate };
        match (self.cfg.rule, self.pending.take()) {
            (_, None) if pass => {
                if let Some(rate) = rate {
                    let teach =
                        self.model.teaches_lag().then_some((nu, pred.variance_m2 + r, pred.slope_m_rad));
                    self.lag.accept(s.t_s, rate, teach);
                }
                step.filtered_m = Some(self.model.correct(z, r_lag));
                step.status = Status::Tracking;
                self.last_pos = Some(pos);
                self.history.push(this);
                if self.cfg.rule == DecisionRule::Confirm && self.cfg.cusum.threshold > 0.0 {
                    let e = nu / libm::sqrt(s2);
                    let p = self.cfg.cusum;
                    let hit = self.up.add(e, &this, &p).or(self.down.add(-e, &this, &p));
                    if let Some(start) = hit {
                        if self.reportable(&start) {
                            step.feature = Some(feature(&start, index, s.t_s, FeatureKind::Crease));
                            step.status = Status::Decided;
                        }
                        let h = self.history;
                        self.restart(h.since(start.index));
                    }
                }
            }
            (DecisionRule::FirstFailure, _) => {
                let kind = kind_first_failure(nu, pred.range_m);
                step.feature = Some(feature(&this, index, s.t_s, kind));
                step.status = Status::Decided;
                self.restart([this]);
            }
            (DecisionRule::Confirm, None) => {
                self.model.coast();
                self.pending = Some(this);
                step.status = Status::Candidate;
            }
            (DecisionRule::Confirm, Some(c)) if pass && !held_off(&c, nu) => {
                // The candidate was a one-sample glitch: the old surface goes on.
                step.glitch_index = Some(c.index);
                step.filtered_m = Some(self.model.correct(z, r));
                step.status = Status::Tracking;
                self.last_pos = Some(pos);
                self.history.push(this);
            }
            (DecisionRule::Confirm, Some(c)) => {
                let c_pos = c.pitch_rad.unwrap_or(c.index as f64);
                let kind = kind_confirmed(&c, c_pos, nu, pos, self.last_pos);
                if self.reportable(&c) {
                    step.feature = Some(feature(&c, index, s.t_s, kind));
                    step.status = Status::Decided;
                } else {
                    step.status = Status::Initialising;
                }
                let (old, last_pos) = (self.model.clone(), self.last_pos);
                self.restart([c, this]);
                // Without a pitch there is no side of the edge to come back to.
                let keep = self.cfg.return_window_s > 0.0 && c.pitch_rad.is_some();
                if let Some(last) = last_pos.filter(|_| keep) {
                    self.previous = Some(Previous {
                        model: old,
                        kind,
                        until_t_s: s.t_s + self.cfg.return_window_s,
                        edge_pos: c_pos,
                        old_side: last - c_pos,
                    });
                }
            }
        }
        step
    }
}

/// Whether the sample after a candidate stays off the old surface on the candidate's side, by
/// at least [`HELD_OFF_SHARE`] of the candidate's deviation, itself more than [`HELD_OFF_JUMP`]
/// of the range: an edge whose second sample the old track's widened gate still takes, not a
/// one-sample glitch (a glitch's next sample is back on the surface).
fn held_off(c: &Candidate, nu: f64) -> bool {
    nu * c.innovation_m > 0.0
        && libm::fabs(nu) >= HELD_OFF_SHARE * libm::fabs(c.innovation_m)
        && libm::fabs(c.innovation_m) > HELD_OFF_JUMP * c.predicted_m
}

fn feature(c: &Candidate, decided_index: u64, decided_t_s: f64, kind: FeatureKind) -> Feature {
    Feature {
        index: c.index,
        decided_index,
        t_s: c.t_s,
        decided_t_s,
        kind,
        range_before_m: c.predicted_m,
        range_after_m: c.z_m,
        pitch_rad: c.pitch_rad,
    }
}

fn jump(innovation_m: f64) -> FeatureKind {
    if innovation_m > 0.0 { FeatureKind::JumpFarther } else { FeatureKind::JumpNearer }
}

/// With one failing sample only: a deviation of more than 5 % of range is a jump.
fn kind_first_failure(nu: f64, predicted_m: f64) -> FeatureKind {
    if nu.abs() > 0.05 * predicted_m { jump(nu) } else { FeatureKind::Crease }
}

/// With the candidate and the confirming sample: a crease's deviation from the old surface
/// starts at zero at the edge and grows, so extrapolating the two deviations back must reach
/// zero between the last accepted sample and the candidate; a jump's does not.
fn kind_confirmed(c: &Candidate, c_pos: f64, nu: f64, pos: f64, last: Option<f64>) -> FeatureKind {
    let e1 = c.innovation_m;
    let same_sign = e1 * nu > 0.0;
    if !same_sign || nu.abs() <= e1.abs() || (pos - c_pos).abs() < 1e-12 {
        return jump(e1);
    }
    let zero = c_pos - e1 * (pos - c_pos) / (nu - e1);
    let last = last.unwrap_or(c_pos - (pos - c_pos));
    let span = c_pos - last;
    if span.abs() < 1e-12 {
        return jump(e1);
    }
    // Fraction of the way from the last good sample to the candidate where the deviation
    // starts; a little before it allows for noise.
    let frac = (zero - last) / span;
    if frac > -0.5 { FeatureKind::Crease } else { jump(e1) }
}

#[cfg(test)]
mod tests;
