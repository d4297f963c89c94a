use quadmppi::{backend, controller::Controller, presets::Preset, sim};
fn run(name: &str, f: impl Fn(&mut quadmppi::config::Scenario), preset: Preset, dur: f64) {
    let mut s = preset.scenario();
    s.duration_s = dur;
    f(&mut s);
    let b = backend::create_backend(backend::BackendChoice::Cpu).unwrap();
    let mut c = Controller::new(&s, b).unwrap();
    let r = sim::fly(&s, &mut c, |_| {}).unwrap();
    println!("{:10} {:28} rms {:.3} max {:.3} speed {:.1} ess {:.0} div {}", preset.name(), name, r.rms_position_error_after_first_loop_m, r.max_position_error_after_first_loop_m, r.mean_speed_kmh, r.mean_effective_sample_size, r.diverged);
}
fn main() {
    let dur: f64 = std::env::args().nth(1).map(|a| a.parse().unwrap()).unwrap_or(30.0);
    let which: usize = std::env::args().nth(2).map(|a| a.parse().unwrap()).unwrap_or(0);
    let nofloor = |s: &mut quadmppi::config::Scenario| s.cost.stage_floor = f64::MIN;
    let p = Preset::ALL[which];
    let base = |s: &mut quadmppi::config::Scenario| { s.cost.stage_floor = f64::MIN; };
    run("nf", |s| { base(s); }, p, dur);
    if which == 1 {
    run("nf cv.3 sig1.3", |s| { base(s); s.cost.velocity_weight *= 0.3; s.mppi.noise_sigma.iter_mut().for_each(|x| *x *= 1.3) }, p, dur);
    }
}
