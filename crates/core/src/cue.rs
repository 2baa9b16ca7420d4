//! What the hand feels or the ear hears: a continuous range cue, and short distinct patterns
//! ("jolts") for features, no return and sensor faults (section 1 of the paper: "special haptic
//! primitives (such as a small jolt)").
//!
//! - The **range cue** maps range to vibration intensity and pulse rate, and to audio pitch
//!   (nearer is stronger, faster and higher), on a configurable curve between limits.
//! - **Patterns** are data: up to [`MAX_SEGMENTS`] segments of (duration, intensity, tone
//!   frequency), so a maker can change them in the configuration file. The defaults differ in
//!   rhythm, not only strength: a step up or obstacle is one long strong buzz; a drop-off is three
//!   short sharp pulses; a crease is two soft pulses; no return is a faint slow tick; a fault is
//!   a long-short-long alarm.
//! - A pattern **pre-empts** the range cue while it plays; it starts at the sample that decides
//!   the feature.

use crate::track::FeatureKind;

/// Most segments in a pattern.
pub const MAX_SEGMENTS: usize = 8;

/// One segment of a pattern.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// Duration, seconds.
    pub duration_s: f64,
    /// Vibration intensity, 0..=1 (0 = pause).
    pub intensity: f64,
    /// Tone frequency, hertz (0 = silence).
    pub tone_hz: f64,
}

/// A cue pattern: a short sequence of segments.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pattern {
    segments: [Segment; MAX_SEGMENTS],
    len: usize,
}

impl Pattern {
    /// A pattern from segments (at most [`MAX_SEGMENTS`]; extra ones are an error).
    pub fn new(segments: &[Segment]) -> Result<Self, &'static str> {
        if segments.is_empty() || segments.len() > MAX_SEGMENTS {
            return Err("a pattern has 1 to 8 segments");
        }
        for s in segments {
            if !(s.duration_s > 0.0 && s.duration_s <= 5.0) {
                return Err("segment durations must be in (0, 5] s");
            }
            if !(0.0..=1.0).contains(&s.intensity) || !(0.0..=20_000.0).contains(&s.tone_hz) {
                return Err("intensity must be 0..=1 and tone 0..=20000 Hz");
            }
        }
        let mut p = Pattern {
            segments: [Segment { duration_s: 0.0, intensity: 0.0, tone_hz: 0.0 }; MAX_SEGMENTS],
            len: 0,
        };
        p.segments[..segments.len()].copy_from_slice(segments);
        p.len = segments.len();
        Ok(p)
    }

    /// The segments.
    pub fn segments(&self) -> &[Segment] {
        &self.segments[..self.len]
    }

    /// Total duration, seconds.
    pub fn duration_s(&self) -> f64 {
        self.segments().iter().map(|s| s.duration_s).sum()
    }

    /// The segment playing `t_s` after the start, or `None` once over.
    pub fn at(&self, t_s: f64) -> Option<Segment> {
        let mut t = t_s;
        if t < 0.0 {
            return None;
        }
        for s in self.segments() {
            if t < s.duration_s {
                return Some(*s);
            }
            t -= s.duration_s;
        }
        None
    }
}

const fn seg(duration_s: f64, intensity: f64, tone_hz: f64) -> Segment {
    Segment { duration_s, intensity, tone_hz }
}

/// Which pattern plays.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Event {
    /// A jump nearer (a step up, an obstacle).
    JumpNearer,
    /// A jump farther (a drop-off).
    JumpFarther,
    /// A crease (foot or top of a riser, wall).
    Crease,
    /// The return was lost.
    NoReturn,
    /// The sensor stopped delivering.
    Fault,
}

impl Event {
    /// The pattern event for a feature kind.
    pub fn of(kind: FeatureKind) -> Event {
        match kind {
            FeatureKind::JumpNearer => Event::JumpNearer,
            FeatureKind::JumpFarther => Event::JumpFarther,
            FeatureKind::Crease => Event::Crease,
        }
    }

    /// Priority: a higher one interrupts a lower one that is playing.
    pub fn priority(self) -> u8 {
        match self {
            Event::NoReturn => 1,
            Event::Crease => 2,
            Event::JumpNearer | Event::JumpFarther => 3,
            Event::Fault => 4,
        }
    }
}

