//! One motor-plus-observer instance, stepped sample by sample.
//!
//! Order of one sample k (time `k·T_s`, never accumulated):
//! 1. measure the current `i_k`; the scenario's speed reference and load at k;
//! 2. observer: voltage model over sample k−1 (voltage applied then, currents at k−1 and k; a
//!    compensated integrator evaluated at ω̂_f of k−1), current model advanced over the same sample
//!    with the trapezoidal mean current and ω̂, T̂_r of k−1, then the speed adaptation (held at the
//!    I-f frequency during an I-f start) and the T_r identification;
//! 3. metrics and divergence on the state at k;
//! 4. start-up aid (hand-over), controller → voltage `u_k`; the inverter's output for it; the voltage
//!    the observer gets for its next sample (measured on that output, or reconstructed);
//! 5. plant RK4 over `[k, k+1]` with `u_k` and the load torque of sample k held (a holding brake, while
//!    it holds, keeps ω_m).
//!
//! With a `premagnetise` start ([`super::start_sequence`]) the speed reference of the first `t0`
//! samples is the start's (0, then ramped), and every scenario time counts from t0.

use super::compensation::CompKind;
use super::component::component;
use super::controller::{ControlInput, Controller, CtlParams, CtlState};
use super::current_model::{CmParams, CmState, CurrentModel};
use super::full_order::{FoParams, FoState, FullOrder};
use super::inverter::{InvState, Inverter, InverterParams};
use super::machine::{PlantConsts, PlantParams, PlantSaved, PlantState, plant_rk4_step, stator_flux, torque};
use super::metrics::{Judging, MetricAcc, MetricParams, MetricState, Outcome, Sample};
use super::profile::{Profile, ProfileParams};
use super::real::{Mask, Real, Vec2, part, unit_or_alpha};
use super::reduced_order::{ReducedOrder, RoParams, RoState};
use super::sensors::{SensorParams, Sensors, unit_phasor};
use super::speed_mras::{MrasParams, MrasState, SpeedMras};
use super::start_sequence::{StartParams, StartSequence, StartState, implied_stator_flux};
use super::startup::{NEVER, StartupAid, StartupParams, StartupState};
use super::tr_id::{TrId, TrIdParams, TrIdState};
use super::twin::Twin;
use super::voltage_model::{VmParams, VmState, VoltageModel};
use crate::params::{Config, ControlMode, FieldAngle, IntegratorKind, ObserverKind, Startup, TrIdMethod};
use serde::Serialize;

/// A prescribed αβ voltage sequence for `replay` mode: (first sample it applies at, u_α, u_β).
pub type Replay = Vec<(u32, f64, f64)>;

/// A decimated trace row (f64 whatever the instance's float type).
#[derive(Clone, Debug, Default, Serialize)]
pub struct TraceRow {
    /// Time of the row (trace.csv's `t_s`).
    #[serde(rename = "t_s")]
    pub time_s: f64,
    /// The same in scenario time: from the end of the start sequence (negative during it).
    pub t_scenario_s: f64,
    pub w_ref_rad_s: f64,
    pub w_m_rad_s: f64,
    pub w_m_hat_rad_s: f64,
    /// The least and largest ω̂_m and i_sT* over the row's samples (this one and the decimated ones
    /// after it): a mode the decimation would alias (one at f_s/2) shows as a band.
    pub w_m_hat_min_rad_s: f64,
    pub w_m_hat_max_rad_s: f64,
    pub t_load_nm: f64,
    pub t_e_nm: f64,
    pub t_r_s: f64,
    pub t_r_hat_s: f64,
    pub psi_r_mag_wb: f64,
    pub psi_v_mag_wb: f64,
    pub psi_i_mag_wb: f64,
    pub psi_r_alpha_wb: f64,
    pub psi_r_beta_wb: f64,
    pub psi_v_alpha_wb: f64,
    pub psi_v_beta_wb: f64,
    pub psi_i_alpha_wb: f64,
    pub psi_i_beta_wb: f64,
    pub psi_s_alpha_wb: f64,
    pub psi_s_beta_wb: f64,
    pub psi_s_vm_alpha_wb: f64,
    pub psi_s_vm_beta_wb: f64,
    pub i_alpha_a: f64,
    pub i_beta_a: f64,
    pub i_m_ref_a: f64,
    pub i_t_ref_a: f64,
    pub i_t_ref_min_a: f64,
    pub i_t_ref_max_a: f64,
    pub u_alpha_v: f64,
    pub u_beta_v: f64,
}

