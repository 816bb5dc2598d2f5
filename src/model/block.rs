//! A block: up to N instances that share every discrete choice (mode, integrator, T_r law, sample
//! counts, profile and window timing) run as one instance of [`Lanes`], one per lane.
//!
//! Each lane is built by the ordinary constructor ([`Instance::new`] in the scalar float) and gathered
//! here field by field; a block of fewer than N instances repeats its last one in the spare lanes.
//! Every field is named (struct literals), so a field added to the model cannot be forgotten here.

use super::compensation::Compensation;
use super::controller::{Controller, Pi};
use super::current_model::CurrentModel;
use super::instance::Instance;
use super::integrator::{Integrator, Neuron};
use super::lanes::{LaneMask, Lanes};
use super::machine::{PlantParams, PlantState};
use super::metrics::MetricAcc;
use super::profile::Profile;
use super::real::{Real, Vec2};
use super::sensors::Sensors;
use super::speed_mras::SpeedMras;
use super::start_sequence::StartSequence;
use super::startup::StartupAid;
use super::tr_correlation::{BandPass, Correlation, MatchedPath};
use super::tr_id::TrId;
use super::voltage_model::VoltageModel;
use crate::params::ControlMode;

/// The float of a block of `N` instances of scalar `S`.
pub type Block<S, const N: usize> = Instance<Lanes<S, N>>;

/// What the instances of one block must share; instances with equal keys can be gathered.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct BlockKey(Vec<u64>);

/// The key of a scalar instance, or `None` when it cannot run in a block (replay mode, which reads
/// its own voltage table).
pub fn block_key<S: Real<Mask = bool, Word = u32>>(x: &Instance<S>) -> Option<BlockKey> {
    if x.mode == ControlMode::Replay || !x.replay.is_empty() || x.done {
        return None;
    }
    let m = &x.metrics;
    let mut k = vec![
        x.n_steps as u64,
        x.k as u64,
        x.t_s_s.to_bits(),
        x.substeps as u64,
        x.mode as u64,
        x.field_angle as u64,
        x.plant.fixed_speed as u64,
        x.vm.integrator.kind as u64,
        x.vm.comp.kind as u64,
        x.vm.comp.squared as u64,
        x.startup.kind as u64,
        x.startup.hold_start as u64,
        x.start.active as u64,
        x.start.brake as u64,
        x.start.t0_step as u64,
        x.metrics.replay as u64,
        x.ripple_level_rad_s.to_bits(),
        x.rated_speed_rad_s.to_bits(),
        m.open_mid as u64,
        x.startup.handover_step_min as u64,
        x.startup.if_delay_steps as u64,
        x.ctl.if_start as u64,
        x.mras.normalise as u64,
        x.trid.method as u64,
        x.trid.start_step as u64,
        x.trid.corr.stages as u64,
        x.trid.corr.axis_voltage as u64,
        x.inj_phase_inc as u64,
        m.n_windows as u64,
        m.win_open as u64,
        m.open_start as u64,
        m.open_end as u64,
        m.open_n as u64,
        m.startup_step as u64,
        m.n_after as u64,
    ];
    k.extend(m.win_start.iter().chain(&m.win_end).chain(&m.win_n).map(|&w| w as u64));
    for p in [&x.speed_ref, &x.load] {
        k.push(p.count as u64);
        k.extend(p.start_step.iter().chain(&p.ramp_steps).map(|&w| w as u64));
    }
    Some(BlockKey(k))
}

/// The instances of one block, lane by lane (spare lanes repeat the last instance).
struct Gather<'a, X, const N: usize>(Vec<&'a X>);

