// The bindings of the structs shared with the host. The structs themselves (Params, State, Profile,
// ReplayRow, Dispatch), every constant and load_state/store_state are generated from
// src/engine/gpu/layout.rs and come before this file (engine::gpu::shader::shader_source).

@group(0) @binding(0) var<storage, read> params: array<Params>;
@group(0) @binding(1) var<storage, read_write> states: array<State>;
@group(0) @binding(2) var<storage, read_write> trace: array<f32>;
@group(0) @binding(3) var<storage, read> replay: array<ReplayRow>;
@group(0) @binding(4) var<uniform> D: Dispatch;