impl TraceRow {
    /// Widens the row's extremes to a later sample's ω̂_m and i_sT*.
    pub fn include(&mut self, w_m_hat_rad_s: f64, i_t_ref_a: f64) {
        self.w_m_hat_min_rad_s = self.w_m_hat_min_rad_s.min(w_m_hat_rad_s);
        self.w_m_hat_max_rad_s = self.w_m_hat_max_rad_s.max(w_m_hat_rad_s);
        self.i_t_ref_min_a = self.i_t_ref_min_a.min(i_t_ref_a);
        self.i_t_ref_max_a = self.i_t_ref_max_a.max(i_t_ref_a);
    }
}

component! {
/// One instance: its components, each declared with its model (`model::component`), and its own
/// fields. Declared once, as its components are: its block gather and block key
/// ([`super::block`]), its GPU twins `Params` and `State` ([`GpuParams`], [`GpuState`]) and its
/// states to the linearised loop follow from the `=>` after each field.
#[derive(Clone)]
pub struct Instance<T: Real> params GpuParams as "Params" state GpuState as "State" live "Live" {
    pub n_steps: u32 => param u32,
    pub k: u32 => state u32,
    pub t_s: T => param f32,
    /// T_s exactly (f64), for the times the outcome and traces report.
    pub t_s_s: f64,
    pub h_plant: T => param f32,
    pub substeps: u32 => param u32,
    pub mode: ControlMode => param u32,
    pub field_angle: FieldAngle => param u32,
    /// Which observer runs (`observer.kind`): the MRAS's `vm`, `cm`, `mras`, `trid`, or `ro`.
    pub observer: ObserverKind => param u32,
    pub plant: PlantParams<T> => param PlantConsts,
    pub x: PlantState<T> => state PlantSaved as nested,
    /// The plant's state at the last sample taken (what traces show beside that sample's estimates).
    pub x_sample: PlantState<T>,
    pub sensors: Sensors<T> => param SensorParams,
    pub inverter: Inverter<T> => split [InverterParams, InvState] as nested,
    pub vm: VoltageModel<T> => split [VmParams, VmState] as nested,
    pub cm: CurrentModel<T> => split [CmParams, CmState] as nested,
    /// The controller's own current model in observer-only mode (fed the true speed and T̂_r0; the
    /// shader steps it with `cm`'s constants).
    pub cm_ctl: CurrentModel<T> => state CmState as nested,
    pub mras: SpeedMras<T> => split [MrasParams, MrasState] as nested,
    /// The reduced-order flux observer (`observer.kind = reduced_order`).
    pub ro: ReducedOrder<T> => split [RoParams, RoState] as nested,
    /// The adaptive full-order flux observer (`observer.kind = full_order_*`, both gain designs).
    pub fo: FullOrder<T> => split [FoParams, FoState] as nested,
    pub trid: TrId<T> => split [TrIdParams, TrIdState] as nested,
    pub ctl: Controller<T> => split [CtlParams, CtlState] as nested,
    pub start: StartSequence<T> => split [StartParams, StartState],
    pub startup: StartupAid<T> => split [StartupParams, StartupState],
    pub speed_ref: Profile<T> => param ProfileParams,
    pub load: Profile<T> => param ProfileParams,
    pub metrics: MetricAcc<T> => split [MetricParams, MetricState],
    /// Injection phase increment per sample in units of 2^-32 turns (exact integer phase).
    pub inj_phase_inc: u32 => param u32,
    pub t_r_hat0_s: T,
    /// What the outcome is judged against (the true T_r, the levels, the flux reference).
    pub judging: Judging,
    pub u_applied: Vec2<T>,
    /// The observer's voltage and current of sample k−1 (states of the one-sample map).
    pub u_meas_prev: Vec2<T> => state Vec2<f32> as vector,
    pub i_meas_prev: Vec2<T> => state Vec2<f32> as vector,
    pub i_meas: Vec2<T>,
    pub t_load_nm: T,
    pub w_ref: T,
    pub replay: Replay,
    pub replay_idx: usize => state u32,
    pub done: bool => state u32,
    /// The GPU trace buffer's slot for this instance's rows (the GPU engine sets it; 0 elsewhere).
    pub trace_slot: u32 => param u32,
}
}

