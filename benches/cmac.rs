//! Placeholder until the cmac benchmark lands.
fn main() {}
