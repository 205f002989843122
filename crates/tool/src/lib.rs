//! Tool