/// What the observer gives the rest of a sample: the voltage and current models' rotor fluxes, the
/// sample's mean current, ω̂_f, and whether the T_r law adapted.
#[derive(Clone, Copy)]
pub struct Observation<T: Real> {
    pub psi_v: Vec2<T>,
    pub psi_i: Vec2<T>,
    pub i_mean: Vec2<T>,
    pub w_sync: T,
    pub tr_active: T::Mask,
}

/// Sine of the integer phase `k·inc` (2^-32 turns), by the noise generator's polynomial phasor
/// (phase resolution 2^-26 turns, error < 1e-7; no library sine).
#[inline(always)]
pub fn phase_sin<T: Real>(k: u32, inc: u32) -> T {
    if inc == 0 {
        return T::zero();
    }
    unit_phasor::<T>(T::words(|_| k.wrapping_mul(inc))).b
}

/// Injection phase increment per sample (2^-32 turns); 0 when neither the i_sM* injection nor the
/// literal reading uses it.
fn inj_phase_inc(cfg: &Config) -> u32 {
    let t = &cfg.trid;
    let used =
        (t.method.injects() && t.inj_amp_a > 0.0) || (t.method == TrIdMethod::PaperLiteral && t.literal_amp_wb > 0.0);
    if used { ((t.inj_freq_hz * cfg.sim.t_s_s).fract() * 4294967296.0).round() as u64 as u32 } else { 0 }
}

impl<T: Real> Instance<T> {
    pub fn new(cfg: &Config, replay: Replay) -> Self {
        let t_s = cfg.sim.t_s_s;
        let t0 = super::start_sequence::offset_s(cfg);
        let substeps = cfg.sim.plant_substeps.max(1);
        let mut inst = Self {
            n_steps: super::start_sequence::run_steps(cfg) as u32,
            k: 0,
            t_s: T::lit(t_s),
            t_s_s: t_s,
            h_plant: T::lit(t_s / substeps as f64),
            substeps,
            mode: cfg.controller.mode,
            field_angle: cfg.controller.field_angle,
            observer: cfg.observer.kind,
            plant: PlantParams::new(cfg),
            x: PlantState { saturated: cfg.machine.saturation, ..Default::default() },
            x_sample: PlantState { saturated: cfg.machine.saturation, ..Default::default() },
            sensors: Sensors::new(&cfg.sensors, cfg.sim.seed, cfg.sim.instance_id),
            inverter: Inverter::new(cfg),
            vm: VoltageModel::new(cfg),
            cm: CurrentModel::new(cfg.nominal.l_m_h),
            cm_ctl: CurrentModel::new(cfg.nominal.l_m_h),
            mras: SpeedMras::new(cfg),
            ro: ReducedOrder::new(cfg),
            fo: FullOrder::new(cfg),
            trid: TrId::new(cfg),
            ctl: Controller::new(cfg),
            start: StartSequence::new(cfg),
            startup: StartupAid::new(cfg),
            speed_ref: Profile::new(cfg.scenario.speed_initial_rad_s, &cfg.scenario.speed_changes, t0, t_s),
            load: Profile::new(cfg.scenario.load_initial_nm, &cfg.scenario.load_changes, t0, t_s),
            metrics: MetricAcc::new(cfg),
            inj_phase_inc: inj_phase_inc(cfg),
            t_r_hat0_s: T::lit(cfg.nominal.t_r_hat0_s),
            judging: Judging {
                t_r_actual_s: cfg.t_r_actual_s(),
                levels: super::metrics::levels(cfg),
                psi_ref_wb: cfg.controller.psi_r_ref_wb,
            },
            u_applied: Vec2::zero(),
            u_meas_prev: Vec2::zero(),
            i_meas_prev: Vec2::zero(),
            i_meas: Vec2::zero(),
            t_load_nm: T::zero(),
            w_ref: T::zero(),
            replay,
            replay_idx: 0,
            done: false,
            trace_slot: 0,
        };
        inst.i_meas_prev = inst.sensors.measure_current(inst.x.i_s, 0);
        inst
    }