/// The patterns for each event.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Patterns {
    /// Step up, obstacle.
    pub jump_nearer: Pattern,
    /// Drop-off.
    pub jump_farther: Pattern,
    /// Crease.
    pub crease: Pattern,
    /// No return.
    pub no_return: Pattern,
    /// Sensor fault.
    pub fault: Pattern,
}

impl Patterns {
    /// The defaults, easy to tell apart by rhythm.
    pub fn defaults() -> Patterns {
        let p = |s: &[Segment]| {
            Pattern::new(s).unwrap_or(Pattern { segments: [seg(0.1, 1.0, 440.0); MAX_SEGMENTS], len: 1 })
        };
        Patterns {
            // One long strong buzz, low tone.
            jump_nearer: p(&[seg(0.30, 1.0, 220.0)]),
            // Three short sharp pulses, high tone.
            jump_farther: p(&[
                seg(0.06, 1.0, 1760.0),
                seg(0.05, 0.0, 0.0),
                seg(0.06, 1.0, 1760.0),
                seg(0.05, 0.0, 0.0),
                seg(0.06, 1.0, 1760.0),
            ]),
            // Two soft pulses, middle tone.
            crease: p(&[seg(0.08, 0.6, 660.0), seg(0.08, 0.0, 0.0), seg(0.08, 0.6, 660.0)]),
            // A faint tick.
            no_return: p(&[seg(0.04, 0.25, 110.0)]),
            // Long-short-long alarm.
            fault: p(&[
                seg(0.25, 1.0, 880.0),
                seg(0.08, 0.0, 0.0),
                seg(0.08, 1.0, 880.0),
                seg(0.08, 0.0, 0.0),
                seg(0.25, 1.0, 880.0),
            ]),
        }
    }

    /// The pattern for an event.
    pub fn get(&self, e: Event) -> &Pattern {
        match e {
            Event::JumpNearer => &self.jump_nearer,
            Event::JumpFarther => &self.jump_farther,
            Event::Crease => &self.crease,
            Event::NoReturn => &self.no_return,
            Event::Fault => &self.fault,
        }
    }
}

/// How range maps to the continuous cue.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeCue {
    /// Nearest range of the mapping, metres (cue at its strongest).
    pub near_m: f64,
    /// Farthest range, metres (cue at its weakest; beyond it, silence).
    pub far_m: f64,
    /// Shape: 1 linear in range, above 1 emphasises near ranges.
    pub gamma: f64,
    /// Intensity at `near_m` and at `far_m`, 0..=1.
    pub intensity: (f64, f64),
    /// Pulse rate at `near_m` and `far_m`, hertz.
    pub pulse_hz: (f64, f64),
    /// Tone at `near_m` and `far_m`, hertz ("pitch corresponds to distance").
    pub tone_hz: (f64, f64),
}

impl Default for RangeCue {
    fn default() -> Self {
        RangeCue {
            near_m: 0.3,
            far_m: 4.0,
            gamma: 1.5,
            intensity: (0.8, 0.15),
            pulse_hz: (12.0, 2.0),
            tone_hz: (1200.0, 200.0),
        }
    }
}

impl RangeCue {
    /// Position along the mapping: 1 at `near_m`, 0 at `far_m`, `None` beyond.
    fn closeness(&self, range_m: f64) -> Option<f64> {
        if !(range_m.is_finite()) || range_m > self.far_m {
            return None;
        }
        let u = ((self.far_m - range_m) / (self.far_m - self.near_m)).clamp(0.0, 1.0);
        Some(libm::pow(u, self.gamma))
    }

    /// `(intensity, pulse_hz, tone_hz)` for a range; `None` beyond `far_m`.
    pub fn map(&self, range_m: f64) -> Option<(f64, f64, f64)> {
        let c = self.closeness(range_m)?;
        let lerp = |(a, b): (f64, f64)| b + (a - b) * c;
        Some((lerp(self.intensity), lerp(self.pulse_hz), lerp(self.tone_hz)))
    }
}

/// What the actuator should do now.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// Vibration intensity, 0..=1.
    pub intensity: f64,
    /// Tone frequency, hertz (0 = silence).
    pub tone_hz: f64,
    /// The event whose pattern is playing, if any.
    pub pattern: Option<Event>,
}

/// The cue generator: feed it the tracker's outputs, ask it what to play at any time.
#[derive(Clone, Debug)]
pub struct CueEngine {
    patterns: Patterns,
    range: RangeCue,
    playing: Option<(Event, f64)>, // (event, start time)
    range_m: Option<f64>,
    range_t_s: f64,
}

