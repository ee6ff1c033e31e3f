//! The command line's conversion front end (binary only): it runs the library's pipeline and
//! prints what it did.

pub mod convert;
pub mod report;
