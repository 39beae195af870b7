//! Links the system's OpenBLAS under `--features openblas`: ndarray's products then call its
//! CBLAS functions (declared by `cblas-sys`, which links nothing itself). The default build
//! links no system library and this script does nothing.

fn main() {
    println!("cargo::rerun-if-changed=build.rs");
    #[cfg(feature = "openblas")]
    link_openblas();
}

#[cfg(feature = "openblas")]
fn link_openblas() {
    // pkg-config prints the search path and `-lopenblas`; its error says which package is
    // missing, which is the message a user without libopenblas-dev needs to see.
    if let Err(error) = pkg_config::Config::new().probe("openblas") {
        panic!(
            "--features openblas needs the system's OpenBLAS (Debian: libopenblas-dev): {error}"
        );
    }
}