impl<'a, X, const N: usize> Gather<'a, X, N> {
    fn at(&self, i: usize) -> &'a X {
        self.0[i.min(self.0.len() - 1)]
    }
    /// A float field, lane by lane.
    fn f<S: Real<Mask = bool, Word = u32>>(&self, g: impl Fn(&X) -> S) -> Lanes<S, N> {
        Lanes(std::array::from_fn(|i| g(self.at(i))))
    }
    fn v<S: Real<Mask = bool, Word = u32>>(&self, g: impl Fn(&X) -> Vec2<S>) -> Vec2<Lanes<S, N>> {
        Vec2::new(self.f(|x| g(x).a), self.f(|x| g(x).b))
    }
    fn arr<S: Real<Mask = bool, Word = u32>, const M: usize>(&self, g: impl Fn(&X) -> [S; M]) -> [Lanes<S, N>; M] {
        std::array::from_fn(|j| self.f(|x| g(x)[j]))
    }
    fn word(&self, g: impl Fn(&X) -> u32) -> [u32; N] {
        std::array::from_fn(|i| g(self.at(i)))
    }
    fn mask(&self, g: impl Fn(&X) -> bool) -> LaneMask<N> {
        LaneMask(std::array::from_fn(|i| g(self.at(i))))
    }
    /// A field every instance of the block shares (checked).
    fn same<U: PartialEq + std::fmt::Debug>(&self, g: impl Fn(&X) -> U) -> U {
        let u = g(self.0[0]);
        for x in &self.0[1..] {
            assert_eq!(g(x), u, "instances of different block keys gathered into one block");
        }
        u
    }
    fn sub<Y>(&self, g: impl Fn(&'a X) -> &'a Y) -> Gather<'a, Y, N> {
        Gather(self.0.iter().map(|&x| g(x)).collect())
    }
}

fn plant<S: Real<Mask = bool, Word = u32>, const N: usize>(g: Gather<PlantParams<S>, N>) -> PlantParams<Lanes<S, N>> {
    PlantParams {
        r_s_ohm: g.f(|p| p.r_s_ohm),
        l_m_h: g.f(|p| p.l_m_h),
        l_r_h: g.f(|p| p.l_r_h),
        l_m_over_l_r: g.f(|p| p.l_m_over_l_r),
        sigma_l_s_h: g.f(|p| p.sigma_l_s_h),
        pole_pairs: g.f(|p| p.pole_pairs),
        b_nms: g.f(|p| p.b_nms),
        inv_t_r: g.f(|p| p.inv_t_r),
        l_m_over_t_r: g.f(|p| p.l_m_over_t_r),
        inv_sigma_l_s: g.f(|p| p.inv_sigma_l_s),
        inv_j: g.f(|p| p.inv_j),
        torque_gain: g.f(|p| p.torque_gain),
        fixed_speed: g.same(|p| p.fixed_speed),
    }
}

fn state<S: Real<Mask = bool, Word = u32>, const N: usize>(g: Gather<PlantState<S>, N>) -> PlantState<Lanes<S, N>> {
    PlantState { i_s: g.v(|x| x.i_s), psi_r: g.v(|x| x.psi_r), w_m: g.f(|x| x.w_m) }
}

fn sensors<S: Real<Mask = bool, Word = u32>, const N: usize>(g: Gather<Sensors<S>, N>) -> Sensors<Lanes<S, N>> {
    Sensors {
        u_gain: g.f(|s| s.u_gain),
        u_offset_v: g.v(|s| s.u_offset_v),
        u_noise_std_v: g.f(|s| s.u_noise_std_v),
        i_gain: g.f(|s| s.i_gain),
        i_offset_a: g.v(|s| s.i_offset_a),
        i_noise_std_a: g.f(|s| s.i_noise_std_a),
        seed: g.word(|s| s.seed),
        instance_id: g.word(|s| s.instance_id),
    }
}

fn neuron<S: Real<Mask = bool, Word = u32>, const N: usize>(g: Gather<Neuron<S>, N>) -> Neuron<Lanes<S, N>> {
    Neuron { y: g.v(|n| n.y), rate: g.f(|n| n.rate) }
}

