//! One module per subcommand (or subcommand group). Each exposes `#[derive(clap::Args)]`
//! structs and functions `fn(&Args) -> anyhow::Result<std::process::ExitCode>`.

pub mod bag;
pub mod bench;
pub mod demo;
pub mod kin;
pub mod live_bench;
pub mod perceive;
pub mod plan;
pub mod robot;
pub mod run;
pub mod scene;
pub mod seg;
pub mod sim;
