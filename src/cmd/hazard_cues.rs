//! Hazards for the offline commands (`vcane detect`, `vcane demo`): the discoverer run beside a
//! tracker, and the cue track rendered to a WAV file (range cue, feature jolts, hazard patterns,
//! and with `--speak` the hazard's phrase through espeak-ng).

use std::path::Path;

use anyhow::{Context, Result};
use vcane_core::RangeSample;
use vcane_core::cue::{CueEngine, Event, Patterns, RangeCue};
use vcane_core::discover::{DiscoverConfig, Hazard, HazardFinder};
use vcane_core::track::{Feature, ObservationNoise};
use vcane_io::speech::{Speaker, phrase};
use vcane_io::wav::WavCue;

/// The cue track's sample rate, hertz (as the live WAV sink's).
pub const WAV_RATE: u32 = 22_050;

/// The hazard finder fed one sample at a time.
pub struct Discovery {
    finder: HazardFinder,
    /// Every hazard told, in order.
    pub hazards: Vec<Hazard>,
}

impl Discovery {
    /// A finder for a sensor `offset_forward_m` ahead of the wrist, with this noise.
    pub fn new(offset_forward_m: f64, noise: ObservationNoise) -> Self {
        let cfg = DiscoverConfig { offset_forward_m, ..DiscoverConfig::DEFAULT };
        Discovery { finder: HazardFinder::new(cfg, noise), hazards: Vec::new() }
    }

    /// Feed a sample.
    pub fn push(&mut self, s: &RangeSample) {
        self.hazards.extend(self.finder.push(s).iter().copied());
    }

    /// The stream is over: every hazard told.
    pub fn finish(mut self) -> Vec<Hazard> {
        self.hazards.extend(self.finder.finish().iter().copied());
        self.hazards
    }
}

/// Whether any sample can be placed (has a pitch); without, nothing is told.
pub fn has_pitch(samples: &[RangeSample]) -> bool {
    samples.iter().any(|s| s.pitch_rad.is_some())
}

/// Render the cue track of `samples` to `path`: the range cue, each feature's pattern and each
/// hazard's from the sample that decided it (a hazard seen again on a later sweep plays again);
/// with `speak`, each hazard's phrase after its pattern (never two at once), a hazard seen
/// again only when its words changed (its class, or its distance as spoken). Returns a summary
/// line.
pub fn render_wav(
    path: &Path,
    samples: &[RangeSample],
    features: &[Feature],
    hazards: &[Hazard],
    (patterns, range): (Patterns, RangeCue),
    speak: bool,
) -> Result<String> {
    let mut speaker = if speak { Some(Speaker::new(WAV_RATE).context("--speak")?) } else { None };
    let start = samples.first().map_or(0.0, |s| s.t_s);
    let mut wav = WavCue::create(path, WAV_RATE, start).map_err(anyhow::Error::msg)?;
    let mut engine = CueEngine::new(patterns, range);
    let (mut f, mut h, mut spoken) = (0, 0, 0);
    // The last phrase spoken for each hazard id.
    let mut said: std::collections::HashMap<u32, String> = std::collections::HashMap::new();
    for (i, s) in samples.iter().enumerate() {
        wav.render_until(s.t_s, &mut engine).map_err(anyhow::Error::msg)?;
        engine.range(s.t_s, s.range_m);
        while f < features.len() && features[f].decided_index <= i as u64 {
            engine.trigger(s.t_s, Event::of(features[f].kind));
            f += 1;
        }
        while h < hazards.len() && hazards[h].decided_index <= i as u64 {
            engine.hazard(s.t_s, &hazards[h]);
            let text = phrase(&hazards[h]);
            if let Some(sp) = speaker.as_mut().filter(|_| said.get(&hazards[h].id) != Some(&text)) {
                let after = s.t_s + patterns.hazards.get(hazards[h].class).duration_s();
                let clip = sp.say(&text).with_context(|| format!("--speak {text:?}"))?.to_vec();
                wav.overlay(after.max(wav.overlays_end_s()), &clip);
                spoken += 1;
                said.insert(hazards[h].id, text);
            }
            h += 1;
        }
    }
    let end = samples.last().map_or(start, |s| s.t_s) + 0.6;
    wav.render_until(end.max(wav.overlays_end_s()), &mut engine).map_err(anyhow::Error::msg)?;
    let seconds = wav.samples() as f64 / WAV_RATE as f64;
    wav.finish().map_err(anyhow::Error::msg)?;
    let words = if speak { format!(", {spoken} phrases spoken") } else { String::new() };
    Ok(format!("{}: {seconds:.2} s of cue track, {} hazard cues{words}", path.display(), hazards.len()))
}