    /// The observer's speed estimate ω̂_e (electrical rad/s), what the drive and the metrics read.
    /// A second observer is an arm here, in [`Self::set_speed_estimate`] and in `observer_step`.
    #[inline(always)]
    pub fn w_e_hat(&self) -> T {
        match self.observer {
            ObserverKind::Mras => self.mras.w_e_hat,
            ObserverKind::ReducedOrder => self.ro.w_e_hat,
            ObserverKind::FullOrderKubota | ObserverKind::FullOrderStabilised => self.fo.w_e_filt,
        }
    }

    /// Sets the observer's speed estimate and the state that carries it (the MRAS's PI integral).
    pub fn set_speed_estimate(&mut self, w_e: T) {
        match self.observer {
            ObserverKind::Mras => {
                self.mras.w_e_hat = w_e;
                self.mras.integral = w_e;
            }
            ObserverKind::ReducedOrder => self.ro.w_e_hat = w_e,
            ObserverKind::FullOrderKubota | ObserverKind::FullOrderStabilised => {
                self.fo.w_e_hat = w_e;
                self.fo.w_e_filt = w_e;
                self.fo.integral = w_e;
            }
        }
    }

    /// The flux the drive orients on, as the observer estimates it (T model's rotor flux): the
    /// MRAS's current model, or the reduced-order or full-order observer's.
    pub fn observer_flux(&self) -> Vec2<T> {
        match self.observer {
            ObserverKind::Mras => self.cm.psi_r,
            ObserverKind::ReducedOrder => self.ro.psi_rr.scale(self.ro.t_scale),
            ObserverKind::FullOrderKubota | ObserverKind::FullOrderStabilised => self.fo.psi_rr.scale(self.fo.t_scale),
        }
    }

    /// Mechanical speed estimate ω̂_m (rad/s).
    pub fn w_m_hat(&self) -> T {
        self.w_e_hat() / self.plant.pole_pairs
    }

    /// Runs one sample. Returns false when the run has ended or diverged.
    ///
    /// Each step below is a part (`T::part`): for one instance nothing, for a block a function of its
    /// own compiled for the block's instructions (`lanes::Isa`), so the compiler never optimises the
    /// whole step of a block as one function.
    #[inline(always)]
    pub fn step(&mut self) -> bool {
        if self.done || self.k >= self.n_steps {
            self.done = true;
            return false;
        }
        let k = self.k;
        let live = self.metrics.alive;
        // 1. measure; the scenario's speed reference and load at k
        self.i_meas = part!(T, self.sensors.measure_current(self.x.i_s, k));
        let inj_sin: T = phase_sin(k, self.inj_phase_inc);
        self.scenario_step(k);
        // 2. observer
        let obs = if self.observer == ObserverKind::Mras {
            self.observer_step(k, inj_sin, live)
        } else {
            part!(T, self.one_flux_observer_step(k, live))
        };
        // 3. metrics
        let w_m_hat = self.w_m_hat();
        let sample = Sample {
            w_ref: self.w_ref,
            w_m: self.x.w_m,
            w_m_hat,
            psi_plant: self.x.psi_r.norm(),
            psi_v: obs.psi_v.norm(),
            psi_i: obs.psi_i.norm(),
            i_s: self.x.i_s.norm(),
            t_r_hat: self.trid.t_r_hat_s,
            finite: self.x.is_finite()
                & obs.psi_v.is_finite()
                & obs.psi_i.is_finite()
                & w_m_hat.is_finite()
                & self.trid.t_r_hat_s.is_finite(),
            start_stop: self.startup.start_stop(k),
            tr_active: obs.tr_active,
            i_t_ref: self.ctl.i_t_ref_last,
            i_limited: self.ctl.i_limited_last.gt(T::lit(0.5)),
            u_limited: self.ctl.u_limited_last.gt(T::lit(0.5)),
        };
        // (in a block, lanes that diverged run on but are no longer measured)
        if !part!(T, self.metrics.metrics_step(k, &sample)).any() {
            self.done = true;
            return false;
        }
        // 4. controller, the inverter, and the observer's voltage for its next sample
        let u_cmd = part!(T, self.control_step(k, &obs, inj_sin));
        part!(T, {
            let u_cmd = self.inverter.delayed(u_cmd);
            let u_mod = self.inverter.modulator_reference(u_cmd, self.i_meas);
            let u = self.inverter.output_voltage(u_mod, self.x.i_s);
            self.u_applied = u;
            self.u_meas_prev = self.observed_voltage(u_cmd, u, k);
        });
        self.i_meas_prev = self.i_meas;
        // 5. plant
        part!(T, self.plant_step(k, self.u_applied));
        self.k += 1;
        true
    }

