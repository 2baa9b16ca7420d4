//! WAV rendering of the cue track (hound): mono 16-bit, the cue's tone at its intensity, one
//! audio sample per `1/rate` seconds of *input* time (sample 0 is `t = start_s`), so a feature's
//! pattern starts in the file exactly at the time of the sample that decided it.
//!
//! Clips (spoken phrases, [`crate::speech`]) can be laid over the cue track
//! ([`WavCue::overlay`]); while one plays the cue is ducked so that the words stay clear.

use std::path::Path;

use vcane_core::cue::{Command, CueEngine};

/// Something that says what the cue is at a time: a [`CueEngine`] fed in time order.
pub trait CueSource {
    /// The command at `t_s`.
    fn command(&mut self, t_s: f64) -> Command;
}

impl CueSource for CueEngine {
    fn command(&mut self, t_s: f64) -> Command {
        CueEngine::command(self, t_s)
    }
}

/// A streaming WAV writer of cue commands.
pub struct WavCue {
    writer: hound::WavWriter<std::io::BufWriter<std::fs::File>>,
    rate: u32,
    next: u64,
    start_s: f64,
    phase: f64,
    path: std::path::PathBuf,
    tmp: std::path::PathBuf,
    /// Clips to mix in: first sample number, samples.
    overlays: Vec<(u64, Vec<f32>)>,
}

/// Why the cue track cannot be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot {what} {path}: {source}")]
pub struct WavError {
    /// "create", "write", "finish" or "move into place".
    pub what: &'static str,
    /// The file.
    pub path: String,
    /// Why.
    pub source: hound::Error,
}

impl WavError {
    fn at<'a>(what: &'static str, path: &'a Path) -> impl FnOnce(hound::Error) -> WavError + 'a {
        move |source| WavError { what, path: path.display().to_string(), source }
    }
}

/// The cue's level while a clip plays.
const DUCKED: f64 = 0.35;

impl WavCue {
    /// Start a file (written to a temporary name, moved into place by [`WavCue::finish`]).
    pub fn create(path: &Path, rate: u32, start_s: f64) -> Result<WavCue, WavError> {
        let spec = hound::WavSpec {
            channels: 1,
            sample_rate: rate,
            bits_per_sample: 16,
            sample_format: hound::SampleFormat::Int,
        };
        let tmp = path.with_extension("wav.partial");
        let writer = hound::WavWriter::create(&tmp, spec).map_err(WavError::at("create", &tmp))?;
        Ok(WavCue {
            writer,
            rate,
            next: 0,
            start_s,
            phase: 0.0,
            path: path.to_path_buf(),
            tmp,
            overlays: Vec::new(),
        })
    }

    /// Render audio up to (not including) input time `t_s` from `cue`.
    pub fn render_until(&mut self, t_s: f64, cue: &mut impl CueSource) -> Result<(), WavError> {
        let dt = 1.0 / self.rate as f64;
        loop {
            let t = self.start_s + self.next as f64 * dt;
            if t >= t_s {
                return Ok(());
            }
            let c = cue.command(t);
            self.phase = (self.phase + c.tone_hz * dt).fract();
            let v =
                if c.tone_hz > 0.0 { c.intensity * (std::f64::consts::TAU * self.phase).sin() } else { 0.0 };
            let v = self.mix(0.8 * v);
            self.writer
                .write_sample((v.clamp(-1.0, 1.0) * i16::MAX as f64) as i16)
                .map_err(WavError::at("write", &self.tmp))?;
            self.next += 1;
        }
    }

    /// Lay `clip` (samples in -1..=1 at the file's rate) over the cue track from input time
    /// `t_s` on (a time already written starts it at the next sample).
    pub fn overlay(&mut self, t_s: f64, clip: &[f32]) {
        let at = ((t_s - self.start_s) * self.rate as f64).round().max(0.0) as u64;
        self.overlays.push((at.max(self.next), clip.to_vec()));
    }

    /// Input time at which the clips laid so far have all ended, seconds.
    pub fn overlays_end_s(&self) -> f64 {
        let end = self.overlays.iter().map(|(at, c)| at + c.len() as u64).max().unwrap_or(0);
        self.start_s + end as f64 / self.rate as f64
    }

    /// The cue sample `v` with the clips playing at the next sample mixed in.
    fn mix(&mut self, v: f64) -> f64 {
        let n = self.next;
        self.overlays.retain(|(at, c)| at + (c.len() as u64) > n);
        let mut speech = 0.0;
        let mut any = false;
        for (at, c) in &self.overlays {
            if *at <= n {
                speech += c[(n - at) as usize] as f64;
                any = true;
            }
        }
        if any { DUCKED * v + 0.9 * speech } else { v }
    }

    /// Samples written.
    pub fn samples(&self) -> u64 {
        self.next
    }

    /// Close the file and move it into place.
    pub fn finish(self) -> Result<(), WavError> {
        let (tmp, path) = (self.tmp.clone(), self.path.clone());
        self.writer.finalize().map_err(WavError::at("finish", &tmp))?;
        std::fs::rename(&tmp, &path)
            .map_err(|e| WavError::at("move into place", &path)(hound::Error::IoError(e)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vcane_core::cue::{Event, Patterns, RangeCue};

    #[test]
    fn a_feature_starts_at_its_sample_time_in_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.wav");
        let mut e = CueEngine::new(Patterns::defaults(), RangeCue { far_m: 0.5, ..RangeCue::default() });
        let mut w = WavCue::create(&p, 8000, 0.0).unwrap();
        e.range(0.0, Some(3.0)); // beyond far: silence
        w.render_until(0.5, &mut e).unwrap();
        e.trigger(0.5, Event::JumpNearer);
        w.render_until(1.0, &mut e).unwrap();
        w.finish().unwrap();
        let mut r = hound::WavReader::open(&p).unwrap();
        let s: Vec<i16> = r.samples::<i16>().map(|x| x.unwrap()).collect();
        assert_eq!(s.len(), 8000);
        let first_loud = s.iter().position(|v| v.abs() > 100).unwrap();
        assert!((first_loud as i64 - 4000).abs() <= 2, "{first_loud}");
    }

    #[test]
    fn a_clip_is_mixed_in_at_its_time_over_a_ducked_cue() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.wav");
        let mut e = CueEngine::new(Patterns::defaults(), RangeCue::default());
        let mut w = WavCue::create(&p, 8000, 1.0).unwrap();
        e.range(1.0, Some(3.0));
        w.overlay(1.25, &[0.5; 800]);
        assert!((w.overlays_end_s() - 1.35).abs() < 1e-9);
        w.render_until(1.5, &mut e).unwrap();
        w.finish().unwrap();
        let mut r = hound::WavReader::open(&p).unwrap();
        let s: Vec<i16> = r.samples::<i16>().map(|x| x.unwrap()).collect();
        let peak =
            |a: usize, b: usize| s[a..b].iter().map(|v| v.abs()).max().unwrap() as f64 / i16::MAX as f64;
        assert!(peak(2000, 2800) > 0.45, "the clip");
        assert!(peak(2900, 4000) < peak(0, 1900) + 0.01 && peak(0, 1900) > 0.05, "the cue around it");
    }
}
