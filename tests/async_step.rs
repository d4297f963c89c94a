//! `Controller::step_async`, the step a browser awaits, commands what `Controller::step`
//! commands, bit for bit, on every backend of the test matrix: the GPU's awaited readback
//! and the CPU's ready future change when the result arrives, never what it is.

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
            let a = blocking.step(&measured, t).unwrap();
            let b = pollster::block_on(awaited.step_async(&measured, t)).unwrap();
            assert_eq!(a, b, "step {i} at {t} s");
            plant.step(a.control);
        }
        let error = (plant.state.p - blocking.reference().state_at(steps as f64 * s.model.dt_s).p).norm();
        println!("after {steps} steps the vehicle is {error:.3} m from the path");
        assert!(error < 0.5, "{error} m: the steps compared did not fly");
    }
}
