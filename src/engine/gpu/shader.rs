//! The WGSL source: the prelude generated from `layout.rs` (shared structs, constants,
//! `load_state`/`store_state`) and `variant.rs` (the overrides and their accessors), then the twin files of `src/model/`, concatenated
//! (WGSL has no includes; module-scope declarations may come in any order).

/// (file name, source) of every shader file: `shaders/*.wgsl`, listed by build.rs (the bindings
/// first, the entry point last, the twins between in name order).
pub const SHADER_FILES: &[(&str, &str)] = include!(concat!(env!("OUT_DIR"), "/shader_files.rs"));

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
