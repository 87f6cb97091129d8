//! `dlsm-petsc`: see README.md, or run with `-help`.

fn main() {
    let code = dlsm_petsc::driver::main_with_args(std::env::args().collect());
    std::process::exit(code);
}
