//! Parses and validates both WGSL modules with naga (through wgpu's re-export), and checks
//! that the structs shared with Rust have the same size and member offsets on both sides.
//!
//! Needs no GPU. The modules are built the way the host builds them: the shared files,
//! one of the two workgroup-reduction files (shared memory alone, or subgroups), then the
//! stage's own file. Both variants of both modules are checked.

use quadmppi::kernels::batch::{BatchParams, ReduceParams};
use quadmppi::kernels::cost::CostParams;
use quadmppi::kernels::dynamics::DynamicsParams;
use quadmppi::kernels::limits::LimitParams;
use quadmppi::kernels::obstacles::Obstacle;
use quadmppi::kernels::rollout::RolloutParams;
use quadmppi::kernels::schedule::Knot;
use std::mem::{offset_of, size_of};
use wgpu::naga;

/// The shared files, in the order they are concatenated in front of each stage.
const SHARED: [&str; 7] = [
    "shaders/shared/rng.wgsl",
    "shaders/shared/dynamics.wgsl",
    "shaders/shared/limits.wgsl",
    "shaders/shared/cost.wgsl",
    "shaders/shared/batch.wgsl",
    "shaders/shared/obstacles.wgsl",
    "shaders/shared/block.wgsl",
];

/// The two interchangeable workgroup-reduction files: shared memory alone, subgroups.
const WORKGROUP: [&str; 2] = [
    "shaders/shared/workgroup_plain.wgsl",
    "shaders/shared/workgroup_subgroups.wgsl",
];

fn source(workgroup: &str, stage: &str) -> String {
    let root = env!("CARGO_MANIFEST_DIR");
    let mut src = String::new();
    for file in SHARED.iter().chain([&workgroup, &stage]) {
        let path = format!("{root}/{file}");
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
        src.push_str(&text);
        src.push('\n');
    }
    src
}

/// The parsed and validated module of a stage with one workgroup file; panics with naga's
/// formatted report.
fn module(workgroup: &str, stage: &str) -> naga::Module {
    let src = source(workgroup, stage);
    let module = naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| {
        panic!(
            "{stage} does not parse:\n{}",
            e.emit_to_string_with_path(&src, stage)
        )
    });
    let mut validator = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    );
    if let Err(e) = validator.validate(&module) {
        panic!(
            "{stage} does not validate:\n{}",
            e.emit_to_string_with_path(&src, stage)
        );
    }
    module
}

/// The span and the (name, offset) members of a named struct.
fn struct_layout(module: &naga::Module, name: &str) -> (u32, Vec<(String, u32)>) {
    let (_, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("no struct {name} in the module"));
    let naga::TypeInner::Struct { members, span } = &ty.inner else {
        panic!("{name} is not a struct");
    };
    let members = members
        .iter()
        .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
        .collect();
    (*span, members)
}

fn offset_of_member(module: &naga::Module, name: &str, member: &str) -> u32 {
    let (_, members) = struct_layout(module, name);
    members
        .iter()
        .find(|(n, _)| n == member)
        .unwrap_or_else(|| panic!("{name} has no member {member}"))
        .1
}

/// Checks that WGSL `$name` and Rust `$ty` have the same size and the same members, in the
/// same order, at the same offsets.
macro_rules! assert_same_layout {
    ($module:expr, $name:literal, $ty:ty, [$($field:ident),* $(,)?]) => {{
        let (span, members) = struct_layout($module, $name);
        assert_eq!(span as usize, size_of::<$ty>(), "{}: WGSL size vs Rust size", $name);
        let rust: Vec<(String, usize)> =
            vec![$((stringify!($field).to_string(), offset_of!($ty, $field))),*];
        let wgsl: Vec<(String, usize)> =
            members.into_iter().map(|(n, o)| (n, o as usize)).collect();
        assert_eq!(wgsl, rust, "{}: WGSL members (name, offset) vs Rust", $name);
    }};
}