    /// The scenario at sample k: the speed reference (the start's, before t0) and the load torque.
    #[inline(always)]
    fn scenario_step(&mut self, k: u32) {
        self.w_ref = if self.start.premagnetise && k < self.start.t0_step {
            self.start.start_reference(k, self.speed_ref.initial)
        } else {
            self.speed_ref.profile_value(k)
        };
        self.t_load_nm = self.load.profile_value(k);
    }

    /// The MRAS observer (step 2) over sample k−1 → k: the voltage model (compensated at ω̂_f of
    /// k−1), the current model, the speed MRAS (held by the start-up aid while it holds), the T_r law;
    /// the models and the law each a part. The other observers are `one_flux_observer_step`'s.
    #[inline(always)]
    fn observer_step(&mut self, k: u32, inj_sin: T, live: T::Mask) -> Observation<T> {
        // A block's stopped lanes compute on unmeasured; hold their ω̂ and T̂_r at harmless values so a
        // runaway lane cannot send the whole block down the library-function paths of φ₁ and eq (8).
        // (No effect on a running instance.)
        self.mras.w_e_hat = T::select(live, self.mras.w_e_hat, T::zero());
        self.trid.t_r_hat_s = T::select(live, self.trid.t_r_hat_s, self.t_r_hat0_s);
        let t_s = self.t_s;
        let w_e_hat_prev = self.mras.w_e_hat;
        let t_r_hat_prev = self.trid.t_r_hat_s;
        let i_mean = self.i_meas_prev.add(self.i_meas).scale(T::lit(0.5));
        let comp_on = self.vm.comp.kind != CompKind::Off;
        let sync_needed = comp_on || self.startup.hold_start || self.startup.kind == Startup::If;
        // ω̂_f, the observer's synchronous-frequency estimate: the compensation's frequency, the
        // release of a held start and the I-f hand-over check
        let w_sync = if sync_needed {
            part!(T, self.vm.comp.flux_frequency(w_e_hat_prev, t_r_hat_prev, self.cm.psi_r, self.i_meas_prev))
        } else {
            T::zero()
        };
        let w_f = if comp_on { w_sync } else { T::zero() };
        // a start-up aid closes the loop until the hand-over (observer-only: the observer never does,
        // but its estimate is what is judged, so it runs as after one)
        let open = if self.mode == ControlMode::Sensorless { self.startup.aided() } else { T::Mask::splat(false) };
        let (u0, i0, i1) = (self.u_meas_prev, self.i_meas_prev, self.i_meas);
        let psi_v = part!(T, self.vm.voltage_model_step(u0, i0, i1, w_f, open));
        let psi_i = part!(T, self.cm.current_model_step(i_mean, w_e_hat_prev, t_r_hat_prev, t_s));
        self.mras.speed_mras_step(psi_i, psi_v, t_s);
        if self.startup.kind == Startup::If {
            self.mras.speed_mras_hold(self.startup.observer_held(), self.startup.if_w_e);
        } else if self.startup.hold_start {
            self.startup.observer_release(k, self.start.premagnetising(k), w_sync, live);
            let held = self.startup.observer_held();
            let w_hold =
                if self.startup.kind == Startup::Sensored { self.plant.pole_pairs * self.x.w_m } else { T::zero() };
            self.mras.speed_mras_hold_estimate(held, w_hold);
            if self.vm.integrator.kind == IntegratorKind::Pure && held.any() {
                let seed = implied_stator_flux(self.vm.sigma_l_s_h, self.vm.l_r_over_l_m, self.i_meas, psi_i);
                self.vm.integrator.x = Vec2::select(held, seed, self.vm.integrator.x);
            }
        }
        let field_obs = unit_or_alpha(psi_i);
        let w_err = self.w_ref - self.w_m_hat();
        let vm = &self.vm;
        let (trid, i_meas) = (&mut self.trid, self.i_meas);
        let tr_active =
            part!(T, trid.tr_id_step(k, psi_v, psi_i, i_mean, i_meas, field_obs, inj_sin, vm, w_f, open, w_err, t_s));
        Observation { psi_v, psi_i, i_mean, w_sync, tr_active }
    }