fn voltage_model<S: Real<Mask = bool, Word = u32>, const N: usize>(
    g: Gather<VoltageModel<S>, N>,
) -> VoltageModel<Lanes<S, N>> {
    let it = g.sub(|v| &v.integrator);
    VoltageModel {
        r_s_ohm: g.f(|v| v.r_s_ohm),
        sigma_l_s_h: g.f(|v| v.sigma_l_s_h),
        l_r_over_l_m: g.f(|v| v.l_r_over_l_m),
        integrator: Integrator {
            kind: it.same(|i| i.kind),
            x: it.v(|i| i.x),
            lpf_decay: it.f(|i| i.lpf_decay),
            lpf_gain: it.f(|i| i.lpf_gain),
            n1: neuron(it.sub(|i| &i.n1)),
            n2: neuron(it.sub(|i| &i.n2)),
            t_s: it.f(|i| i.t_s),
        },
        comp: compensation(g.sub(|v| &v.comp)),
        psi_s: g.v(|v| v.psi_s),
        psi_r: g.v(|v| v.psi_r),
    }
}

fn compensation<S: Real<Mask = bool, Word = u32>, const N: usize>(
    g: Gather<Compensation<S>, N>,
) -> Compensation<Lanes<S, N>> {
    Compensation {
        kind: g.same(|c| c.kind),
        squared: g.same(|c| c.squared),
        re: g.f(|c| c.re),
        im: g.f(|c| c.im),
        w_c: g.f(|c| c.w_c),
        w_fade: g.f(|c| c.w_fade),
        inv_fade_width: g.f(|c| c.inv_fade_width),
        half_t_s: g.f(|c| c.half_t_s),
        h_floor: g.f(|c| c.h_floor),
        l_m_h: g.f(|c| c.l_m_h),
        psi_floor2: g.f(|c| c.psi_floor2),
    }
}

fn startup<S: Real<Mask = bool, Word = u32>, const N: usize>(g: Gather<StartupAid<S>, N>) -> StartupAid<Lanes<S, N>> {
    StartupAid {
        kind: g.same(|a| a.kind),
        handover_step_min: g.same(|a| a.handover_step_min),
        handover_min_w_e: g.f(|a| a.handover_min_w_e),
        if_i_t_a: g.f(|a| a.if_i_t_a),
        if_ramp_per_step: g.f(|a| a.if_ramp_per_step),
        if_release_w_e: g.f(|a| a.if_release_w_e),
        if_delay_steps: g.same(|a| a.if_delay_steps),
        hold_start: g.same(|a| a.hold_start),
        valid_w_e: g.f(|a| a.valid_w_e),
        agree_frac: g.f(|a| a.agree_frac),
        agree_floor_rad_s: g.f(|a| a.agree_floor_rad_s),
        agree_steps: g.f(|a| a.agree_steps),
        timeout_step: g.word(|a| a.timeout_step),
        handover_step: g.word(|a| a.handover_step),
        release_step: g.word(|a| a.release_step),
        check_step: g.word(|a| a.check_step),
        agree_n: g.f(|a| a.agree_n),
        if_w_e: g.f(|a| a.if_w_e),
        if_angle: g.f(|a| a.if_angle),
    }
}

fn start_sequence<S: Real<Mask = bool, Word = u32>, const N: usize>(
    g: Gather<StartSequence<S>, N>,
) -> StartSequence<Lanes<S, N>> {
    StartSequence {
        active: g.same(|s| s.active),
        brake: g.same(|s| s.brake),
        t0_step: g.same(|s| s.t0_step),
        premag_step: g.word(|s| s.premag_step),
        ramp_per_step: g.f(|s| s.ramp_per_step),
        ramp_w: g.f(|s| s.ramp_w),
    }
}

fn current_model<S: Real<Mask = bool, Word = u32>, const N: usize>(
    g: Gather<CurrentModel<S>, N>,
) -> CurrentModel<Lanes<S, N>> {
    CurrentModel { l_m_h: g.f(|c| c.l_m_h), psi_r: g.v(|c| c.psi_r) }
}

fn speed_mras<S: Real<Mask = bool, Word = u32>, const N: usize>(g: Gather<SpeedMras<S>, N>) -> SpeedMras<Lanes<S, N>> {
    SpeedMras {
        kp: g.f(|m| m.kp),
        ki: g.f(|m| m.ki),
        normalise: g.same(|m| m.normalise),
        integral: g.f(|m| m.integral),
        w_e_hat: g.f(|m| m.w_e_hat),
        e1: g.f(|m| m.e1),
    }
}