fn check_shared_layouts(module: &naga::Module) {
    assert_same_layout!(
        module,
        "DynamicsParams",
        DynamicsParams,
        [
            mass,
            linear_drag,
            rate_time_constant,
            rate_damping,
            thrust_min,
            thrust_max,
            rate_command_limit,
            max_speed,
            max_rate,
            max_thrust_rate,
            dt,
            gravity,
            rate_decay_half,
            thrust_decay_half,
            thrust_time_constant,
            body_drag_x,
            body_drag_y,
            body_drag_z,
            pad0,
            pad1,
        ]
    );
    assert_same_layout!(
        module,
        "CostParams",
        CostParams,
        [
            tracking,
            control,
            smoothness,
            hover,
            progress_thresholds,
            progress_bonuses,
            progress_levels,
            lagged,
            terminal_multiplier,
            heading_weight,
            time_decay,
            stage_floor,
            heading_min_speed,
            obstacle_count,
            obstacle,
            limits,
        ]
    );
    assert_same_layout!(
        module,
        "LimitParams",
        LimitParams,
        [
            mask,
            weight,
            cap,
            pad0,
            altitude,
            box_min,
            box_max,
            inverse_margins
        ]
    );
    assert_same_layout!(
        module,
        "RolloutParams",
        RolloutParams,
        [
            samples,
            horizon,
            seed,
            iteration,
            first_step_smoothness,
            noise_correlation,
            sigma,
            previous_control,
            first_step_noise,
            motor_thrust,
            pad0,
            pad1
        ]
    );
    assert_same_layout!(
        module,
        "Knot",
        Knot,
        [
            step_s,
            end_s,
            time_weight,
            stage_scale,
            noise_carry,
            noise_fresh,
            smoothness_scale,
            rate_decay_half,
            thrust_decay_half,
            pad0,
            pad1,
            pad2
        ]
    );
    assert_same_layout!(
        module,
        "ReduceParams",
        ReduceParams,
        [
            weighting,
            lambda,
            groups,
            ess_target,
            noise_groups,
            temperature_chunks,
            pad0,
            pad1
        ]
    );
    assert_same_layout!(
        module,
        "BatchParams",
        BatchParams,
        [rollout, dynamics, cost, reduce, knots]
    );

    // The contract's numbers, independent of the Rust structs.
    assert_eq!(struct_layout(module, "DynamicsParams").0, 80);
    assert_eq!(struct_layout(module, "CostParams").0, 256);
    assert_eq!(
        offset_of_member(module, "CostParams", "progress_thresholds"),
        64
    );
    assert_eq!(
        offset_of_member(module, "CostParams", "progress_levels"),
        128
    );
    assert_eq!(offset_of_member(module, "CostParams", "time_decay"), 144);
    assert_eq!(struct_layout(module, "RolloutParams").0, 80);
    assert_eq!(offset_of_member(module, "RolloutParams", "sigma"), 32);
    assert_eq!(
        offset_of_member(module, "RolloutParams", "previous_control"),
        48
    );
    assert_eq!(struct_layout(module, "ReduceParams").0, 32);
    assert_eq!(struct_layout(module, "Knot").0, 48);
    // 448 bytes of parameters, then the 256 knots.
    assert_eq!(struct_layout(module, "BatchParams").0, 448 + 48 * 256);
    assert_eq!(offset_of_member(module, "BatchParams", "knots"), 448);
    assert_eq!(offset_of_member(module, "BatchParams", "dynamics"), 80);
    assert_eq!(offset_of_member(module, "BatchParams", "cost"), 160);
    assert_eq!(offset_of_member(module, "BatchParams", "reduce"), 416);
}

