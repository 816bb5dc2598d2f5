//! The WGSL source: the prelude generated from `layout.rs` (shared structs, constants,
//! `load_state`/`store_state`) and `variant.rs` (the overrides and their accessors), then the twin files of `src/model/`, concatenated in dependency order
//! (WGSL has no includes; module-scope declarations may come in any order, so the order is for
//! readers).

/// (file name, source) of every shader file.
pub const SHADER_FILES: &[(&str, &str)] = &[
    ("layout.wgsl", include_str!("../../../shaders/layout.wgsl")),
    ("real.wgsl", include_str!("../../../shaders/real.wgsl")),
    ("machine.wgsl", include_str!("../../../shaders/machine.wgsl")),
    ("sensors.wgsl", include_str!("../../../shaders/sensors.wgsl")),
    ("integrator.wgsl", include_str!("../../../shaders/integrator.wgsl")),
    ("compensation.wgsl", include_str!("../../../shaders/compensation.wgsl")),
    ("voltage_model.wgsl", include_str!("../../../shaders/voltage_model.wgsl")),
    ("current_model.wgsl", include_str!("../../../shaders/current_model.wgsl")),
    ("speed_mras.wgsl", include_str!("../../../shaders/speed_mras.wgsl")),
    ("tr_id.wgsl", include_str!("../../../shaders/tr_id.wgsl")),
    ("tr_correlation.wgsl", include_str!("../../../shaders/tr_correlation.wgsl")),
    ("controller.wgsl", include_str!("../../../shaders/controller.wgsl")),
    ("startup.wgsl", include_str!("../../../shaders/startup.wgsl")),
    ("profile.wgsl", include_str!("../../../shaders/profile.wgsl")),
    ("metrics.wgsl", include_str!("../../../shaders/metrics.wgsl")),
    ("instance.wgsl", include_str!("../../../shaders/instance.wgsl")),
];

/// The whole module, one file after another. For shader development, `MRASWEEP_SHADER_DIR` names a
/// folder whose files replace the embedded ones at run time.
pub fn shader_source() -> String {
    let dir = std::env::var_os("MRASWEEP_SHADER_DIR").map(std::path::PathBuf::from);
    let mut s = format!(
        "// ---- generated prelude ----\n{}\n{}\n",
        super::layout::wgsl_prelude(),
        super::variant::wgsl_overrides()
    );
    for (name, src) in SHADER_FILES {
        s.push_str(&format!("// ---- {name} ----\n"));
        match dir.as_ref().and_then(|d| std::fs::read_to_string(d.join(name)).ok()) {
            Some(text) => s.push_str(&text),
            None => s.push_str(src),
        }
        s.push('\n');
    }
    s
}