fn tr_id<S: Real<Mask = bool, Word = u32>, const N: usize>(g: Gather<TrId<S>, N>) -> TrId<Lanes<S, N>> {
    TrId {
        method: g.same(|t| t.method),
        kp: g.f(|t| t.kp),
        ki: g.f(|t| t.ki),
        l_m_h: g.f(|t| t.l_m_h),
        t_r_hat0_s: g.f(|t| t.t_r_hat0_s),
        t_r_min_s: g.f(|t| t.t_r_min_s),
        t_r_max_s: g.f(|t| t.t_r_max_s),
        freeze_flux_wb: g.f(|t| t.freeze_flux_wb),
        start_step: g.same(|t| t.start_step),
        literal_amp_wb: g.f(|t| t.literal_amp_wb),
        integral: g.f(|t| t.integral),
        t_r_hat_s: g.f(|t| t.t_r_hat_s),
        psi_mag_hat_wb: g.f(|t| t.psi_mag_hat_wb),
        corr: correlation(g.sub(|t| &t.corr)),
    }
}

fn correlation<S: Real<Mask = bool, Word = u32>, const N: usize>(
    g: Gather<Correlation<S>, N>,
) -> Correlation<Lanes<S, N>> {
    let path = |h: &Gather<MatchedPath<S>, N>| MatchedPath { y: [h.v(|p| p.y[0]), h.v(|p| p.y[1])] };
    let bp = |h: &Gather<BandPass<S>, N>| BandPass { ic1: h.f(|b| b.ic1), ic2: h.f(|b| b.ic2) };
    Correlation {
        inv_tau: g.f(|c| c.inv_tau),
        stages: g.same(|c| c.stages),
        rate: g.f(|c| c.rate),
        gain: g.f(|c| c.gain),
        axis_voltage: g.same(|c| c.axis_voltage),
        bp: g.arr(|c| c.bp),
        m_rate: g.f(|c| c.m_rate),
        w_inj: g.f(|c| c.w_inj),
        gate_num: g.f(|c| c.gate_num),
        gate_w_rad_s: g.f(|c| c.gate_w_rad_s),
        hold_s: g.f(|c| c.hold_s),
        hold_left_s: g.f(|c| c.hold_left_s),
        p: g.f(|c| c.p),
        s: g.f(|c| c.s),
        flux_path: path(&g.sub(|c| &c.flux_path)),
        sens_path: path(&g.sub(|c| &c.sens_path)),
        e_bp: bp(&g.sub(|c| &c.e_bp)),
        g_bp: bp(&g.sub(|c| &c.g_bp)),
        m: g.f(|c| c.m),
    }
}

fn pi<S: Real<Mask = bool, Word = u32>, const N: usize>(g: Gather<Pi<S>, N>) -> Pi<Lanes<S, N>> {
    Pi { kp: g.f(|p| p.kp), ki: g.f(|p| p.ki), integral: g.f(|p| p.integral), limit: g.f(|p| p.limit) }
}

fn controller<S: Real<Mask = bool, Word = u32>, const N: usize>(
    g: Gather<Controller<S>, N>,
) -> Controller<Lanes<S, N>> {
    Controller {
        mode: g.same(|c| c.mode),
        if_start: g.same(|c| c.if_start),
        speed_pi: pi(g.sub(|c| &c.speed_pi)),
        m_pi: pi(g.sub(|c| &c.m_pi)),
        t_pi: pi(g.sub(|c| &c.t_pi)),
        i_m_ref_a: g.f(|c| c.i_m_ref_a),
        inj_amp_a: g.f(|c| c.inj_amp_a),
        psi_ref_wb: g.f(|c| c.psi_ref_wb),
        flux_ready_wb: g.f(|c| c.flux_ready_wb),
        sigma_l_s_h: g.f(|c| c.sigma_l_s_h),
        l_m_h: g.f(|c| c.l_m_h),
        l_m_over_l_r: g.f(|c| c.l_m_over_l_r),
        pole_pairs: g.f(|c| c.pole_pairs),
        u_max_v: g.f(|c| c.u_max_v),
        vhz_v_per_hz: g.f(|c| c.vhz_v_per_hz),
        vhz_boost_v: g.f(|c| c.vhz_boost_v),
        vhz_angle: g.f(|c| c.vhz_angle),
        i_m_ref_last: g.f(|c| c.i_m_ref_last),
        i_t_ref_last: g.f(|c| c.i_t_ref_last),
        field: g.v(|c| c.field),
    }
}

