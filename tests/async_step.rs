//! `Controller::step_async`, the step a browser awaits, commands what `Controller::step`
//! commands, and `snapshot_async` replays what `snapshot` does, bit for bit, on every
//! backend of the test matrix: the GPU's awaited readback and the CPU's ready future change
//! when the result arrives, never what it is.

#[macro_use]
mod common;

use quadmppi::controller::Controller;
use quadmppi::presets::Preset;
use quadmppi::sim::Plant;

backend_tests! {
    fn the_awaited_step_commands_what_the_blocking_step_commands(make) {
        let Some(first) = make() else { return };
        let mut s = Preset::Circle.scenario();
        // Two passes a step, so the awaited loop over passes is exercised too.
        s.mppi.iterations = 2;
        let mut blocking = Controller::new(&s, first).unwrap();
        let mut awaited = Controller::new(&s, make().unwrap()).unwrap();
        let mut start = blocking.reference().state_at(0.0);
        // Off the path, so the first steps pull hard and the nominal moves.
        start.p.x += 0.4;
        start.p.z -= 0.3;
        let mut plant = Plant::new(s.model.clone(), start);
        let steps = 60;
        for i in 0..steps {
            let t = i as f64 * s.model.dt_s;
            let measured = plant.state;
            // Every tenth step also replays its best rollouts, awaited against blocking.
            let replay = i % 10 == 9;
            blocking.record_batches(replay);
            awaited.record_batches(replay);
            let a = blocking.step(&measured, t).unwrap();
            let b = pollster::block_on(awaited.step_async(&measured, t)).unwrap();
            assert_eq!(a, b, "step {i} at {t} s");
            if replay {
                let x = blocking.snapshot(5).unwrap().expect("recorded");
                let y = pollster::block_on(awaited.snapshot_async(5)).unwrap().expect("recorded");
                assert_eq!(x.best.len(), 5);
                for (p, q) in x.best.iter().zip(&y.best) {
                    assert_eq!((p.sample, p.cost.to_bits()), (q.sample, q.cost.to_bits()), "step {i}");
                    assert_eq!(p.positions, q.positions, "step {i}");
                }
                assert_eq!(x.nominal, y.nominal, "step {i}");
            }
            plant.step(a.control);
        }
        let error = (plant.state.p - blocking.reference().state_at(steps as f64 * s.model.dt_s).p).norm();
        println!("after {steps} steps the vehicle is {error:.3} m from the path");
        assert!(error < 0.5, "{error} m: the steps compared did not fly");
    }
}
