#![no_main]
//! Fuzzes the perception configuration parser (JSON and TOML, the known objects read entry by
//! entry): any input is a configuration or an error, never a panic.

use evade_vision::{ConfigFormat, PerceptionConfig};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = PerceptionConfig::parse(text, ConfigFormat::Json);
        let _ = PerceptionConfig::parse(text, ConfigFormat::Toml);
    }
});
