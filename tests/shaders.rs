//! The WGSL twin without a GPU: every shader parses and validates with naga, and each shared struct's
//! size and field offsets equal its Rust mirror's.

use mrasweep::engine::gpu::layout::{GpuDispatch, GpuParams, GpuProfile, GpuReplayRow, GpuState};
use mrasweep::engine::gpu::shader::shader_source;

fn module() -> naga::Module {
    naga::front::wgsl::parse_str(&shader_source())
        .unwrap_or_else(|e| panic!("WGSL parse error:\n{}", e.emit_to_string(&shader_source())))
}

#[test]
fn shaders_parse_and_validate() {
    let m = module();
    let mut v = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::empty());
    if let Err(e) = v.validate(&m) {
        panic!("WGSL validation error:\n{}", e.emit_to_string(&shader_source()));
    }
    assert!(m.entry_points.iter().any(|e| e.name == "run_chunk"));
}

fn check(name: &str, rust_fields: &[(&str, usize)], rust_size: usize) {
    let m = module();
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(m.to_ctx()).unwrap();
    let (handle, ty) = m
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("struct {name} not in WGSL"));
    let naga::TypeInner::Struct { members, span } = &ty.inner else { panic!("{name} is not a struct") };
    let wgsl: Vec<(String, usize)> =
        members.iter().map(|mb| (mb.name.clone().unwrap_or_default(), mb.offset as usize)).collect();
    let rust: Vec<(String, usize)> = rust_fields.iter().map(|(n, o)| (n.to_string(), *o)).collect();
    assert_eq!(wgsl, rust, "{name}: WGSL (name, offset) vs Rust");
    assert_eq!(*span as usize, rust_size, "{name}: size");
    assert_eq!(layouter[handle].size as usize, rust_size, "{name}: layouter size");
}

#[test]
fn shared_structs_match_their_rust_mirrors() {
    check("Params", GpuParams::FIELDS, std::mem::size_of::<GpuParams>());
    check("State", GpuState::FIELDS, std::mem::size_of::<GpuState>());
    check("Profile", GpuProfile::FIELDS, std::mem::size_of::<GpuProfile>());
    check("ReplayRow", GpuReplayRow::FIELDS, std::mem::size_of::<GpuReplayRow>());
    check("Dispatch", GpuDispatch::FIELDS, std::mem::size_of::<GpuDispatch>());
}
