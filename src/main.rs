fn main() {
    quiet_mesa_runtime_dir();
    vec_train::memory::keep_freed_memory();
    std::process::exit(vec_train::cli::main());
}

/// Mesa's Vulkan drivers (lavapipe among them) print "error: XDG_RUNTIME_DIR is invalid or not set"
/// when it is missing, which reads like a vec-train error. Point it at a private folder first,
/// while the process is still single-threaded.
fn quiet_mesa_runtime_dir() {
    let valid = std::env::var_os("XDG_RUNTIME_DIR")
        .map(std::path::PathBuf::from)
        .is_some_and(|p| p.is_dir());
    if valid {
        return;
    }
    let dir = std::env::temp_dir().join(format!("vec-train-runtime-{}", whoami_uid()));
    if std::fs::create_dir_all(&dir).is_ok() {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
    }
}

/// The real user id, from /proc (no libc dependency); "0" if unknown.
fn whoami_uid() -> String {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Uid:"))
                .and_then(|l| l.split_whitespace().nth(1).map(str::to_string))
        })
        .unwrap_or_else(|| "0".into())
}
