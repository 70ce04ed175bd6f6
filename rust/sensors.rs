//! Sensors and actuators.
