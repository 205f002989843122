//! The nine benchmark tasks of the paper; for now their procedural assets, made by our own
//! code from small dimension structs so that the repository holds no third-party models.

pub mod assets;