    /// An observer with one flux — the reduced-order or the full-order one — (step 2) over sample
    /// k−1 → k, held by the start-up aid while it holds; its flux is both the "voltage-model" and
    /// the "current-model" flux of the observation, its flux rotation ω_s the observer's
    /// synchronous frequency.
    #[inline(always)]
    fn one_flux_observer_step(&mut self, k: u32, live: T::Mask) -> Observation<T> {
        let i_mean = self.i_meas_prev.add(self.i_meas).scale(T::lit(0.5));
        let (u, i0, i1, t_s) = (self.u_meas_prev, self.i_meas_prev, self.i_meas, self.t_s);
        // a block's stopped lanes hold their speed estimates at zero (no effect on a running one)
        let (psi, w_sync) = match self.observer {
            ObserverKind::ReducedOrder => {
                self.ro.w_e_hat = T::select(live, self.ro.w_e_hat, T::zero());
                (self.ro.reduced_order_step(u, i0, i1, t_s), self.ro.w_s)
            }
            _ => {
                self.fo.w_e_hat = T::select(live, self.fo.w_e_hat, T::zero());
                self.fo.integral = T::select(live, self.fo.integral, T::zero());
                self.fo.w_e_filt = T::select(live, self.fo.w_e_filt, T::zero());
                (self.fo.full_order_step(u, i0, i1, t_s), self.fo.w_s)
            }
        };
        if self.startup.kind == Startup::If {
            self.one_flux_hold(self.startup.observer_held(), self.startup.if_w_e);
        } else if self.startup.hold_start {
            self.startup.observer_release(k, self.start.premagnetising(k), w_sync, live);
            let w_hold =
                if self.startup.kind == Startup::Sensored { self.plant.pole_pairs * self.x.w_m } else { T::zero() };
            self.one_flux_hold(self.startup.observer_held(), w_hold);
        }
        Observation { psi_v: psi, psi_i: psi, i_mean, w_sync, tr_active: T::Mask::splat(false) }
    }

    /// Holds a one-flux observer's speed estimate at `w_e` for the instances in `hold`.
    #[inline(always)]
    fn one_flux_hold(&mut self, hold: T::Mask, w_e: T) {
        match self.observer {
            ObserverKind::ReducedOrder => self.ro.reduced_order_hold(hold, w_e),
            _ => self.fo.full_order_hold(hold, w_e),
        }
    }

