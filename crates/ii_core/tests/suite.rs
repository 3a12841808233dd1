//! The integration tests of the core, one module per concern, compiled into one test binary
//! (see `autotests` in Cargo.toml). A new file in tests/ is a module here, or it is never
//! compiled; the Python layout test checks that every file is listed.

mod anti_windup;
mod auto;
mod batch;
mod integrators;
mod jacobian;
mod lanes;
mod lanes_stiff;
mod lists;
mod no_panic;
mod problems;
mod rodas5p;
mod row_match;
