//! The colours of the vehicle's parts, one scheme for every picture of a run: the replay page,
//! the CLI's SVG figures and the Foxglove scene.

/// The robot (body outline, q's path, the first plotted series).
pub const ROBOT: &str = "#1f5fbf";
/// The first trailer (and the second plotted series).
pub const TRAILER: &str = "#d9731a";
/// The second trailer of a chain.
pub const SECOND: &str = "#2a9d3c";
/// Tyres: driving, fixed and caster wheels.
pub const WHEEL: &str = "#111111";
/// Drawbars and caster forks.
pub const DRAWBAR: &str = "#555555";
/// The reference path.
pub const REFERENCE: &str = "#777777";
/// Obstacles of a planner's map (`control.obstacles`).
pub const OBSTACLE: &str = "#3d3d3d";
/// Marks drawn over dense data (the fit's ±σ band): near-black against every series colour.
pub const OVER_DATA: &str = "#111111";
/// Trailer i's colour is `TRAILERS[i % 4]`.
pub const TRAILERS: [&str; 4] = [TRAILER, SECOND, "#8e44ad", "#c0392b"];

/// Trailer `i`'s colour (i = 0 is the first trailer).
pub fn trailer(i: usize) -> &'static str {
    TRAILERS[i % TRAILERS.len()]
}
