//! Weight-update laws.
