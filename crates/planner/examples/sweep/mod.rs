//! The planner and simplifier parameters both benchmark examples take, for sweeps (each flag
//! left out keeps the library's default).

use evade_planner::PlannerConfig;

/// Sets what the flags `value` finds ask for: `--range`, `--lazy`, `--narrow-range`,
/// `--narrow-res`, `--narrow-after`, `--simp-res`, `--attempts`, `--failures`, `--budget`,
/// `--smooth`, `--screen` (a resolution in radians, or `none` for certified checks only),
/// `--race true|false`.
pub fn apply<'a>(
    config: &mut PlannerConfig,
    value: impl Fn(&str) -> Option<&'a str>,
) -> Result<(), Box<dyn std::error::Error>> {
    fn set<T: std::str::FromStr>(
        v: Option<&str>,
        into: &mut T,
    ) -> Result<(), Box<dyn std::error::Error>>
    where
        T::Err: std::error::Error + 'static,
    {
        if let Some(v) = v {
            *into = v.parse()?;
        }
        Ok(())
    }
    if let Some(v) = value("--balanced") {
        config.rrt.balanced = v.parse()?;
    }
    if let Some(v) = value("--race") {
        config.race = v.parse()?;
    }
    match value("--screen") {
        Some("none") => config.screen = None,
        Some(v) => config.screen = Some(v.parse()?),
        None => {}
    }
    set(value("--range"), &mut config.rrt.range)?;
    set(value("--lazy"), &mut config.rrt.resolution)?;
    set(value("--narrow-range"), &mut config.rrt.narrow_range)?;
    set(value("--narrow-res"), &mut config.rrt.narrow_resolution)?;
    set(value("--narrow-after"), &mut config.rrt.narrow_after)?;
    if let Some(s) = config.simplifier.as_mut() {
        set(value("--simp-res"), &mut s.resolution)?;
        set(value("--attempts"), &mut s.shortcut_attempts)?;
        set(value("--failures"), &mut s.max_failures_in_a_row)?;
        set(value("--budget"), &mut s.motion_budget)?;
        set(value("--smooth"), &mut s.smoothing_passes)?;
    }
    Ok(())
}
