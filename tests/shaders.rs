//! The WGSL twin without a GPU: every shader parses and validates with naga, and each shared struct's
//! size and field offsets equal its Rust mirror's.

use mrasweep::engine::gpu::layout::structs;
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
    let all = structs();
    for name in ["Params", "State", "Profile", "ReplayRow", "Dispatch", "CorrParams", "NeuronState"] {
        assert!(all.iter().any(|st| st.name == name), "{name} is not in layout::structs()");
    }
    for st in &all {
        check(st.name, st.fields, st.size);
    }
}

/// Every constant the shader uses comes from Rust (the generated prelude): no shader file declares
/// one of its own, so a code or limit cannot differ between the two sides.
#[test]
fn no_shader_file_declares_a_constant_or_shared_struct_of_its_own() {
    use mrasweep::engine::gpu::shader::SHADER_FILES;
    for (name, src) in SHADER_FILES {
        for (n, line) in src.lines().enumerate() {
            let t = line.trim_start();
            assert!(
                !t.starts_with("override "),
                "{name}:{}: `{line}`: overrides are generated from Rust (variant.rs)",
                n + 1
            );
            assert!(
                !t.starts_with("const "),
                "{name}:{}: `{line}`: constants are generated from Rust (layout.rs)",
                n + 1
            );
            for shared in ["Params", "State", "Profile", "ReplayRow", "Dispatch"] {
                assert!(!t.starts_with(&format!("struct {shared} ")), "{name}:{}: {shared} is generated", n + 1);
            }
        }
    }
}

/// The pipeline-overridable constants the shader declares are exactly those the host sets
/// (`Variant::constants`): one the host forgot would silently stay DYNAMIC.
#[test]
fn every_override_is_set_by_the_host_and_every_host_constant_exists() {
    use mrasweep::engine::gpu::variant::Variant;
    let m = module();
    let mut wgsl: Vec<String> = m.overrides.iter().filter_map(|(_, o)| o.name.clone()).collect();
    let mut host: Vec<String> = Variant::generic(false).constants().iter().map(|c| c.0.to_string()).collect();
    wgsl.sort();
    host.sort();
    assert_eq!(wgsl, host);
}

/// The working state `Live` and `load_state`/`store_state` are generated from `State`'s declaration:
/// every leaf of `Live` (scalars, arrays, the x and y of each vec2, recursively through structs) is
/// a leaf of `State` (an αβ pair's `[0]` and `[1]`), and the generated load and store copy each leaf
/// exactly once, so a state field the shader keeps but does not save (or the reverse) fails here.
#[test]
fn every_leaf_of_the_working_state_is_saved_between_dispatches() {
    let m = module();
    fn leaves(m: &naga::Module, ty: naga::Handle<naga::Type>, path: String, out: &mut Vec<String>) {
        match &m.types[ty].inner {
            naga::TypeInner::Struct { members, .. } => {
                for mb in members {
                    let name = mb.name.clone().unwrap_or_default();
                    let p = if path.is_empty() { name } else { format!("{path}.{name}") };
                    leaves(m, mb.ty, p, out);
                }
            }
            naga::TypeInner::Vector { size, .. } => {
                for c in ["x", "y", "z", "w"].iter().take(*size as usize) {
                    out.push(format!("{path}.{c}"));
                }
            }
            // an αβ pair in storage: array<f32, 2>
            naga::TypeInner::Array { size: naga::ArraySize::Constant(n), .. } if n.get() == 2 => {
                out.push(format!("{path}.x"));
                out.push(format!("{path}.y"));
            }
            _ => out.push(path),
        }
    }
    let named = |name: &str| m.types.iter().find(|(_, t)| t.name.as_deref() == Some(name)).unwrap().0;
    let (mut live, mut stored) = (Vec::new(), Vec::new());
    leaves(&m, named("Live"), String::new(), &mut live);
    leaves(&m, named("State"), String::new(), &mut stored);
    live.sort();
    stored.sort();
    assert_eq!(live, stored, "Live's leaves vs State's");
    // each top-level field of State is loaded and stored (a nested one through its own fields)
    let src = shader_source();
    let body = |f: &str| {
        let a = src.find(&format!("fn {f}(")).unwrap();
        src[a..a + src[a..].find("\n}\n").unwrap()].to_string()
    };
    let (load, store) = (body("load_state"), body("store_state"));
    for leaf in &stored {
        let top = leaf.split('.').next().unwrap();
        assert!(load.contains(&format!("S.{top}")), "load_state does not load {top}");
        assert!(store.contains(&format!("s.{top}")), "store_state does not store {top}");
    }
}

/// The generated constants hold the Rust values (read back from the parsed module).
#[test]
fn generated_constants_hold_the_rust_values() {
    use mrasweep::engine::gpu::layout::{CODES, f32_constants, u32_constants};
    let m = module();
    let value = |name: &str| -> naga::Literal {
        let (_, c) =
            m.constants.iter().find(|(_, c)| c.name.as_deref() == Some(name)).unwrap_or_else(|| panic!("{name}"));
        match m.global_expressions[c.init] {
            naga::Expression::Literal(l) => l,
            ref e => panic!("{name}: {e:?}"),
        }
    };
    for (name, v) in CODES.iter().copied().chain(u32_constants()) {
        assert_eq!(value(name), naga::Literal::U32(v), "{name}");
    }
    for (name, v) in f32_constants() {
        assert_eq!(value(name), naga::Literal::F32(v as f32), "{name}");
    }
}

/// The trace columns by name and order: the shader writes [`TRACE`]'s columns in its order, and those
/// are `TraceRow`'s fields in `TraceRow`'s order (its serialised names), less the host's `t_s` and `t_r_s`;
/// a synthetic row reads back column by column into the field of the same name.
#[test]
fn trace_columns_match_trace_row_by_name_and_order() {
    use mrasweep::engine::gpu::layout::{TRACE, TRACE_COLS, trace_row};
    // the field order as serde (and trace.csv's header) has it
    let mut w = csv::Writer::from_writer(Vec::new());
    w.serialize(mrasweep::model::TraceRow::default()).unwrap();
    let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
    let fields: Vec<String> = text
        .lines()
        .next()
        .unwrap()
        .split(',')
        .filter(|k| !["t_s", "t_r_s", "t_scenario_s"].contains(k))
        .map(String::from)
        .collect();
    let names: Vec<String> = TRACE.iter().map(|t| t.0.to_string()).collect();
    assert_eq!(names, fields, "TRACE vs TraceRow's fields");
    assert_eq!(TRACE_COLS, TRACE.len());
    let cols: Vec<f32> = (0..TRACE_COLS).map(|i| i as f32 + 0.5).collect();
    let back = serde_json::to_value(trace_row(&cols, -1.0, 0.5, -2.0)).unwrap();
    for (i, name) in names.iter().enumerate() {
        assert_eq!(back[name].as_f64(), Some(i as f64 + 0.5), "{name} reads column {i}");
    }
    assert_eq!((back["t_s"].as_f64(), back["t_r_s"].as_f64()), (Some(-1.0), Some(-2.0)));
    assert_eq!(back["t_scenario_s"].as_f64(), Some(-1.5), "scenario time = t − t0");
}
