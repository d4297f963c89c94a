//! The CPU lanes with the noise kept for the weighted sum (and, where the CPU has it, the
//! AVX-512VL build of the rollouts) give bit for bit the lanes that regenerate the noise
//! (built for AVX2): every weighting, ragged K, fleets, and K or fleets beyond the noise
//! budget, where the kept-noise path falls back to regenerating; and the scalar path's
//! costs are the lanes' bits.

mod common;
mod cpu_fixture;

use cpu_fixture::{scenarios, stats_bits, update_bits, Vehicle};
use quadmppi::backend::cpu::{has_avx512, CpuBackend, CpuPath, LaneIsa, NOISE_BUDGET_BYTES};
use quadmppi::backend::{RolloutBackend, RolloutBatch};
use quadmppi::kernels::reduce::WeightStats;

/// Runs the fleet of `vehicles` on both paths and demands equal bits in the updates, the
/// statistics and the last vehicle's costs.
fn check(samples: usize, vehicles: usize, obstacles: bool) {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    for (name, scenario) in scenarios(samples) {
        let fleet: Vec<Vehicle> = (0..vehicles)
            .map(|v| Vehicle::new(&scenario, v, obstacles))
            .collect();
        let batches: Vec<RolloutBatch<'_>> = fleet.iter().map(|v| v.batch(&scenario)).collect();
        let n = scenario.mppi.horizon;
        let run = |path: CpuPath, isa: LaneIsa| {
            let mut b = CpuBackend::with_path(path, threads).with_lane_isa(isa);
            let mut updates = vec![[0.0f32; 4]; vehicles * n];
            let mut stats = vec![WeightStats::default(); vehicles];
            // Twice, so the second run reuses the buffers the first one grew.
            for _ in 0..2 {
                b.run_fleet(&batches, &mut updates, &mut stats).unwrap();
            }
            let mut costs = vec![0.0f32; samples];
            b.last_costs(&mut costs).unwrap();
            (
                update_bits(&updates),
                stats.iter().map(stats_bits).collect::<Vec<_>>(),
                costs.iter().map(|c| c.to_bits()).collect::<Vec<_>>(),
            )
        };
        let what = format!("K = {samples}, B = {vehicles}, {name}, obstacles {obstacles}");
        let (regen_u, regen_s, regen_c) = run(CpuPath::LanesRegen, LaneIsa::Portable);
        // Every instruction set this CPU runs, each against the portable lanes.
        for isa in isas() {
            let what = format!("{what}, {}", isa.name());
            let (kept_u, kept_s, kept_c) = run(CpuPath::Lanes, isa);
            assert_eq!(kept_c, regen_c, "{what}: costs differ");
            assert_eq!(kept_s, regen_s, "{what}: statistics differ");
            assert_eq!(kept_u, regen_u, "{what}: updates differ");
        }
    }
}

/// The lane instruction sets this CPU can run, the portable lanes first.
fn isas() -> Vec<LaneIsa> {
    let best = LaneIsa::supported();
    let all = [LaneIsa::Portable, LaneIsa::Avx2Fma, LaneIsa::Avx512];
    let isas: Vec<LaneIsa> = all.into_iter().filter(|&i| i <= best).collect();
    if best < LaneIsa::Avx2Fma {
        eprintln!("!!! no AVX2+FMA on this CPU: the run-time AVX2 lanes are NOT tested here");
    }
    isas
}

#[test]
fn the_lane_isa_is_the_widest_the_cpu_has_and_can_be_capped() {
    assert_eq!(LaneIsa::choose(true, true), LaneIsa::Avx512);
    assert_eq!(LaneIsa::choose(true, false), LaneIsa::Avx512);
    assert_eq!(LaneIsa::choose(false, true), LaneIsa::Avx2Fma);
    assert_eq!(LaneIsa::choose(false, false), LaneIsa::Portable);
    let best = LaneIsa::supported();
    assert_eq!(best == LaneIsa::Avx512, has_avx512());
    // Any build takes the CPU's widest: the repository's x86-64-v3 and a dependent
    // crate's baseline alike.
    let default = best;
    assert_eq!(LaneIsa::detect(), default);
    let lanes = CpuBackend::with_path(CpuPath::Lanes, 1);
    assert_eq!(lanes.lane_isa(), default);
    // A cap below the CPU's choice holds; one above it cannot enable what is missing.
    let capped = CpuBackend::with_path(CpuPath::Lanes, 1).with_lane_isa(LaneIsa::Portable);
    assert_eq!(capped.lane_isa(), LaneIsa::Portable);
    let raised = CpuBackend::with_path(CpuPath::Lanes, 1).with_lane_isa(LaneIsa::Avx512);
    assert_eq!(raised.lane_isa(), best);
    // The reference paths stay on the lanes as built.
    for path in [CpuPath::LanesRegen, CpuPath::Scalar] {
        let b = CpuBackend::with_path(path, 1).with_lane_isa(LaneIsa::Avx512);
        assert_eq!(b.lane_isa(), LaneIsa::Portable, "{}", path.name());
    }
}

#[test]
fn kept_noise_gives_the_regenerated_bits() {
    println!(
        "lane instruction sets: {:?} (AVX-512: {})",
        isas(),
        has_avx512()
    );
    for (k, b, obstacles) in [
        (500, 1, false),
        (1000, 3, true),
        (4096, 1, false),
        (13, 5, true),
    ] {
        check(k, b, obstacles);
    }
}

#[test]
fn beyond_the_noise_budget_the_lanes_regenerate_with_the_same_bits() {
    // One vehicle whose noise alone exceeds the budget, and a fleet whose vehicles fit it
    // one by one but not together.
    let per_sample = 20 * 16;
    let k = NOISE_BUDGET_BYTES / per_sample + 1000;
    check(k, 1, false);
    let k = 10_000;
    let b = NOISE_BUDGET_BYTES / (k * per_sample) + 2;
    check(k, b, false);
}

/// The scalar path runs the same kernels at one `f32` lane (`crate::kernels`), so every
/// rollout's cost is the lanes' bit for bit, obstacles and collisions included.
#[test]
fn scalar_costs_are_the_lanes_bits() {
    for (samples, obstacles) in [(500, false), (13, true), (1000, true)] {
        for (name, scenario) in scenarios(samples) {
            let vehicle = Vehicle::new(&scenario, 1, obstacles);
            let batch = vehicle.batch(&scenario);
            let costs = |path: CpuPath| {
                let mut b = CpuBackend::with_path(path, 1);
                let mut update = vec![[0.0f32; 4]; scenario.mppi.horizon];
                b.run_batch(&batch, &mut update).unwrap();
                let mut costs = vec![0.0f32; samples];
                b.last_costs(&mut costs).unwrap();
                costs.iter().map(|c| c.to_bits()).collect::<Vec<_>>()
            };
            assert_eq!(
                costs(CpuPath::Scalar),
                costs(CpuPath::Lanes),
                "K = {samples}, {name}, obstacles {obstacles}: costs differ"
            );
        }
    }
}