impl CueEngine {
    /// An engine with these patterns and range mapping.
    pub fn new(patterns: Patterns, range: RangeCue) -> Self {
        CueEngine { patterns, range, playing: None, range_m: None, range_t_s: f64::NEG_INFINITY }
    }

    /// A new range reading (or `None` for no return) at `t_s`.
    pub fn range(&mut self, t_s: f64, range_m: Option<f64>) {
        if range_m.is_none() && self.range_m.is_some() {
            self.trigger(t_s, Event::NoReturn);
        }
        self.range_m = range_m;
        self.range_t_s = t_s;
    }

    /// An event at `t_s` (a decided feature, a fault): its pattern starts now unless a pattern
    /// of higher priority is playing.
    pub fn trigger(&mut self, t_s: f64, e: Event) {
        if let Some((cur, start)) = self.playing {
            let over = self.patterns.get(cur).at(t_s - start).is_none();
            if !over && cur.priority() > e.priority() {
                return;
            }
        }
        self.playing = Some((e, t_s));
    }

    /// What to play at `t_s`: a pattern while one plays, else the range cue (a pulse train at the
    /// range's pulse rate, half on, half off), else silence.
    pub fn command(&mut self, t_s: f64) -> Command {
        if let Some((e, start)) = self.playing {
            match self.patterns.get(e).at(t_s - start) {
                Some(s) => return Command { intensity: s.intensity, tone_hz: s.tone_hz, pattern: Some(e) },
                None => self.playing = None,
            }
        }
        match self.range_m.and_then(|r| self.range.map(r)) {
            Some((i, rate, tone)) => {
                let phase = t_s * rate - libm::floor(t_s * rate);
                let on = phase < 0.5;
                Command {
                    intensity: if on { i } else { 0.0 },
                    tone_hz: if on { tone } else { 0.0 },
                    pattern: None,
                }
            }
            None => Command { intensity: 0.0, tone_hz: 0.0, pattern: None },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearer_is_stronger_faster_higher() {
        let c = RangeCue::default();
        let (i1, p1, t1) = c.map(0.5).unwrap();
        let (i2, p2, t2) = c.map(3.0).unwrap();
        assert!(i1 > i2 && p1 > p2 && t1 > t2);
        assert_eq!(c.map(5.0), None);
        assert_eq!(c.map(0.1).unwrap().0, 0.8);
    }

    #[test]
    fn patterns_pre_empt_the_range_cue_and_differ_in_rhythm() {
        let mut e = CueEngine::new(Patterns::defaults(), RangeCue::default());
        e.range(0.0, Some(1.0));
        e.trigger(1.0, Event::JumpFarther);
        assert_eq!(e.command(1.01).pattern, Some(Event::JumpFarther));
        assert_eq!(e.command(1.07).intensity, 0.0, "the gap between pulses");
        // Over: back to the range cue.
        assert_eq!(e.command(2.0).pattern, None);
        // A crease does not interrupt a drop-off; a fault does.
        e.trigger(3.0, Event::JumpFarther);
        e.trigger(3.01, Event::Crease);
        assert_eq!(e.command(3.02).pattern, Some(Event::JumpFarther));
        e.trigger(3.03, Event::Fault);
        assert_eq!(e.command(3.04).pattern, Some(Event::Fault));
        // Rhythms differ: number of on-segments.
        let p = Patterns::defaults();
        let on = |x: &Pattern| x.segments().iter().filter(|s| s.intensity > 0.0).count();
        let counts = [on(&p.jump_nearer), on(&p.jump_farther), on(&p.crease), on(&p.no_return), on(&p.fault)];
        assert_eq!(counts, [1, 3, 2, 1, 3]);
        assert!(p.jump_nearer.duration_s() > 2.0 * p.no_return.duration_s());
        assert!(Pattern::new(&[]).is_err());
    }

    #[test]
    fn losing_the_return_ticks_once() {
        let mut e = CueEngine::new(Patterns::defaults(), RangeCue::default());
        e.range(0.0, Some(2.0));
        e.range(0.1, None);
        assert_eq!(e.command(0.11).pattern, Some(Event::NoReturn));
        e.range(0.2, None);
        assert_eq!(e.command(0.21).intensity, 0.0);
    }
}
