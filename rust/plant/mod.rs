//! Robot plants.
