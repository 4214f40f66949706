//! The one test binary: conformance per backend and the differential suite.
mod golden;