fn profile<S: Real<Mask = bool, Word = u32>, const N: usize>(g: Gather<Profile<S>, N>) -> Profile<Lanes<S, N>> {
    Profile {
        initial: g.f(|p| p.initial),
        count: g.same(|p| p.count),
        start_step: g.same(|p| p.start_step),
        ramp_steps: g.same(|p| p.ramp_steps),
        from_value: g.arr(|p| p.from_value),
        to_value: g.arr(|p| p.to_value),
    }
}

fn metrics<S: Real<Mask = bool, Word = u32>, const N: usize>(g: Gather<MetricAcc<S>, N>) -> MetricAcc<Lanes<S, N>> {
    MetricAcc {
        n_windows: g.same(|m| m.n_windows),
        win_start: g.same(|m| m.win_start),
        win_end: g.same(|m| m.win_end),
        win_speed_err: g.arr(|m| m.win_speed_err),
        win_est_err: g.arr(|m| m.win_est_err),
        win_ref_abs: g.arr(|m| m.win_ref_abs),
        win_flux_err: g.arr(|m| m.win_flux_err),
        win_n: g.same(|m| m.win_n),
        win_err_sum: g.arr(|m| m.win_err_sum),
        win_r_min: g.arr(|m| m.win_r_min),
        win_r_max: g.arr(|m| m.win_r_max),
        last_est_max_early: g.f(|m| m.last_est_max_early),
        last_est_max_late: g.f(|m| m.last_est_max_late),
        last_w_sum: g.f(|m| m.last_w_sum),
        last_ref_sum: g.f(|m| m.last_ref_sum),
        last_cross_n: g.f(|m| m.last_cross_n),
        last_cross_first: g.f(|m| m.last_cross_first),
        last_cross_last: g.f(|m| m.last_cross_last),
        win_open: g.same(|m| m.win_open),
        open_start: g.same(|m| m.open_start),
        open_end: g.same(|m| m.open_end),
        open_speed_err: g.f(|m| m.open_speed_err),
        open_est_err: g.f(|m| m.open_est_err),
        open_ref_abs: g.f(|m| m.open_ref_abs),
        open_flux_err: g.f(|m| m.open_flux_err),
        open_n: g.same(|m| m.open_n),
        open_mid: g.same(|m| m.open_mid),
        open_err_sum: g.f(|m| m.open_err_sum),
        open_r_min: g.f(|m| m.open_r_min),
        open_r_max: g.f(|m| m.open_r_max),
        open_est_max_early: g.f(|m| m.open_est_max_early),
        open_est_max_late: g.f(|m| m.open_est_max_late),
        open_w_sum: g.f(|m| m.open_w_sum),
        open_ref_sum: g.f(|m| m.open_ref_sum),
        open_cross_n: g.f(|m| m.open_cross_n),
        open_cross_first: g.f(|m| m.open_cross_first),
        open_cross_last: g.f(|m| m.open_cross_last),
        replay: g.same(|m| m.replay),
        hp_lp: g.f(|m| m.hp_lp),
        hp_rate: g.f(|m| m.hp_rate),
        schmitt: g.f(|m| m.schmitt),
        hysteresis: g.f(|m| m.hysteresis),
        tr_active_n: g.f(|m| m.tr_active_n),
        startup_step: g.same(|m| m.startup_step),
        n_after: g.same(|m| m.n_after),
        speed_err_sq: g.f(|m| m.speed_err_sq),
        est_err_sq: g.f(|m| m.est_err_sq),
        flux_err_sq: g.f(|m| m.flux_err_sq),
        speed_err_max: g.f(|m| m.speed_err_max),
        est_err_max: g.f(|m| m.est_err_max),
        bound_speed: g.f(|m| m.bound_speed),
        bound_flux: g.f(|m| m.bound_flux),
        bound_current: g.f(|m| m.bound_current),
        inv_bound_speed: g.f(|m| m.inv_bound_speed),
        inv_bound_flux: g.f(|m| m.inv_bound_flux),
        inv_bound_current: g.f(|m| m.inv_bound_current),
        peak_ratio: g.f(|m| m.peak_ratio),
        i_trip: g.f(|m| m.i_trip),
        psi_max: g.f(|m| m.psi_max),
        ref_floor: g.f(|m| m.ref_floor),
        alive: g.mask(|m| m.alive),
        diverged: g.word(|m| m.diverged),
        diverged_step: g.word(|m| m.diverged_step),
        t_r_hat_at_stop: g.f(|m| m.t_r_hat_at_stop),
    }
}

