//! Placeholder until the plant benchmark lands.
fn main() {}