/// Every binding of group 0 has the kind the one explicit bind group layout gives it:
/// 0 uniform, 1 and 6 read-only storage, 2–5 read-write storage.
fn check_bindings(module: &naga::Module) {
    use naga::{AddressSpace, StorageAccess};
    let mut seen = Vec::new();
    for (_, var) in module.global_variables.iter() {
        let Some(binding) = &var.binding else {
            continue;
        };
        let name = var.name.clone().unwrap_or_default();
        assert_eq!(binding.group, 0, "{name}: group");
        match binding.binding {
            0 => assert_eq!(var.space, AddressSpace::Uniform, "{name}"),
            1 | 6 => assert_eq!(
                var.space,
                AddressSpace::Storage {
                    access: StorageAccess::LOAD
                },
                "{name}"
            ),
            2..=5 => assert_eq!(
                var.space,
                AddressSpace::Storage {
                    access: StorageAccess::LOAD | StorageAccess::STORE
                },
                "{name}"
            ),
            b => panic!("{name}: unexpected binding {b}"),
        }
        seen.push((binding.binding, name));
    }
    seen.sort();
    let expected: Vec<(u32, String)> = [
        "batch", "inputs", "costs", "weights", "partials", "result", "vehicles",
    ]
    .iter()
    .enumerate()
    .map(|(i, n)| (i as u32, n.to_string()))
    .collect();
    assert_eq!(seen, expected);
}

fn check_entry_points(module: &naga::Module, expected: &[&str]) {
    let names: Vec<&str> = module
        .entry_points
        .iter()
        .map(|e| e.name.as_str())
        .collect();
    for name in expected {
        assert!(
            names.contains(name),
            "no entry point {name}; found {names:?}"
        );
    }
    for ep in &module.entry_points {
        assert_eq!(ep.stage, naga::ShaderStage::Compute, "{}", ep.name);
    }
    let has_override = module
        .overrides
        .iter()
        .any(|(_, o)| o.name.as_deref() == Some("WORKGROUP_SIZE") && o.init.is_some());
    assert!(has_override, "WORKGROUP_SIZE override with a default");
}

#[test]
fn rollout_module_validates_and_matches_the_rust_layouts() {
    for workgroup in WORKGROUP {
        let module = module(workgroup, "shaders/rollout.wgsl");
        check_shared_layouts(&module);
        // Only the rollouts read obstacles.
        assert_same_layout!(&module, "Obstacle", Obstacle, [position, velocity, size]);
        assert_eq!(struct_layout(&module, "Obstacle").0, 48);
        check_bindings(&module);
        // The probes are a module of their own, compiled only by the parity tests.
        check_entry_points(&module, &["rollout_main"]);
    }
}

#[test]
fn probe_module_validates_and_matches_the_rust_layouts() {
    for workgroup in WORKGROUP {
        let module = module(workgroup, "shaders/probes.wgsl");
        check_shared_layouts(&module);
        check_bindings(&module);
        check_entry_points(
            &module,
            &[
                "rk4_probe_main",
                "noise_probe_main",
                "stage_cost_probe_main",
            ],
        );
    }
}

#[test]
fn reduce_module_validates_and_matches_the_rust_layouts() {
    for workgroup in WORKGROUP {
        let module = module(workgroup, "shaders/reduce.wgsl");
        check_shared_layouts(&module);
        check_bindings(&module);
        check_entry_points(
            &module,
            &[
                "range_main",
                "temperature_partial_main",
                "temperature_bracket_main",
                "temperature_refine_main",
                "temperature_final_main",
                "noise_main",
                "combine_main",
            ],
        );
    }
}

#[test]
fn the_assembled_modules_are_the_files_on_disk() {
    // The host assembles from include_str!; this test from the files: the same text.
    use quadmppi::backend::gpu::shaders;
    for (subgroups, workgroup) in [(false, WORKGROUP[0]), (true, WORKGROUP[1])] {
        for (stage, main) in [
            ("shaders/rollout.wgsl", shaders::ROLLOUT),
            ("shaders/reduce.wgsl", shaders::REDUCE),
            ("shaders/probes.wgsl", shaders::PROBES),
        ] {
            let host = shaders::assemble(main, subgroups);
            let strip = |s: &str| {
                s.lines()
                    .filter(|l| !l.starts_with("// ---- "))
                    .map(str::trim_end)
                    .filter(|l| !l.is_empty())
                    .collect::<Vec<_>>()
                    .join("\n")
            };
            assert_eq!(
                strip(&host),
                strip(&source(workgroup, stage)),
                "{stage} with {workgroup}"
            );
        }
    }
}