/// Gathers 1 ..= N scalar instances of equal [`block_key`] into one block.
pub fn gather<S: Real<Mask = bool, Word = u32>, const N: usize>(xs: &[&Instance<S>]) -> Block<S, N> {
    assert!(!xs.is_empty() && xs.len() <= N, "a block holds 1 ..= {N} instances");
    assert!(xs.iter().all(|x| block_key(x).is_some()), "replay-mode instances cannot run in a block");
    let g: Gather<Instance<S>, N> = Gather(xs.to_vec());
    Instance {
        n_steps: g.same(|x| x.n_steps),
        k: g.same(|x| x.k),
        t_s: g.f(|x| x.t_s),
        t_s_s: f64::from_bits(g.same(|x| x.t_s_s.to_bits())),
        h_plant: g.f(|x| x.h_plant),
        substeps: g.same(|x| x.substeps),
        mode: g.same(|x| x.mode),
        field_angle: g.same(|x| x.field_angle),
        plant: plant(g.sub(|x| &x.plant)),
        x: state(g.sub(|x| &x.x)),
        x_sample: state(g.sub(|x| &x.x_sample)),
        sensors: sensors(g.sub(|x| &x.sensors)),
        vm: voltage_model(g.sub(|x| &x.vm)),
        cm: current_model(g.sub(|x| &x.cm)),
        cm_ctl: current_model(g.sub(|x| &x.cm_ctl)),
        mras: speed_mras(g.sub(|x| &x.mras)),
        trid: tr_id(g.sub(|x| &x.trid)),
        ctl: controller(g.sub(|x| &x.ctl)),
        start: start_sequence(g.sub(|x| &x.start)),
        startup: startup(g.sub(|x| &x.startup)),
        speed_ref: profile(g.sub(|x| &x.speed_ref)),
        load: profile(g.sub(|x| &x.load)),
        metrics: metrics(g.sub(|x| &x.metrics)),
        inj_phase_inc: g.same(|x| x.inj_phase_inc),
        t_r_hat0_s: g.f(|x| x.t_r_hat0_s),
        // per lane in the callers' configurations; the block keeps lane 0's for its snapshot
        t_r_actual_s: xs[0].t_r_actual_s,
        ripple_level_rad_s: f64::from_bits(g.same(|x| x.ripple_level_rad_s.to_bits())),
        rated_speed_rad_s: f64::from_bits(g.same(|x| x.rated_speed_rad_s.to_bits())),
        u_applied: g.v(|x| x.u_applied),
        u_meas_prev: g.v(|x| x.u_meas_prev),
        i_meas_prev: g.v(|x| x.i_meas_prev),
        i_meas: g.v(|x| x.i_meas),
        t_load_nm: g.f(|x| x.t_load_nm),
        w_ref: g.f(|x| x.w_ref),
        replay: Vec::new(),
        replay_idx: 0,
        done: false,
    }
}