    /// The start-up aid (its hand-over) and the controller (step 4): the voltage `u_k`.
    #[inline(always)]
    fn control_step(&mut self, k: u32, obs: &Observation<T>, inj_sin: T) -> Vec2<T> {
        let t_s = self.t_s;
        let Observation { psi_v, psi_i, i_mean, w_sync, .. } = *obs;
        match self.mode {
            ControlMode::Sensorless | ControlMode::ObserverOnly => {
                // Observer-only runs as a sensored start that never hands over.
                let (sensored, aided) = match (self.mode, self.startup.kind) {
                    (ControlMode::ObserverOnly, _) => (true, T::Mask::splat(true)),
                    (_, Startup::Sensored) => {
                        let w_e = self.plant.pole_pairs * self.x.w_m;
                        (true, self.startup.sensored_step(k, self.w_e_hat(), w_e, self.w_ref, self.metrics.alive))
                    }
                    _ => (false, T::Mask::splat(false)),
                };
                let (mut w_fb, mut t_r_ctl, mut psi_cm) = (self.w_m_hat(), self.trid.t_r_hat_s, psi_i);
                if sensored && aided.any() {
                    let w_e = self.plant.pole_pairs * self.x.w_m;
                    let psi = self.cm_ctl.current_model_step(i_mean, w_e, self.t_r_hat0_s, t_s);
                    w_fb = T::select(aided, self.x.w_m, w_fb);
                    t_r_ctl = T::select(aided, self.t_r_hat0_s, t_r_ctl);
                    psi_cm = Vec2::select(aided, psi, psi_cm);
                }
                let psi_field = if self.field_angle == FieldAngle::VoltageModel { psi_v } else { psi_cm };
                let inj = if self.trid.method.injects() { inj_sin } else { T::zero() };
                let mut inp = ControlInput {
                    w_ref_rad_s: self.w_ref,
                    w_fb_rad_s: w_fb,
                    i_s: self.i_meas,
                    psi_field,
                    t_r_hat_s: t_r_ctl,
                    inj_sin: inj,
                    speed_hold: if self.start.premagnetise {
                        self.start.premagnetising(k)
                    } else {
                        T::Mask::splat(false)
                    },
                    if_on: T::Mask::splat(false),
                    if_field: Vec2::new(T::one(), T::zero()),
                    if_w_e: T::zero(),
                    if_i_t_a: T::zero(),
                };
                if self.startup.kind == Startup::If && self.startup.aided().any() {
                    let (now, on) = self.startup.if_step(k, w_sync, self.w_ref, self.metrics.alive);
                    let theta = self.startup.if_field();
                    if now.any() {
                        self.ctl.if_handover(now, self.i_meas, theta, unit_or_alpha(psi_field));
                    }
                    inp.if_on = on;
                    inp.if_field = theta;
                    inp.if_w_e = self.startup.if_w_e;
                    // premagnetising, the I-f vector is the magnetising current alone (its full vector
                    // would flux the braked rotor to L_m·|i|, beyond saturation)
                    let i_t = T::select(self.w_ref.lt(T::zero()), -self.startup.if_i_t_a, self.startup.if_i_t_a);
                    inp.if_i_t_a = T::select(inp.speed_hold, T::zero(), i_t);
                    self.startup.if_advance(on, self.plant.pole_pairs * self.w_ref, t_s);
                }
                self.ctl.vector_control(&inp, t_s)
            }
            ControlMode::Vhz => self.ctl.vhz_control(self.w_ref, t_s),
            ControlMode::Replay => {
                while self.replay_idx + 1 < self.replay.len() && self.replay[self.replay_idx + 1].0 <= k {
                    self.replay_idx += 1;
                }
                match self.replay.get(self.replay_idx) {
                    Some(&(k0, a, b)) if k0 <= k => self.ctl.limit_voltage(Vec2::new(T::lit(a), T::lit(b))).0,
                    _ => Vec2::zero(),
                }
            }
        }
    }

    /// The voltage the observer gets for sample k: measured on the inverter's output `u`, or
    /// reconstructed from the controller's `u_cmd` (`sensors.voltage`).
    #[inline(always)]
    fn observed_voltage(&self, u_cmd: Vec2<T>, u: Vec2<T>, k: u32) -> Vec2<T> {
        let rec = self.sensors.reconstructed;
        if rec.all() {
            return self.inverter.reconstructed_voltage(u_cmd, self.i_meas);
        }
        let measured = self.sensors.measure_voltage(u, k);
        if !rec.any() {
            return measured;
        }
        Vec2::select(rec, self.inverter.reconstructed_voltage(u_cmd, self.i_meas), measured)
    }

    /// The plant (step 5) over `[k, k+1]` with `u_k` and the load of sample k held (RK4 substeps).
    #[inline(always)]
    fn plant_step(&mut self, k: u32, u: Vec2<T>) {
        self.x_sample = self.x;
        let braked = self.start.braked(k);
        for _ in 0..self.substeps {
            self.x = plant_rk4_step(&self.plant, &self.x, u, self.t_load_nm, self.h_plant, braked);
        }
    }

