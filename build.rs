// Records the git revision the binary was built from (for manifests); "unknown" outside a checkout.
// Lists the shader files (shaders/*.wgsl) for `engine::gpu::shader`, so that a new twin file is
// embedded without being named anywhere else; likewise the shipped studies (studies/*.toml), so that
// `mrasweep run NAME` finds each of them in an installed binary.
fn main() {
    shader_files();
    study_files();
    let rev = std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    if let Some(r) = rev {
        println!("cargo:rustc-env=MRASWEEP_GIT_REVISION={r}");
    }
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/refs");
}

/// `$OUT_DIR/shader_files.rs`: `[(file name, include_str!(its path)), ...]`, `layout.wgsl` (the
/// bindings) first, `instance.wgsl` (the entry point) last, the twins between in name order.
fn shader_files() {
    let rank = |n: &str| match n {
        "layout.wgsl" => 0,
        "instance.wgsl" => 2,
        _ => 1,
    };
    embed(
        "shaders",
        ".wgsl",
        |n| n.to_string(),
        &|a: &String, b: &String| (rank(a), a).cmp(&(rank(b), b)),
        "shader_files.rs",
    );
}

/// `$OUT_DIR/<out>`: `[(key(file name), include_str!(its path)), ...]` of the files `<dir>/*<ext>`,
/// in `order`.
fn embed(
    dir: &str,
    ext: &str,
    key: impl Fn(&str) -> String,
    order: &dyn Fn(&String, &String) -> std::cmp::Ordering,
    out_name: &str,
) {
    // (the run-time variable: a build script compiled in another checkout, e.g. a copied target/,
    // must still read this one)
    let dir = std::path::Path::new(&std::env::var("CARGO_MANIFEST_DIR").expect("CARGO_MANIFEST_DIR")).join(dir);
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .expect("the embedded folder")
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_file())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(ext))
        .collect();
    names.sort_by(order);
    let mut out = String::from("&[\n");
    for n in &names {
        println!("cargo:rerun-if-changed={}", dir.join(n).display());
        out += &format!("    ({:?}, include_str!({:?})),\n", key(n), dir.join(n).display().to_string());
    }
    out += "]\n";
    let path = std::path::Path::new(&std::env::var("OUT_DIR").expect("OUT_DIR")).join(out_name);
    std::fs::write(path, out).expect("writing the embedded files' list");
}

/// `$OUT_DIR/study_files.rs`: `[(study name, include_str!(its path)), ...]` of studies/*.toml in name
/// order, the name being the file's stem.
fn study_files() {
    embed(
        "studies",
        ".toml",
        |n| n.trim_end_matches(".toml").to_string(),
        &|a: &String, b: &String| a.cmp(b),
        "study_files.rs",
    );
}
