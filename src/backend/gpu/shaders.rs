//! The WGSL sources, assembled: WGSL has no `#include`, so each module is the shared files
//! followed by its entry points, in dependency order.

/// `shaders/shared/*.wgsl`, in the order the modules need them.
pub const SHARED: [(&str, &str); 5] = [
    (
        "shaders/shared/rng.wgsl",
        include_str!("../../../shaders/shared/rng.wgsl"),
    ),
    (
        "shaders/shared/dynamics.wgsl",
        include_str!("../../../shaders/shared/dynamics.wgsl"),
    ),
    (
        "shaders/shared/cost.wgsl",
        include_str!("../../../shaders/shared/cost.wgsl"),
    ),
    (
        "shaders/shared/batch.wgsl",
        include_str!("../../../shaders/shared/batch.wgsl"),
    ),
    (
        "shaders/shared/obstacles.wgsl",
        include_str!("../../../shaders/shared/obstacles.wgsl"),
    ),
];

/// `shaders/rollout.wgsl`: the rollout entry point and the parity probes.
pub const ROLLOUT: &str = include_str!("../../../shaders/rollout.wgsl");
/// `shaders/reduce.wgsl`: min/max, weights, weighted noise sum.
pub const REDUCE: &str = include_str!("../../../shaders/reduce.wgsl");

/// One module's full source: the shared files, then `main`.
pub fn assemble(main: &str) -> String {
    let mut s = String::new();
    for (name, src) in SHARED {
        s.push_str(&format!("// ---- {name}\n"));
        s.push_str(src);
        s.push('\n');
    }
    s.push_str(main);
    s
}
