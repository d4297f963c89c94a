//! The one mapping of run options onto a scenario: what `quadmppi fly`'s flags, the other
//! commands' shared flags and the Python bindings' keyword arguments set, each onto one
//! field. The command line and the bindings parse and check their own words, then fill a
//! [`ScenarioOverrides`] and apply it.

use crate::config::{
    BackendChoice, ConfigError, Lambda, PidSign, Scenario, TimeAlignment, VehicleConfig,
};
use crate::kernels::reduce::Weighting;

/// Options that each replace one field of a scenario; `None` (or `false`) leaves it as the
/// scenario file or preset has it. Values are not checked here: the scenario's
/// `validate()` names a bad one by its key.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ScenarioOverrides {
    /// The vehicle, applied before everything else by [`Scenario::set_vehicle`], which
    /// rescales the scenario's thrust and rate units to it.
    pub vehicle: Option<VehicleConfig>,
    /// `duration_s` (s).
    pub duration_s: Option<f64>,
    /// `backend`.
    pub backend: Option<BackendChoice>,
    /// `mppi.samples` (K).
    pub samples: Option<usize>,
    /// `mppi.horizon` (N), equal steps of the control period (`mppi.horizon_s` is set to 0).
    pub horizon: Option<usize>,
    /// `mppi.horizon_s` (s), the look-ahead of a step schedule.
    pub horizon_s: Option<f64>,
    /// `mppi.step_growth`.
    pub step_growth: Option<f64>,
    /// `mppi.max_step_s` (s).
    pub max_step_s: Option<f64>,
    /// The control rate (Hz), applied first by [`Scenario::set_rate`], which keeps the
    /// scenario's settings' meaning; the other options are then in steps of the new rate.
    pub rate_hz: Option<f64>,
    /// `mppi.seed`.
    pub seed: Option<u64>,
    /// `reference.scale_m` (m).
    pub scale_m: Option<f64>,
    /// `reference.altitude_m` (m).
    pub altitude_m: Option<f64>,
    /// `reference.period_s` (s).
    pub period_s: Option<f64>,
    /// `mppi.lambda`.
    pub lambda: Option<Lambda>,
    /// `mppi.ess_target` (fraction of K).
    pub ess_target: Option<f64>,
    /// `mppi.noise_correlation`.
    pub noise_correlation: Option<f64>,
    /// `mppi.weighting`.
    pub weighting: Option<Weighting>,
    /// `cost.time_alignment`.
    pub time_alignment: Option<TimeAlignment>,
    /// `pid.sign`.
    pub pid_sign: Option<PidSign>,
    /// `disturbance.mass_error` (fraction).
    pub mass_error: Option<f64>,
    /// `disturbance.wind_m_s` (m/s).
    pub wind_m_s: Option<f64>,
    /// `disturbance.gust_m_s` (m/s).
    pub gust_m_s: Option<f64>,
    /// `disturbance.sensor_noise_m` (m).
    pub sensor_noise_m: Option<f64>,
    /// `disturbance.delay_steps` (steps).
    pub delay_steps: Option<usize>,
    /// `model.delay_s` (s).
    pub model_delay_s: Option<f64>,
    /// `mppi.iterations`.
    pub iterations: Option<usize>,
    /// `mppi.warm_start_iterations`.
    pub warm_start_iterations: Option<usize>,
    /// `mppi.nominal_sample`.
    pub nominal_sample: Option<bool>,
    /// `mppi.recovery_sample`.
    pub recovery_sample: Option<bool>,
    /// `limits.floor_m` (m), declaring a floor.
    pub floor_m: Option<f64>,
    /// `limits.ceiling_m` (m), declaring a ceiling.
    pub ceiling_m: Option<f64>,
    /// `limits.max_tilt_deg` (degrees), declaring a maximum tilt.
    pub max_tilt_deg: Option<f64>,
    /// `limits.max_speed_m_s` (m/s), declaring a maximum speed.
    pub max_speed_m_s: Option<f64>,
    /// `cost.obstacle_margin_m` (m).
    pub obstacle_margin_m: Option<f64>,
    /// `observer.enabled`.
    pub observer: Option<bool>,
}

