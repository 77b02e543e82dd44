//! Lab procedures that drive the engine: the triaxial test (the membrane is an engine boundary,
//! [`crate::engine::membrane`]).
pub mod triaxial;
