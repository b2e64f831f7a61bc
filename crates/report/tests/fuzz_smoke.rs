//! Fuzz smoke (what CI runs on stable; the cargo-fuzz target is `fuzz/fuzz_targets/
//! summary_json.rs`): thousands of seeded random, truncated and mutated inputs to the
//! `summary.json` parser must never panic, and whatever it accepts must round-trip.

use evade_report::{Report, SceneSummary};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn check(input: &[u8]) {
    if let Ok(report) = Report::from_json_bytes(input) {
        let text = report.to_json().expect("a parsed summary is valid");
        assert_eq!(
            Report::from_json_bytes(text.as_bytes()).expect("round trip"),
            report
        );
    }
}

fn seed() -> Vec<u8> {
    let scenes = (1..=3)
        .map(|i| SceneSummary {
            name: format!("scene{i}"),
            obstacles_known: i,
            obstacles_unknown: 0,
            plan_us: 1000 * i as u64,
            path_length_rad: 1.5,
            execution_s: 2.5,
            max_tracking_error_rad: 0.001,
            collisions: 0,
            executed: true,
            replanned: i == 3,
            safe_stop: false,
        })
        .collect();
    Report { scenes }.to_json().unwrap().into_bytes()
}

#[test]
fn summary_parser_survives_random_truncated_and_mutated_input() {
    let valid = seed();
    assert!(Report::from_json_bytes(&valid).is_ok());
    let mut rng = StdRng::seed_from_u64(7);
    for n in 0..valid.len() {
        check(&valid[..n]);
    }
    let alphabet = b"{}[]\",:0123456789.-eE truefalsnul\\\n";
    for _ in 0..3000 {
        let mut input = valid.clone();
        for _ in 0..rng.random_range(1..8) {
            let i = rng.random_range(0..input.len());
            match rng.random_range(0..3) {
                0 => input[i] = alphabet[rng.random_range(0..alphabet.len())],
                1 => {
                    input.remove(i);
                }
                _ => input.insert(i, rng.random()),
            }
            if input.is_empty() {
                break;
            }
        }
        check(&input);
    }
    for _ in 0..1000 {
        let len = rng.random_range(0..64);
        let input: Vec<u8> = (0..len).map(|_| rng.random()).collect();
        check(&input);
    }
}
