//! slidefric-gpu: sliding friction of an elastic block (a lattice of spheres
//! joined by springs) pushed by a piston over a rough rigid base, after
//! Birkeli (2009). The physics is specified in MODEL.md; this crate builds the
//! system ([`model`]), steps it on the CPU reference ([`cpu`]) or the GPU,
//! measures friction ([`observe`]) and runs studies ([`study`]).

pub mod config;
pub mod cpu;
pub mod error;
pub mod fast;
pub mod gpu;
pub mod model;
pub mod observe;
pub mod output;
pub mod stepper;
pub mod study;

pub use config::{Config, Params};
pub use error::{Error, Result};
pub use model::System;
pub use stepper::Stepper;
