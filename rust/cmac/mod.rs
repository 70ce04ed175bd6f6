//! Hashed CMAC (section 4.4).