    /// The instance's state at the last completed sample, for a trace.
    pub fn snapshot(&self) -> TraceRow {
        let f = |x: T| x.as_f64();
        let x = &self.x_sample;
        let psi_s = stator_flux(&self.plant, x);
        // the observer's two fluxes (the reduced-order and full-order observers have one)
        let (psi_v, psi_i) = match self.observer {
            ObserverKind::Mras => (self.vm.psi_r, self.cm.psi_r),
            _ => (self.observer_flux(), self.observer_flux()),
        };
        let time_s = self.k.saturating_sub(1) as f64 * self.t_s_s;
        TraceRow {
            time_s,
            t_scenario_s: time_s - self.start.t0_step as f64 * self.t_s_s,
            w_ref_rad_s: f(self.w_ref),
            w_m_rad_s: f(x.w_m),
            w_m_hat_rad_s: f(self.w_m_hat()),
            w_m_hat_min_rad_s: f(self.w_m_hat()),
            w_m_hat_max_rad_s: f(self.w_m_hat()),
            t_load_nm: f(self.t_load_nm),
            t_e_nm: f(torque(&self.plant, x)),
            t_r_s: self.judging.t_r_actual_s,
            t_r_hat_s: f(self.trid.t_r_hat_s),
            psi_r_mag_wb: f(x.psi_r.norm()),
            psi_v_mag_wb: f(psi_v.norm()),
            psi_i_mag_wb: f(psi_i.norm()),
            psi_r_alpha_wb: f(x.psi_r.a),
            psi_r_beta_wb: f(x.psi_r.b),
            psi_v_alpha_wb: f(psi_v.a),
            psi_v_beta_wb: f(psi_v.b),
            psi_i_alpha_wb: f(psi_i.a),
            psi_i_beta_wb: f(psi_i.b),
            psi_s_alpha_wb: f(psi_s.a),
            psi_s_beta_wb: f(psi_s.b),
            psi_s_vm_alpha_wb: f(self.vm.psi_s.a),
            psi_s_vm_beta_wb: f(self.vm.psi_s.b),
            i_alpha_a: f(x.i_s.a),
            i_beta_a: f(x.i_s.b),
            i_m_ref_a: f(self.ctl.i_m_ref_last),
            i_t_ref_a: f(self.ctl.i_t_ref_last),
            i_t_ref_min_a: f(self.ctl.i_t_ref_last),
            i_t_ref_max_a: f(self.ctl.i_t_ref_last),
            u_alpha_v: f(self.u_applied.a),
            u_beta_v: f(self.u_applied.b),
        }
    }

    pub fn outcome(&self) -> Outcome {
        self.lane_outcome(0, &self.judging)
    }

    /// The outcome of the instance in lane `lane`, judged against that lane's own `judging` (a block's
    /// lanes may differ in it).
    pub fn lane_outcome(&self, lane: usize, judging: &Judging) -> Outcome {
        let h = T::word_lane(self.startup.handover_step, lane);
        let handover_s = if h == NEVER { f64::NAN } else { h as f64 * self.t_s_s };
        let mut o = self.metrics.outcome(lane, self.t_s_s, self.trid.t_r_hat_s.lane(lane), self.k, handover_s, judging);
        o.scenario_t0_s = self.start.t0_step as f64 * self.t_s_s;
        o.keep_applicable(self.mode);
        o
    }
}

/// Runs one instance to the end; records a trace row every `trace_every` samples (0 = no trace), each
/// with the extremes of ω̂_m and i_sT* over its samples.
pub fn run_instance<T: Real>(cfg: &Config, replay: Replay, trace_every: u32) -> (Outcome, Vec<TraceRow>) {
    let mut inst = Instance::<T>::new(cfg, replay);
    let mut trace = Vec::new();
    if let Some(rows) = inst.n_steps.checked_div(trace_every) {
        trace.reserve(rows as usize + 2);
    }
    while inst.step() {
        if trace_every == 0 {
            continue;
        }
        if (inst.k - 1).is_multiple_of(trace_every) {
            trace.push(inst.snapshot());
        } else if let Some(row) = trace.last_mut() {
            row.include(inst.w_m_hat().as_f64(), inst.ctl.i_t_ref_last.as_f64());
        }
    }
    (inst.outcome(), trace)
}

// ---- The instance's GPU twin (generated above: `GpuParams`, `GpuState`) ----

impl Instance<f32> {
    /// Takes the state back from the shader after a dispatch (the outcome reads its metrics, T̂_r,
    /// hand-over step and sample count). The shader stops an instance at the sample it diverges in,
    /// so its T̂_r is the one at the stop.
    pub fn take_gpu_state(&mut self, s: &GpuState) {
        self.set_state(s);
        self.metrics.t_r_hat_at_stop = self.trid.t_r_hat_s;
    }
}
