//! Local stand-ins for the services tests cannot reach: scripted servers on 127.0.0.1 that
//! speak the real protocols over real HTTP, failures included. Used only as a
//! dev-dependency.

pub mod meshy;
pub mod openai;

pub use meshy::{CreateError, MeshyServer, Outcome, box_obj};
pub use openai::{Canned, Seen, Server, completion};