impl ScenarioOverrides {
    /// Replaces each field of `scenario` that an option is given for. Only the vehicle and
    /// the rate can be refused here ([`Scenario::set_vehicle`] and [`Scenario::set_rate`]
    /// say why; a vehicle's error names a `vehicle.` key); every other value is checked by
    /// the scenario's `validate()`.
    pub fn apply(&self, scenario: &mut Scenario) -> Result<(), ConfigError> {
        fn set<T: Copy>(field: &mut T, value: Option<T>) {
            if let Some(v) = value {
                *field = v;
            }
        }
        let s = scenario;
        // The vehicle first, so the rate is checked against its rate loop.
        if let Some(v) = &self.vehicle {
            s.set_vehicle(v)?;
        }
        // Then the rate, so the other options are in the units of the rate flown
        // (`--rate 100 --horizon 30` is 30 steps of 0.01 s).
        if let Some(hz) = self.rate_hz {
            s.set_rate(hz)?;
        }
        set(&mut s.duration_s, self.duration_s);
        set(&mut s.backend, self.backend);
        set(&mut s.mppi.samples, self.samples);
        if let Some(n) = self.horizon {
            s.mppi.horizon = n;
            s.mppi.horizon_s = 0.0;
        }
        set(&mut s.mppi.horizon_s, self.horizon_s);
        set(&mut s.mppi.step_growth, self.step_growth);
        set(&mut s.mppi.max_step_s, self.max_step_s);
        set(&mut s.mppi.seed, self.seed);
        set(&mut s.reference.scale_m, self.scale_m);
        set(&mut s.reference.altitude_m, self.altitude_m);
        set(&mut s.reference.period_s, self.period_s);
        set(&mut s.mppi.lambda, self.lambda);
        set(&mut s.mppi.ess_target, self.ess_target);
        set(&mut s.mppi.noise_correlation, self.noise_correlation);
        set(&mut s.mppi.weighting, self.weighting);
        set(&mut s.cost.time_alignment, self.time_alignment);
        set(&mut s.pid.sign, self.pid_sign);
        set(&mut s.model.delay_s, self.model_delay_s);
        set(&mut s.mppi.iterations, self.iterations);
        set(
            &mut s.mppi.warm_start_iterations,
            self.warm_start_iterations,
        );
        set(&mut s.mppi.nominal_sample, self.nominal_sample);
        set(&mut s.mppi.recovery_sample, self.recovery_sample);
        let d = &mut s.disturbance;
        set(&mut d.mass_error, self.mass_error);
        set(&mut d.wind_m_s, self.wind_m_s);
        set(&mut d.gust_m_s, self.gust_m_s);
        set(&mut d.sensor_noise_m, self.sensor_noise_m);
        set(&mut d.delay_steps, self.delay_steps);
        let l = &mut s.limits;
        set(&mut l.floor_m, self.floor_m.map(Some));
        set(&mut l.ceiling_m, self.ceiling_m.map(Some));
        set(&mut l.max_tilt_deg, self.max_tilt_deg.map(Some));
        set(&mut l.max_speed_m_s, self.max_speed_m_s.map(Some));
        set(&mut s.cost.obstacle_margin_m, self.obstacle_margin_m);
        set(&mut s.observer.enabled, self.observer);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{
        CostConfig, DisturbanceConfig, LimitsConfig, ModelConfig, MppiConfig, ObserverConfig,
        PidConfig, ReferenceConfig,
    };
    use crate::presets::Preset;

    #[test]
    fn each_option_replaces_its_field_and_nothing_else() {
        let base = Preset::PreciseCircle.scenario();
        let mut s = base.clone();
        ScenarioOverrides::default().apply(&mut s).unwrap();
        assert_eq!(s, base);
        let o = ScenarioOverrides {
            vehicle: None,
            duration_s: Some(12.0),
            backend: Some(BackendChoice::Cpu),
            samples: Some(64),
            horizon: Some(30),
            horizon_s: None,
            step_growth: Some(1.2),
            max_step_s: Some(0.08),
            rate_hz: Some(50.0),
            seed: Some(7),
            scale_m: Some(2.0),
            altitude_m: Some(3.0),
            period_s: Some(6.0),
            lambda: Some(Lambda::Fixed(0.1)),
            ess_target: Some(0.05),
            noise_correlation: Some(0.3),
            weighting: Some(Weighting::Normalized),
            time_alignment: Some(TimeAlignment::Lagged),
            pid_sign: Some(PidSign::Code),
            mass_error: Some(0.2),
            wind_m_s: Some(3.0),
            gust_m_s: Some(1.0),
            sensor_noise_m: Some(0.02),
            delay_steps: Some(2),
            model_delay_s: Some(0.1),
            iterations: Some(3),
            warm_start_iterations: Some(40),
            nominal_sample: Some(true),
            recovery_sample: Some(true),
            floor_m: Some(0.5),
            ceiling_m: Some(9.0),
            max_tilt_deg: Some(45.0),
            max_speed_m_s: Some(6.0),
            obstacle_margin_m: Some(0.7),
            observer: Some(true),
        };
        o.apply(&mut s).unwrap();
        // The base with each overridden field replaced, section by section.
        let expected = Scenario {
            duration_s: 12.0,
            backend: BackendChoice::Cpu,
            mppi: MppiConfig {
                // Options are in the units of the rate flown: --horizon 30 is 30 steps of
                // 0.02 s.
                horizon_s: 0.0,
                step_growth: 1.2,
                max_step_s: 0.08,
                rate_independent: true,
                samples: 64,
                horizon: 30,
                seed: 7,
                lambda: Lambda::Fixed(0.1),
                ess_target: 0.05,
                noise_correlation: 0.3,
                weighting: Weighting::Normalized,
                iterations: 3,
                warm_start_iterations: 40,
                nominal_sample: true,
                recovery_sample: true,
                ..base.mppi
            },
            model: ModelConfig {
                dt_s: 0.02,
                delay_s: 0.1,
                ..base.model
            },
            reference: ReferenceConfig {
                scale_m: 2.0,
                altitude_m: 3.0,
                period_s: 6.0,
                ..base.reference
            },
            cost: CostConfig {
                time_alignment: TimeAlignment::Lagged,
                obstacle_margin_m: 0.7,
                ..base.cost
            },
            pid: PidConfig {
                sign: PidSign::Code,
                ..base.pid
            },
            disturbance: DisturbanceConfig {
                mass_error: 0.2,
                wind_m_s: 3.0,
                gust_m_s: 1.0,
                sensor_noise_m: 0.02,
                delay_steps: 2,
                ..base.disturbance
            },
            limits: LimitsConfig {
                floor_m: Some(0.5),
                ceiling_m: Some(9.0),
                max_tilt_deg: Some(45.0),
                max_speed_m_s: Some(6.0),
                ..base.limits
            },
            observer: ObserverConfig {
                enabled: true,
                ..base.observer
            },
            ..base
        };
        assert_eq!(s, expected);
    }

    #[test]
    fn the_vehicle_comes_before_the_rate() {
        let vehicle = VehicleConfig {
            rate_time_constant_s: 0.015,
            ..VehicleConfig::paper()
        };
        let mut s = Preset::PreciseCircle.scenario();
        let o = ScenarioOverrides {
            vehicle: Some(vehicle.clone()),
            rate_hz: Some(100.0),
            ..ScenarioOverrides::default()
        };
        o.apply(&mut s).unwrap();
        let mut expected = Preset::PreciseCircle.scenario();
        expected.set_vehicle(&vehicle).unwrap();
        expected.set_rate(100.0).unwrap();
        assert_eq!(s, expected);
        s.validate().unwrap();
        let bad = ScenarioOverrides {
            vehicle: Some(VehicleConfig {
                mass_kg: 0.0,
                ..vehicle
            }),
            ..ScenarioOverrides::default()
        };
        let e = bad
            .apply(&mut Preset::PreciseCircle.scenario())
            .unwrap_err();
        assert_eq!(e.field, "vehicle.mass_kg");
    }
}
