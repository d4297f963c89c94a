//! The WGSL sources, assembled: WGSL has no `#include`, so each module is the shared files
//! followed by its entry points, in dependency order.

/// `shaders/shared/*.wgsl` that every module holds, in the order the modules need them.
pub const SHARED: [(&str, &str); 7] = [
    (
        "shaders/shared/rng.wgsl",
        include_str!("../../../shaders/shared/rng.wgsl"),
    ),
    (
        "shaders/shared/dynamics.wgsl",
        include_str!("../../../shaders/shared/dynamics.wgsl"),
    ),
    (
        "shaders/shared/limits.wgsl",
        include_str!("../../../shaders/shared/limits.wgsl"),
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
    (
        "shaders/shared/block.wgsl",
        include_str!("../../../shaders/shared/block.wgsl"),
    ),
];

/// `shaders/shared/workgroup_plain.wgsl`: the workgroup reductions in shared memory alone.
pub const WORKGROUP_PLAIN: (&str, &str) = (
    "shaders/shared/workgroup_plain.wgsl",
    include_str!("../../../shaders/shared/workgroup_plain.wgsl"),
);

/// `shaders/shared/workgroup_subgroups.wgsl`: the same reductions with subgroup
/// operations, for adapters with `wgpu::Features::SUBGROUP`.
pub const WORKGROUP_SUBGROUPS: (&str, &str) = (
    "shaders/shared/workgroup_subgroups.wgsl",
    include_str!("../../../shaders/shared/workgroup_subgroups.wgsl"),
);

/// `shaders/rollout.wgsl`: the rollout entry point.
pub const ROLLOUT: &str = include_str!("../../../shaders/rollout.wgsl");
/// `shaders/probes.wgsl`: the parity probes, compiled only when a test runs one.
pub const PROBES: &str = include_str!("../../../shaders/probes.wgsl");
/// `shaders/reduce.wgsl`: range, temperature search, weighted noise sum, combine.
pub const REDUCE: &str = include_str!("../../../shaders/reduce.wgsl");

/// One module's full source: the shared files, the workgroup reductions (with subgroup
/// operations when `subgroups`), then `main`.
pub fn assemble(main: &str, subgroups: bool) -> String {
    let workgroup = if subgroups {
        WORKGROUP_SUBGROUPS
    } else {
        WORKGROUP_PLAIN
    };
    let mut s = String::new();
    for (name, src) in SHARED.iter().chain([&workgroup]) {
        s.push_str(&format!("// ---- {name}\n"));
        s.push_str(src);
        s.push('\n');
    }
    s.push_str(main);
    s
}
