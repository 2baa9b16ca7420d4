//! The processing configuration TOML (`Config::from_toml`) on arbitrary text; a configuration
//! that parses must build its tracker, patterns and range cue.
#![no_main]

use libfuzzer_sys::fuzz_target;
use vcane_pipeline::Config;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(c) = Config::from_toml(&text, "fuzz.toml") {
        c.patterns().expect("a checked configuration has valid patterns");
        c.observation_noise().expect("a checked configuration has a valid noise model");
        for (has_pitch, has_accel) in [(false, false), (true, false), (true, true)] {
            c.tracker(has_pitch, has_accel).expect("a checked configuration builds its tracker");
        }
        let _ = c.range_cue();
    }
});
