//! Run the simulated controller on its default ports for a number of seconds (default 10):
//! `cargo run -p evade-ursim --example simulate_for -- 30`. The product's entry point is
//! `evade sim controller`; this example only needs the library.

fn main() {
    let seconds: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    let config = evade_ursim::Config {
        realtime_port: Some(30003),
        ..evade_ursim::Config::default()
    };
    let handle = match evade_ursim::run(config, evade_ursim::Shutdown::new()) {
        Ok(h) => h,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    let p = handle.ports();
    println!(
        "{{\"rtde_port\": {}, \"dashboard_port\": {}, \"primary_port\": {}, \"secondary_port\": {}}}",
        p.rtde.port(),
        p.dashboard.port(),
        p.primary.port(),
        p.secondary.port()
    );
    std::thread::sleep(std::time::Duration::from_secs_f64(seconds));
    for entry in handle.controller().log() {
        eprintln!("{entry:?}");
    }
    handle.stop();
}
