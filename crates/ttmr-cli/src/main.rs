//! The `ttmr` command line.
fn main() {
    println!("ttmr {}", env!("CARGO_PKG_VERSION"));
}
