//! Typed access to every numeric parameter by its path: what a study sets on each instance, without a
//! TOML tree per instance, and what validation reads. One table, [`NUM_FIELDS`]; a test checks that it
//! holds exactly the catalogue's numeric paths and that each reads the field the TOML form names.

use super::config::Config;

/// Reads and writes one numeric field of a [`Config`] (an integer field takes a whole value; callers
/// check it is whole).
#[derive(Clone, Copy, Debug)]
pub struct NumField {
    pub get: fn(&Config) -> f64,
    pub set: fn(&mut Config, f64),
}

macro_rules! field {
    (F64 $($f:ident).+) => {
        NumField { get: |c: &Config| c.$($f).+, set: |c: &mut Config, x: f64| c.$($f).+ = x }
    };
    (U32 $($f:ident).+) => {
        NumField { get: |c: &Config| c.$($f).+ as f64, set: |c: &mut Config, x: f64| c.$($f).+ = x as u32 }
    };
}

macro_rules! num_fields {
    ($($path:literal => $ty:ident $($f:ident).+,)*) => {
        /// (path, field) of every numeric parameter, in the catalogue's order.
        pub const NUM_FIELDS: &[(&str, NumField)] = &[$(($path, field!($ty $($f).+)),)*];
    };
}

num_fields! {
    "machine.r_s_ohm" => F64 machine.r_s_ohm,
    "machine.r_r_ohm" => F64 machine.r_r_ohm,
    "machine.l_s_h" => F64 machine.l_s_h,
    "machine.l_r_h" => F64 machine.l_r_h,
    "machine.l_m_h" => F64 machine.l_m_h,
    "machine.pole_pairs" => F64 machine.pole_pairs,
    "machine.j_kgm2" => F64 machine.j_kgm2,
    "machine.b_nms" => F64 machine.b_nms,
    "machine.rated_speed_rad_s" => F64 machine.rated_speed_rad_s,
    "machine.rated_torque_nm" => F64 machine.rated_torque_nm,
    "machine.rotor_temp_c" => F64 machine.rotor_temp_c,
    "machine.rotor_alpha_per_k" => F64 machine.rotor_alpha_per_k,
    "machine.sat_beta_per_wb" => F64 machine.sat_beta_per_wb,
    "machine.sat_exponent" => U32 machine.sat_exponent,
    "machine.sat_ref_flux_wb" => F64 machine.sat_ref_flux_wb,
    "nominal.r_s_ohm" => F64 nominal.r_s_ohm,
    "nominal.l_s_h" => F64 nominal.l_s_h,
    "nominal.l_r_h" => F64 nominal.l_r_h,
    "nominal.l_m_h" => F64 nominal.l_m_h,
    "nominal.t_r_hat0_s" => F64 nominal.t_r_hat0_s,
    "nominal.j_kgm2" => F64 nominal.j_kgm2,
    "nominal.rotor_temp_c" => F64 nominal.rotor_temp_c,
    "nominal.sat_beta_scale" => F64 nominal.sat_beta_scale,
    "inverter.u_dc_v" => F64 inverter.u_dc_v,
    "inverter.f_sw_hz" => F64 inverter.f_sw_hz,
    "inverter.dead_time_s" => F64 inverter.dead_time_s,
    "inverter.v_on_v" => F64 inverter.v_on_v,
    "inverter.r_on_ohm" => F64 inverter.r_on_ohm,
    "inverter.zero_band_a" => F64 inverter.zero_band_a,
    "inverter.comp_dead_time_s" => F64 inverter.comp_dead_time_s,
    "inverter.comp_v_on_v" => F64 inverter.comp_v_on_v,
    "inverter.comp_band_a" => F64 inverter.comp_band_a,
    "sim.t_end_s" => F64 sim.t_end_s,
    "sim.t_s_s" => F64 sim.t_s_s,
    "inverter.delay_samples" => U32 inverter.delay_samples,
    "sim.plant_substeps" => U32 sim.plant_substeps,
    "sim.seed" => U32 sim.seed,
    "sim.instance_id" => U32 sim.instance_id,
    "sensors.u_offset_alpha_v" => F64 sensors.u_offset_alpha_v,
    "sensors.u_offset_beta_v" => F64 sensors.u_offset_beta_v,
    "sensors.u_offset_a_v" => F64 sensors.u_offset_a_v,
    "sensors.u_offset_b_v" => F64 sensors.u_offset_b_v,
    "sensors.u_offset_c_v" => F64 sensors.u_offset_c_v,
    "sensors.u_gain_error" => F64 sensors.u_gain_error,
    "sensors.u_noise_std_v" => F64 sensors.u_noise_std_v,
    "sensors.i_offset_alpha_a" => F64 sensors.i_offset_alpha_a,
    "sensors.i_offset_beta_a" => F64 sensors.i_offset_beta_a,
    "sensors.i_gain_error" => F64 sensors.i_gain_error,
    "sensors.i_noise_std_a" => F64 sensors.i_noise_std_a,
    "sensors.i_offset_a_a" => F64 sensors.i_offset_a_a,
    "sensors.i_offset_b_a" => F64 sensors.i_offset_b_a,
    "sensors.i_offset_c_a" => F64 sensors.i_offset_c_a,
    "sensors.i_gain_a" => F64 sensors.i_gain_a,
    "sensors.i_gain_b" => F64 sensors.i_gain_b,
    "sensors.i_gain_c" => F64 sensors.i_gain_c,
    "controller.psi_r_ref_wb" => F64 controller.psi_r_ref_wb,
    "controller.current_bw_hz" => F64 controller.current_bw_hz,
    "controller.speed_bw_hz" => F64 controller.speed_bw_hz,
    "controller.i_t_max_a" => F64 controller.i_t_max_a,
    "controller.flux_ready_frac" => F64 controller.flux_ready_frac,
    "controller.vhz_v_per_hz" => F64 controller.vhz_v_per_hz,
    "controller.vhz_boost_v" => F64 controller.vhz_boost_v,
    "controller.handover_t_s" => F64 controller.handover_t_s,
    "controller.handover_min_w_e_rad_s" => F64 controller.handover_min_w_e_rad_s,
    "controller.if_i_t_a" => F64 controller.if_i_t_a,
    "controller.if_ramp_rad_s2" => F64 controller.if_ramp_rad_s2,
    "controller.if_release_w_e_rad_s" => F64 controller.if_release_w_e_rad_s,
    "controller.if_handover_delay_s" => F64 controller.if_handover_delay_s,
    "controller.premag_s" => F64 controller.premag_s,
    "controller.speed_ramp_rad_s2" => F64 controller.speed_ramp_rad_s2,
    "controller.handover_agree_pct" => F64 controller.handover_agree_pct,
    "controller.handover_agree_s" => F64 controller.handover_agree_s,
    "controller.handover_timeout_s" => F64 controller.handover_timeout_s,
    "protection.i_trip_a" => F64 protection.i_trip_a,
    "protection.psi_max_wb" => F64 protection.psi_max_wb,
    "observer.ro_gain_alpha" => F64 observer.ro_gain_alpha,
    "observer.ro_gain_speed" => F64 observer.ro_gain_speed,
    "observer.ro_speed_bw_hz" => F64 observer.ro_speed_bw_hz,
    "observer.fo_pole_ratio" => F64 observer.fo_pole_ratio,
    "observer.fo_gain_speed_rad_s" => F64 observer.fo_gain_speed_rad_s,
    "observer.fo_speed_bw_hz" => F64 observer.fo_speed_bw_hz,
    "observer.fo_speed_filter_hz" => F64 observer.fo_speed_filter_hz,
    "observer.lpf_corner_hz" => F64 observer.lpf_corner_hz,
    "observer.neuron_t1" => F64 observer.neuron_t1,
    "observer.neuron_corner_hz" => F64 observer.neuron_corner_hz,
    "observer.speed_pole_rad_s" => F64 observer.speed_pole_rad_s,
    "observer.speed_kp" => F64 observer.speed_kp,
    "observer.speed_ki" => F64 observer.speed_ki,
    "observer.comp_fade_w_rad_s" => F64 observer.comp_fade_w_rad_s,
    "trid.paper_kp" => F64 trid.paper_kp,
    "trid.paper_ki" => F64 trid.paper_ki,
    "trid.coupled_kp" => F64 trid.coupled_kp,
    "trid.coupled_ki" => F64 trid.coupled_ki,
    "trid.inj_amp_a" => F64 trid.inj_amp_a,
    "trid.inj_freq_hz" => F64 trid.inj_freq_hz,
    "trid.literal_amp_wb" => F64 trid.literal_amp_wb,
    "trid.freeze_flux_wb" => F64 trid.freeze_flux_wb,
    "trid.start_s" => F64 trid.start_s,
    "trid.t_r_min_s" => F64 trid.t_r_min_s,
    "trid.t_r_max_s" => F64 trid.t_r_max_s,
    "trid.corr_tau_s" => F64 trid.corr_tau_s,
    "trid.corr_gate_pct" => F64 trid.corr_gate_pct,
    "scenario.speed_initial_rad_s" => F64 scenario.speed_initial_rad_s,
    "scenario.load_initial_nm" => F64 scenario.load_initial_nm,
    "metrics.ss_window_s" => F64 metrics.ss_window_s,
    "metrics.startup_s" => F64 metrics.startup_s,
    "metrics.div_speed_factor" => F64 metrics.div_speed_factor,
    "metrics.div_flux_factor" => F64 metrics.div_flux_factor,
    "metrics.div_current_a" => F64 metrics.div_current_a,
    "metrics.ripple_pct" => F64 metrics.ripple_pct,
    "metrics.wrong_speed_pct" => F64 metrics.wrong_speed_pct,
    "metrics.flux_off_pct" => F64 metrics.flux_off_pct,
    "metrics.tr_moving_pct" => F64 metrics.tr_moving_pct,
}

/// The numeric field at `path`.
pub fn num_field(path: &str) -> Option<NumField> {
    NUM_FIELDS.iter().find(|(p, _)| *p == path).map(|(_, f)| *f)
}
